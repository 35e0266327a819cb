"""``hydroarm report RESULT_DIR...``: redraw figures and the metrics table from saved results.

The results must come from one scenario (same name, duration, control period, reference,
payload schedule and initial state; the controller and the metrics window may differ): results of
different scenarios are refused, since every figure draws one reference. Partial results
(status ``interrupted`` or ``diverged``) are drawn up to where they stop.

Figures go to ``--out``; by default to ``<parent>/figures`` when the folders are exactly the
results of one ``compare`` (the parent's ``metrics.json`` lists the same controllers), so the
figures stay those of the comparison, and otherwise to ``<parent of the first>/report-A+B...``
(the folder names joined by ``+``), so a report of some of a comparison's controllers never
overwrites the comparison's figures.
"""

from __future__ import annotations

import json
from pathlib import Path

from hydroarm.commands._common import add_window_option, parse_window, writable_dir

#: Scenario fields that must agree between the results of one report.
SAME_SCENARIO = ("name", "duration", "dt_control", "reference", "payload", "initial")


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="redraw figures from saved results", description=__doc__)
    p.add_argument("results", nargs="+", metavar="RESULT_DIR", help="result folders (from run or compare)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: <parent>/figures for all the results of "
                                                "one compare, else <parent>/report-A+B...)")
    add_window_option(p)
    p.set_defaults(func=run)


def check_same_scenario(results: dict) -> None:
    """ScenarioError naming the results and the fields when they come from different scenarios."""
    from hydroarm.errors import ScenarioError
    from hydroarm.sim.result import _toml_loads

    items = [(name, _toml_loads(r.scenario_toml)) for name, r in results.items()]
    first_name, first = items[0]
    for name, sc in items[1:]:
        differ = [k for k in SAME_SCENARIO if sc.get(k) != first.get(k)]
        if differ:
            raise ScenarioError(
                f"{name} ({sc.get('name', '?')}) and {first_name} ({first.get('name', '?')}) come from different "
                f"scenarios (they differ in {', '.join(differ)}); report them separately")


def default_out(dirs: list[Path], names: list[str]) -> Path:
    """Where the figures go without --out (see the module doc)."""
    parents = {d.resolve().parent for d in dirs}
    parent = dirs[0].resolve().parent
    if len(parents) == 1:
        try:
            listed = json.loads((parent / "metrics.json").read_text())
        except (OSError, ValueError):
            listed = None
        if isinstance(listed, dict) and sorted(listed) == sorted(names):
            return parent / "figures"
    return parent / ("report-" + "+".join(d.resolve().name for d in dirs))


def run(args) -> int:
    from hydroarm.errors import ScenarioError
    from hydroarm.sim import load_result
    from hydroarm.sim.metrics import metrics_table
    from hydroarm.viz.figures import write_figures

    results = {}
    dirs = [Path(d) for d in args.results]
    for d in dirs:
        r = load_result(d)
        if len(r) == 0:
            raise ScenarioError(f"{str(d)!r} holds no samples (status {r.status}): nothing to report")
        name = r.meta.get("controller", d.name)
        if name in results:
            name = f"{name} ({d.name})"
        results[name] = r
    check_same_scenario(results)
    window = parse_window(args.window) if args.window else None  # None: each result's metrics.window
    out = writable_dir(args.out or default_out(dirs, list(results)))
    figs = write_figures(results, out)
    metrics = {k: r.metrics(window=window) for k, r in results.items()}
    table = metrics_table(metrics)
    (out / "metrics.md").write_text(table)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(table)
    partial = [f"{k} ({r.status}, {len(r)} samples)" for k, r in results.items() if not r.completed]
    if partial:
        print(f"partial results: {', '.join(partial)}")
    print(f"figures: {out} ({len(figs)} files)")
    return 0
