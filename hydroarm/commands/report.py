"""``hydroarm report RESULT_DIR...``: redraw figures and the metrics table from saved results."""

from __future__ import annotations

import json
from pathlib import Path

from hydroarm.commands._common import add_window_option, parse_window, writable_dir


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="redraw figures from saved results", description=__doc__)
    p.add_argument("results", nargs="+", metavar="RESULT_DIR", help="result folders (from run or compare)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: <first result>/../figures)")
    add_window_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from hydroarm.sim import load_result
    from hydroarm.sim.metrics import metrics_table
    from hydroarm.viz.figures import write_figures

    results = {}
    for d in args.results:
        r = load_result(d)
        name = r.meta.get("controller", Path(d).name)
        if name in results:
            name = f"{name} ({Path(d).name})"
        results[name] = r
    out = writable_dir(args.out or Path(args.results[0]).resolve().parent / "figures")
    figs = write_figures(results, out)
    window = parse_window(args.window) if args.window else None  # None: each result's metrics.window
    metrics = {k: r.metrics(window=window) for k, r in results.items()}
    table = metrics_table(metrics)
    (out / "metrics.md").write_text(table)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(table)
    print(f"figures: {out} ({len(figs)} files)")
    return 0
