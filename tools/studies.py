"""Regenerate docs/studies.md: the shipped studies (hydroarm/studies/) run, reported and summed up.

``make studies`` (or ``python tools/studies.py [--jobs N] [--only robustness]``) runs each shipped
study into ``out/studies/<name>`` (resuming: runs already there are kept), writes its report with
the figures under ``docs/img/studies/<name>/``, computes the findings the doc states (each
controller's flow-gain margin, paired win rates, where the paper's ordering AFBSMC < FBSMC < BSMC
holds, the shortest reference period each controller tracks) and writes ``docs/studies.md``. The
discussion in ``docs/studies-discussion.md`` is appended as written by hand.
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
STUDIES = ("robustness", "speed")
PAPER_ORDER = ("afbsmc", "fbsmc", "bsmc")


def _score(r, metric):
    v = r.get(metric)
    return float(v) if r["status"] == "completed" and v is not None else math.inf


def flow_gain_margin(rows, controller, ok, scenario=None, key="plant.flow_gain_scale", design="grid"):
    """(lowest, highest, first failing) flow-gain scale such that ``ok(row)`` holds for every run of
    ``controller`` at each grid value from 1.0 out to it; None where 1.0 itself fails."""
    by = defaultdict(list)
    for r in rows:
        if r["controller"] == controller and r["design"] == design and scenario in (None, r["scenario"]):
            by[r[key]].append(ok(r))
    good = {v: all(x) for v, x in by.items()}
    if not good.get(1.0, False):
        return None
    hi = 1.0
    for v in sorted(v for v in good if v > 1.0):
        if not good[v]:
            break
        hi = v
    lo = 1.0
    for v in sorted((v for v in good if v < 1.0), reverse=True):
        if not good[v]:
            break
        lo = v
    first_fail = next((v for v in sorted(good) if v > hi and not good[v]), None)
    return lo, hi, first_fail


def _margin_cell(m) -> str:
    if m is None:
        return "fails at 1.0"
    lo, hi, ff = m
    return f"{lo:g} – {hi:g}" + (f" (not at {ff:g})" if ff is not None else "")


def paper_order_share(rows, metric):
    """Share of cases (all three sliding-mode controllers ran) where AFBSMC < FBSMC < BSMC, and where
    AFBSMC is the best of the three."""
    by = defaultdict(dict)
    for r in rows:
        by[r["case_id"]][r["controller"]] = _score(r, metric)
    full = best = n = 0
    for runs in by.values():
        if not all(c in runs for c in PAPER_ORDER):
            continue
        a, f, b = (runs[c] for c in PAPER_ORDER)
        if math.isinf(a) and math.isinf(f) and math.isinf(b):
            continue
        n += 1
        full += a < f < b
        best += a < min(f, b)
    return full, best, n


def shortest_period(rows, controller, metric, threshold):
    """The shortest reference period at which every run of the controller succeeded, walking down
    from the longest (None if the longest fails)."""
    by = defaultdict(list)
    for r in rows:
        if r["controller"] == controller:
            by[r["reference.period"]].append(_score(r, metric) <= threshold)
    best = None
    for p in sorted(by, reverse=True):
        if not all(by[p]):
            break
        best = p
    return best


def _findings(name, study, rows):
    from hydroarm.study.report import paired_wins, wilson

    metric, thr = study.file.success.metric, study.file.success.threshold
    ctrls = list(study.controllers)
    L = [f"### Findings ({name}, computed from the table)", ""]
    if name == "robustness":
        scen = list(study.file.scenarios)
        L += ["Flow-gain margin: the range of plant flow-gain scales (grid design, every payload) over which "
              "every run from 1.0 out completed, and over which every run also succeeded "
              f"(`{metric}` ≤ {thr:g}); in brackets the first grid value where one did not:", "",
              "| controller | " + " | ".join(f"{s}: completes | {s}: succeeds" for s in scen) + " |",
              "|---|" + "---|---|" * len(scen)]
        done = lambda r: r["status"] == "completed"  # noqa: E731
        good = lambda r: _score(r, metric) <= thr  # noqa: E731
        for c in ctrls:
            cells = []
            for s in scen:
                cells += [_margin_cell(flow_gain_margin(rows, c, done, s)),
                          _margin_cell(flow_gain_margin(rows, c, good, s))]
            L.append(f"| {c} | " + " | ".join(cells) + " |")
        L.append("")
    full, best, n = paper_order_share(rows, metric)
    if n:
        lo, hi = wilson(best, n)
        L += [f"The paper's ordering on `{metric}`: AFBSMC < FBSMC < BSMC on {full} of {n} cases "
              f"({100 * full / n:.0f} %); AFBSMC best of the three sliding-mode controllers on {best} of {n} "
              f"({100 * best / n:.0f} %, 95 % CI {100 * lo:.0f}–{100 * hi:.0f} %).", ""]
    if "afbsmc" in ctrls:
        L += ["AFBSMC's paired win rate against each controller (same case; a failed run loses):", ""]
        for c in ctrls:
            if c == "afbsmc":
                continue
            wa, wb, t = paired_wins(rows, "afbsmc", c, metric)
            lo, hi = wilson(wa, wa + wb)
            L.append(f"- against {c}: {wa} of {wa + wb} ({100 * wa / max(1, wa + wb):.0f} %, 95 % CI "
                     f"{100 * lo:.0f}–{100 * hi:.0f} %), {t} ties")
        L.append("")
    if name == "speed":
        L += [f"Shortest reference period at which every run succeeded (`{metric}` ≤ {thr:g}), from 10 s down:", ""]
        for c in ctrls:
            p = shortest_period(rows, c, metric, thr)
            L.append(f"- {c}: {'none' if p is None else f'{p:g} s'}")
        L.append("")
        periods = sorted({r["reference.period"] for r in rows}, reverse=True)
        L += [f"Median `{metric}` per period (completed runs; — : none completed):", "",
              "| controller | " + " | ".join(f"{p:g} s" for p in periods) + " |", "|---|" + "---|" * len(periods)]
        import numpy as np

        for c in ctrls:
            cells = []
            for p in periods:
                v = [_score(r, metric) for r in rows if r["controller"] == c and r["reference.period"] == p]
                v = [x for x in v if math.isfinite(x)]
                cells.append(f"{np.median(v):.3f}" if v else "—")
            L.append(f"| {c} | " + " | ".join(cells) + " |")
        L.append("")
    return L


def main(argv=None) -> int:
    from hydroarm.study import load_study, load_table, run_study, write_report

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", help="one study (the doc is then written to out/studies/studies.md)")
    ap.add_argument("--out", default=str(ROOT / "out" / "studies"))
    args = ap.parse_args(argv)
    names = [args.only] if args.only else list(STUDIES)
    out = Path(args.out)
    parts, timing = [], []
    for name in names:
        study = load_study(name)
        d = out / name
        t0 = time.perf_counter()
        outcome = run_study(study, d, jobs=args.jobs)
        if outcome.interrupted:
            print("interrupted; run again to resume", file=sys.stderr)
            return 130
        busy = sum(r.get("wall_s") or 0.0 for r in outcome.rows) / args.jobs
        timing.append((name, outcome.ran, outcome.skipped, time.perf_counter() - t0, busy))
        figs = DOCS / "img" / "studies" / name
        report = write_report(d, figures_dir=figs, title=f"Study `{name}`")
        rel = Path(__import__("os").path.relpath(figs.resolve(), d.resolve()))
        text = report.read_text().replace(f"]({rel}/", f"](img/studies/{name}/")
        text = "\n".join(("#" + line) if line.startswith("#") else line for line in text.splitlines())
        rows = load_table(d)
        parts += [text, "", *_findings(name, study, rows)]
    head = [
        "# Studies",
        "",
        "Regenerated by `make studies` (tools/studies.py): the shipped studies in `hydroarm/studies/` run with "
        "`hydroarm study run`, reported with `hydroarm study report`, and the findings below computed from "
        "their tables. **Size:** the study files use 8 s runs (the paper's cases last 20 s) starting on the "
        "reference, with the payload changing at 3 s, so both studies finish in minutes on "
        "2 cores (the time line below); a divergence that grows slowly and shows only after 8 s is missed "
        "here (set `duration = 20.0` in the file's `[set]` for the paper's length). The flow-gain error is "
        "the same on all three valves (`plant.flow_gain_scale`).",
        "",
        "Time: " + "; ".join(f"`{n}` {ran + sk} runs, {b / 60:.1f} min of run time per worker"
                             + (f" ({sk} runs reused from an earlier `make studies`)" if sk else
                                f", {w / 60:.1f} min in all") for n, ran, sk, w, b in timing)
        + f"; {args.jobs} workers, Python {platform.python_version()}, {time.strftime('%Y-%m-%d')} (run times "
        "measured while other work shared the 2 cores).",
        "",
    ]
    discussion = DOCS / "studies-discussion.md"
    tail = ["", discussion.read_text()] if discussion.is_file() else []
    doc = "\n".join(head + parts + tail).rstrip() + "\n"
    target = DOCS / "studies.md" if not args.only else out / "studies.md"
    target.write_text(doc)
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
