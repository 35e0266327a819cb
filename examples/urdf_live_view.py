"""A URDF variant of the arm in the simulator, with the live MeshCat view.

Run from the repository's root and open the printed address in a browser::

    python examples/urdf_live_view.py --urdf hydroarm_realistic.urdf --duration 10

The variant (a shipped name: hydroarm.urdf, hydroarm_point_mass.urdf, hydroarm_realistic.urdf, or
a path) replaces the plant's arm and the controller's nominal model (``arm.urdf`` and
``controller.urdf`` of the scenario, what ``hydroarm run --urdf`` sets). The view serves on
127.0.0.1 (``--port``, default any free port) and paces the run to the wall clock unless
``--fast``; ``--no-view`` runs without it. The run is the same with or without the view.
"""

from __future__ import annotations

import argparse

import numpy as np


def main(argv=None) -> int:
    import hydroarm
    from hydroarm.sim.simulate import resolve_urdf

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--urdf", default="hydroarm_realistic.urdf", help="shipped variant name or a path")
    ap.add_argument("--scenario", default="paper-sim-sine")
    ap.add_argument("--controller", default="afbsmc")
    ap.add_argument("--duration", type=float, default=10.0, help="[s]")
    ap.add_argument("--port", type=int, default=None, help="viewer port on 127.0.0.1 (default: any free one)")
    ap.add_argument("--fast", action="store_true", help="do not pace the run to the wall clock")
    ap.add_argument("--no-view", action="store_true", help="run without the live view")
    args = ap.parse_args(argv)

    sc = hydroarm.load_scenario(args.scenario, overrides={
        "duration": args.duration, "arm.urdf": args.urdf, "controller.urdf": args.urdf,
        "controller.name": args.controller})
    arm = hydroarm.load_arm(resolve_urdf(args.urdf))
    masses = ", ".join(f"{k} {v:.2f}" for k, v in arm.link_masses.items())
    print(f"{args.urdf}: link masses [kg] {masses}")

    view = None
    if not args.no_view:
        from hydroarm.viz import LiveView

        # the plant's own arm is drawn: simulate() feeds the view its joint angles each sample
        view = LiveView.try_start(hydroarm.sim.build_plant(sc).arm, port=args.port, realtime=not args.fast)
        if view is not None:
            print(f"live view: {view.url}", flush=True)
    try:
        res = hydroarm.simulate(sc, progress=False, viz=view if view is not None else False)
    finally:
        if view is not None:
            view.flush()
            print(f"live view: {view.frames_drawn} frames drawn")
            view.close()
    rmse = res.metrics()["rmse_deg"]
    print(f"{sc.name} [{args.controller}] on {args.urdf}: RMSE per joint "
          f"{', '.join(f'{x:.3f}' for x in rmse)} [deg], end effector within "
          f"{1e3 * np.abs(res.ee - res.ee_d).max():.1f} [mm] of its reference")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
