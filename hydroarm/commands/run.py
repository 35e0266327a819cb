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
    p.add_argument("--check-accuracy", nargs="?", const="", default=None, metavar="T0:T1",
                   help="after the run, replay its commands over [T0, T1] [s] (default: the first 0.5 s) against "
                        "a tight reference (LSODA, rtol 1e-12) and print the largest error per state kind")
    p.set_defaults(func=run)


def run(args) -> int:
    from hydroarm.errors import Interrupted, SimulationDiverged
    from hydroarm.sim import load_scenario, simulate
    from hydroarm.sim.metrics import window_label
    from hydroarm.sim.result import clear_result

    ov = overrides_from(args)
    if args.controller:
        ov["controller.name"] = args.controller
    sc = load_scenario(args.scenario, overrides=ov)
    window = None
    if args.check_accuracy is not None:
        from hydroarm.sim.accuracy import parse_window

        window = parse_window(args.check_accuracy, sc.duration)
    out = writable_dir(args.out or Path("out") / f"{sc.name}-{folder_name(sc.controller.name)}")
    clear_result(out)  # an older result in the folder must not outlive a run stopped early
    try:
        res = simulate(sc, progress=not args.no_progress, viz=args.viz, realtime=args.realtime)
    except SimulationDiverged as exc:
        saved = _save_partial(getattr(exc, "result", None), out, args)
        print(f"hydroarm run: error: {exc} ({saved})", file=sys.stderr)
        return 1
    except Interrupted as exc:
        saved = _save_partial(exc.result, out, args)
        print(f"hydroarm run: {exc} ({saved})", file=sys.stderr)
        return 128 + int(exc.signum)
    res.save(out, csv=args.csv, mat=args.mat)
    m = res.metrics()
    rm = ", ".join(f"{x:.3f}" for x in m["rmse_deg"])
    w = m["window"]
    win = ""
    if w and w["samples"]:
        win = f"; window {window_label(w)}: {', '.join(f'{x:.3f}' for x in w['rmse_deg'])} [deg]"
    elif w:
        win = f"; window {window_label(w)}: no samples (the run ends at {res.t[-1]:g} [s])"
    print(f"{sc.name} [{res.meta['controller']}]: RMSE per joint {rm} [deg] (whole run){win}; "
          f"wall time {res.meta['wall_time_s']:.2f} [s], CPU {res.meta['cpu_time_s']:.2f} [s]")
    above = m["speed_above_limit_fraction"]
    if above is not None and any(above):
        print(f"joint speeds above the URDF velocity limits ({', '.join(f'{v:g}' for v in m['velocity_limit_rad_s'])} "
              f"[rad/s]) on {', '.join(f'{100 * a:.1f}' for a in above)} % of samples; peak "
              f"{', '.join(f'{v:.2f}' for v in m['peak_speed_rad_s'])} [rad/s]")
    print(f"result written to {out}")
    if window is not None:
        _check_accuracy(sc, res, window, out)
    return 0


def _check_accuracy(sc, res, window, out) -> None:
    import json

    from hydroarm.sim.accuracy import check_accuracy

    acc = check_accuracy(sc, res, *window)
    ig = acc["integration"]
    how = ig["integrator"] + (f" at {sc.dt_plant:g} [s]" if ig["integrator"] == "rk4" else
                              f", rtol {ig['rtol']:g}, {ig['steps']} steps, {ig['rejected_steps']} rejected")
    t0, t1 = acc["window_s"]
    print(f"accuracy over [{t0:g}, {t1:g}] [s] ({how}; reference {acc['reference']}, same held commands):")
    for kind, err in acc["errors"].items():
        print(f"  max |error| {kind:9s} {err:.3g} [{acc['units'][kind]}]")
    if acc["replay_mismatch_rad"] > 0.0:
        print(f"  note: the replay differs from the logged run by {acc['replay_mismatch_rad']:.3g} [rad]")
    (out / "accuracy.json").write_text(json.dumps(acc, indent=2) + "\n")


def _save_partial(res, out: Path, args) -> str:
    """Save the samples of a stopped run (a second Ctrl-C or SIGTERM cannot break off the save);
    returns what was done, for the error line."""
    import signal

    if res is None:
        return "nothing saved"
    old = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        res.save(out, csv=args.csv, mat=args.mat)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    return f"partial result of {len(res)} samples, status {res.status}, saved to {out}"
