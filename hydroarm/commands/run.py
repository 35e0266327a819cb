"""``hydroarm run NAME_OR_PATH``: run one scenario and write its result folder."""

from __future__ import annotations

import sys
from pathlib import Path

from hydroarm.commands._common import add_scenario_options, folder_name, overrides_from, writable_dir


def add_parser(sub) -> None:
    p = sub.add_parser("run", help="run one scenario", description=__doc__)
    add_scenario_options(p)
    p.add_argument("--controller", metavar="NAME",
                   help="controller: built-in, registered, or module:Class from the current folder "
                        "(default: the scenario's)")
    p.add_argument("--viz", action="store_true", help="live MeshCat view during the run")
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--realtime", dest="realtime", action="store_true", default=True,
                      help="with --viz: pace the run to wall-clock time (default)")
    pace.add_argument("--fast", dest="realtime", action="store_false", help="with --viz: run as fast as possible")
    p.add_argument("--csv", action="store_true", help="also write result.csv")
    p.add_argument("--mat", action="store_true", help="also write result.mat (MATLAB)")
    p.set_defaults(func=run)


def run(args) -> int:
    from hydroarm.errors import SimulationDiverged
    from hydroarm.sim import load_scenario, simulate

    ov = overrides_from(args)
    if args.controller:
        ov["controller.name"] = args.controller
    sc = load_scenario(args.scenario, overrides=ov)
    out = writable_dir(args.out or Path("out") / f"{sc.name}-{folder_name(sc.controller.name)}")
    try:
        res = simulate(sc, progress=not args.no_progress, viz=args.viz, realtime=args.realtime)
    except SimulationDiverged as exc:
        res = getattr(exc, "result", None)
        if res is not None:
            res.save(out)
        print(f"hydroarm run: error: {exc} (partial result saved to {out})", file=sys.stderr)
        return 1
    res.save(out)
    if args.csv:
        res.to_csv(out / "result.csv")
    if args.mat:
        res.to_mat(out / "result.mat")
    m = res.metrics()
    rm = ", ".join(f"{x:.3f}" for x in m["rmse_deg"])
    print(f"{sc.name} [{res.meta['controller']}]: RMSE per joint {rm} [deg], wall time {res.meta['wall_time_s']:.2f} [s]")
    print(f"result written to {out}")
    return 0
