"""``hydroarm compare NAME_OR_PATH``: run several controllers on the same scenario (same noise
seed), write each result, the paper's figures and the metrics table."""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hydroarm.commands._common import add_scenario_options, folder_name, overrides_from, writable_dir

DEFAULT_CONTROLLERS = "pid,bsmc,fbsmc,afbsmc"


def add_parser(sub) -> None:
    p = sub.add_parser("compare", help="compare controllers on one scenario", description=__doc__)
    add_scenario_options(p)
    p.add_argument("--controllers", default=DEFAULT_CONTROLLERS, metavar="A,B,C",
                   help=f"comma-separated controller names, built-in, registered or module:Class "
                        f"(default: {DEFAULT_CONTROLLERS})")
    p.add_argument("--jobs", type=int, default=2, help="parallel runs (default 2)")
    p.set_defaults(func=run)


def _one(scenario: str, overrides: dict, out: str, progress: bool) -> tuple[str, str, str]:
    from hydroarm.errors import SimulationDiverged
    from hydroarm.sim import load_scenario, simulate

    sc = load_scenario(scenario, overrides=overrides)
    try:
        res = simulate(sc, progress=progress)
        msg = ""
    except SimulationDiverged as exc:
        res, msg = exc.result, str(exc)
    res.save(out)
    return sc.controller.name, out, msg


def run(args) -> int:
    from hydroarm import control
    from hydroarm.errors import ScenarioError
    from hydroarm.sim import load_result, load_scenario
    from hydroarm.sim.metrics import metrics_table
    from hydroarm.viz.figures import write_figures

    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    if not names:
        raise ScenarioError(f"--controllers: no controller named in {args.controllers!r}; valid: "
                            f"{', '.join(control.controller_names())}, or module:Class")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ScenarioError(f"--controllers: {', '.join(twice)} named more than once (each runs once, into its folder)")
    for n in names:
        try:
            control.resolve_controller(n)
        except ScenarioError as exc:
            raise ScenarioError(f"--controllers: {exc}") from None
    ov = overrides_from(args)
    sc = load_scenario(args.scenario, overrides=ov)  # validate once before starting anything
    for n in names:
        load_scenario(args.scenario, overrides={**ov, "controller.name": n})
    out = writable_dir(args.out or Path("out") / sc.name)
    jobs = [(args.scenario, {**ov, "controller.name": n}, str(out / folder_name(n)), False) for n in names]
    print(f"{sc.name}: running {', '.join(names)} ({sc.duration:g} s each) ...", flush=True)
    if args.jobs > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=min(args.jobs, len(jobs))) as pool:
            done = list(pool.map(_one, *zip(*jobs, strict=True)))
    else:
        done = [_one(*j) for j in jobs]
    results, metrics = {}, {}
    for name, path, msg in done:
        results[name] = load_result(path)
        metrics[name] = results[name].metrics()
        if msg:
            print(f"  {name}: diverged: {msg}", file=sys.stderr)
    figs = write_figures(results, out / "figures")
    table = metrics_table(metrics)
    (out / "metrics.md").write_text(f"# {sc.name}\n\n{sc.description}\n\n{table}")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(table)
    print(f"figures: {out / 'figures'} ({len(figs)} files)")
    print(f"metrics: {out / 'metrics.md'}, {out / 'metrics.json'}")
    return 0
