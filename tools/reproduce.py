"""Regenerate docs/reproduction.md: the paper's six cases, figures and metrics from the current code.

``make reproduce`` runs every case with the controllers the paper compares, once per preset set
(``--presets``, default scenario,hydroarm,tuned), writes PNG figures of the first set under
``docs/reproduction/<case>/`` and ``docs/reproduction.md``: for each case the first set's metrics
tables, one table of every controller under every preset set, and the claim check for each set
(the paper: AFBSMC smallest error and overshoot at payload changes, then FBSMC, then BSMC). The
discussion in ``docs/reproduction-discussion.md`` is appended as written by hand.

Preset sets:
  scenario  each scenario's own controller.preset (`hydroarm` in the simulation cases,
            `paper-exp` in the experiment cases), every controller the case compares (PID too)
  hydroarm  the `hydroarm` preset in every case (BSMC, FBSMC, AFBSMC)
  tuned     hydroarm/tunes/presets/<controller>-robust.toml, the presets `hydroarm tune` found
            (docs/tuning.md) (BSMC, FBSMC, AFBSMC)
A set that gives a case the same presets as an earlier set shares its runs (in the simulation
cases `scenario` and `hydroarm` are one set).

Claim check basis: the window RMSE (metrics.window, from 2 s in every case). The simulation cases
start 66° away from the reference, and the first second's reaching at the valves' flow limit is
nearly the same for every controller and dominates the whole-run RMSE; the paper's claim is about
tracking under payload changes. The whole-run order and the peak error after the payload changes
are checked beside it.

A partial run (other cases, --duration, --set, --window, other --presets or --out) writes
<out>/reproduction.md and its figures under <out>/figures/, and leaves docs/ alone.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import ExitStack
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
DEFAULT_OUT = ROOT / "out" / "reproduction"
TUNED = ROOT / "hydroarm" / "tunes" / "presets"
CASES = {
    "paper-sim-sawtooth": ("bsmc", "fbsmc", "afbsmc", "pid"),
    "paper-sim-sine": ("bsmc", "fbsmc", "afbsmc", "pid"),
    "paper-sim-taskspace": ("bsmc", "fbsmc", "afbsmc", "pid"),
    "paper-exp-sine-noload": ("bsmc", "fbsmc"),
    "paper-exp-sine-5kg": ("bsmc", "fbsmc", "afbsmc"),
    "paper-exp-step": ("bsmc", "fbsmc", "afbsmc"),
}
PAPER_ORDER = ("afbsmc", "fbsmc", "bsmc")
PRESET_SETS = ("scenario", "hydroarm", "tuned")
DEFAULT_PRESETS = ",".join(PRESET_SETS)
BASES = (("window", "window RMSE"), ("run", "whole-run RMSE"), ("peak", "peak error after payload changes"))


class UsageError(Exception):
    """Bad command-line input: one line on stderr, exit code 2."""


def _scenario(case: str, controller: str, preset: str, overrides: dict):
    from hydroarm.sim import load_scenario

    return load_scenario(case, overrides={**overrides, "controller.name": controller, "controller.preset": preset})


def _reusable(case: str, controller: str, preset: str, out: Path, overrides: dict) -> bool:
    """Whether ``out`` holds this run: the same resolved scenario, saved after the preset file."""
    from hydroarm.errors import HydroarmError
    from hydroarm.sim.machine import resolved_scenario

    saved = out / "scenario.toml"
    if not (saved.is_file() and (out / "result.npz").is_file()):
        return False
    if preset.endswith(".toml") and Path(preset).stat().st_mtime > (out / "result.npz").stat().st_mtime:
        return False
    try:
        return saved.read_text() == resolved_scenario(_scenario(case, controller, preset, overrides)).to_toml()
    except HydroarmError:
        return False


def _run(case: str, controller: str, preset: str, out: str, overrides: dict):
    from hydroarm.errors import SimulationDiverged
    from hydroarm.sim import simulate

    sc = _scenario(case, controller, preset, overrides)
    try:
        res = simulate(sc, progress=False)
    except SimulationDiverged as exc:
        res = exc.result
    res.save(out)
    return case, controller, preset


def set_presets(name: str, case: str, scenario_preset: str) -> dict[str, str]:
    """Controller → gain preset (a preset name or a preset file) of preset set ``name`` in ``case``."""
    if name == "scenario":
        return {c: scenario_preset for c in CASES[case]}
    smc = [c for c in CASES[case] if c in PAPER_ORDER]
    if name == "hydroarm":
        return {c: "hydroarm" for c in smc}
    if name == "tuned":
        return {c: str(TUNED / f"{c}-robust.toml") for c in smc}
    raise UsageError(f"unknown preset set {name!r}; preset sets: {', '.join(PRESET_SETS)}")


def preset_label(preset: str) -> str:
    p = Path(preset)
    return p.name if p.suffix == ".toml" else preset


def group_sets(names: list[str], case: str, scenario_preset: str) -> list[tuple[str, dict[str, str]]]:
    """The preset sets of a case as (label, controller → preset), a set that agrees with an earlier
    one on every controller both run merged into it (label ``scenario = hydroarm``)."""
    groups: list[tuple[list[str], dict[str, str]]] = []
    for name in names:
        presets = set_presets(name, case, scenario_preset)
        for labels, have in groups:
            shared = set(have) & set(presets)
            if shared and all(have[c] == presets[c] for c in shared):
                labels.append(name)
                have.update(presets)
                break
        else:
            groups.append(([name], dict(presets)))
    return [(" = ".join(labels), presets) for labels, presets in groups]


def run_dir(runs: Path, case: str, controller: str, preset: str) -> Path:
    return runs / case / f"{controller}-{Path(preset_label(preset)).stem}"


# --- the numbers a claim check ranks -------------------------------------------------------------

def window_deg(m) -> float:
    w = m.get("window") or {}
    return math.degrees(w["rmse_overall_rad"]) if w.get("samples") else float("nan")


def run_deg(m) -> float:
    return math.degrees(m["rmse_overall_rad"])


def peak_after_changes_deg(m) -> float:
    peaks = [max(s["peak_error_after_change_rad"]) for s in m["segments"] if "peak_error_after_change_rad" in s]
    return math.degrees(max(peaks)) if peaks else float("nan")


VALUE = {"window": window_deg, "run": run_deg, "peak": peak_after_changes_deg}


def claim_check(metrics: dict[str, dict]) -> list[dict]:
    """For each basis: the paper's controllers ranked by it (a run that did not complete ranks
    last), and whether that is the paper's order (None where a value is missing)."""
    present = [c for c in PAPER_ORDER if c in metrics]
    rows = []
    for key, title in BASES:
        vals = {c: VALUE[key](metrics[c]) for c in present}
        if len(present) < 2 or not all(math.isfinite(v) for v in vals.values()):
            continue
        done = {c: metrics[c]["status"] == "completed" for c in present}
        order = sorted(present, key=lambda c: (not done[c], vals[c]))
        rows.append({"basis": key, "title": title, "order": order, "values": vals, "completed": done,
                     "expected": present, "holds": order == present})
    return rows


def _order_text(row) -> str:
    return " < ".join(f"{c} ({row['values'][c]:.3f}°{'' if row['completed'][c] else ', diverged'})"
                      for c in row["order"])


# --- tables --------------------------------------------------------------------------------------

def comparison_table(case_runs: list[tuple[str, dict[str, str], dict[str, dict]]]) -> list[str]:
    """One row per controller and preset set: (label, controller → preset, controller → metrics)."""
    first = case_runs[0][2]
    lines = ["| controller | preset set | preset | window RMSE [deg] | vs first set | whole-run RMSE [deg] "
             "| peak after changes [deg] | saturated [%] | chattering [V/s] | status |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    ctrls = [c for c in (*PAPER_ORDER, "pid") if any(c in mets for _, _, mets in case_runs)]
    for c in ctrls:
        for label, presets, mets in case_runs:
            if c not in mets:
                continue
            m = mets[c]
            w = window_deg(m)
            ratio = (f"×{w / window_deg(first[c]):.2f}" if mets is not first and c in first
                     and math.isfinite(w) and window_deg(first[c]) > 0 else "")
            peak = peak_after_changes_deg(m)
            lines.append(f"| {c} | {label} | `{preset_label(presets[c])}` | {w:.3f} | {ratio} | {run_deg(m):.3f} "
                         f"| {'—' if not math.isfinite(peak) else f'{peak:.2f}'} "
                         f"| {100 * np.mean(m['saturation_fraction']):.1f} "
                         f"| {np.mean(m['chattering_V_per_s']):.0f} | {m['status']} |")
    return lines


def claim_table(case_runs) -> list[str]:
    lines = ["| preset set | basis | order here | paper's order holds |", "|---|---|---|---|"]
    for label, _, mets in case_runs:
        for row in claim_check(mets):
            lines.append(f"| {label} | {row['title']} | {_order_text(row)} | {'yes' if row['holds'] else '**no**'} |")
    return lines


def _span(values, fmt: str) -> str:
    lo, hi = fmt.format(min(values)), fmt.format(max(values))
    return lo if lo == hi else f"{lo} to {hi}"


def summary(all_runs: dict[str, list]) -> list[str]:
    """Tables and sentences over every case, computed from the runs."""
    labels = []
    for case_runs in all_runs.values():
        for label, _, _ in case_runs:
            for name in label.split(" = "):
                if name not in labels:
                    labels.append(name)
    lines = ["Does the paper's order hold? Per preset set: on the window RMSE (the basis) / the whole-run "
             "RMSE / the peak error after the payload changes (— : no payload change in the case).", "",
             "| case | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    holds = {name: [0, 0] for name in labels}
    for case, case_runs in all_runs.items():
        cells = []
        for name in labels:
            rows = next((claim_check(mets) for label, _, mets in case_runs if name in label.split(" = ")), [])
            by = {r["basis"]: r for r in rows}
            if "window" not in by:
                cells.append("—")
                continue
            holds[name][0] += by["window"]["holds"]
            holds[name][1] += 1
            cells.append(" / ".join(("yes" if by[k]["holds"] else "**no**") if k in by else "—"
                                    for k in ("window", "run", "peak")))
        lines.append(f"| {case} | " + " | ".join(cells) + " |")
    spread = []  # (case, whole-run, window) spread between the paper's controllers in the first set [%]
    for case, case_runs in all_runs.items():
        mets = case_runs[0][2]
        pair = []
        for key in ("run", "window"):
            v = [VALUE[key](mets[c]) for c in PAPER_ORDER if c in mets]
            if len(v) > 1 and all(math.isfinite(x) and x > 0 for x in v):
                pair.append(100 * (max(v) / min(v) - 1))
        if len(pair) == 2:
            spread.append((case, *pair))
    lines += ["", "On the window RMSE the paper's order holds in "
              + "; ".join(f"{h} of {n} cases with `{name}`" for name, (h, n) in holds.items()) + "."]
    if spread:
        lines += ["", f"Spread between the paper's controllers (`{labels[0]}`, worst over best − 1) per case: "
                  + "; ".join(f"{case} {r:.1f} % whole-run, {w:.0f} % window" for case, r, w in spread) + "."]
    # each set against each earlier one, per controller, over the cases where their runs differ
    for i, name in enumerate(labels):
        for base in labels[:i]:
            lines += _against(all_runs, name, base)
    return lines


def _against(all_runs, name: str, base: str) -> list[str]:
    """One sentence: preset set ``name`` against ``base`` per controller, over the cases where
    their runs differ (window RMSE and chattering as ratios, saturated time as a difference)."""
    parts = []
    for c in PAPER_ORDER:
        w, ch, sat = [], [], []
        for case_runs in all_runs.values():
            a = next((mets.get(c) for label, _, mets in case_runs if base in label.split(" = ")), None)
            b = next((mets.get(c) for label, _, mets in case_runs if name in label.split(" = ")), None)
            if a is None or b is None or a is b:
                continue
            wa, wb = window_deg(a), window_deg(b)
            if math.isfinite(wa) and math.isfinite(wb) and wa > 0:
                w.append(wb / wa)
            ca, cb = np.mean(a["chattering_V_per_s"]), np.mean(b["chattering_V_per_s"])
            if ca > 0:
                ch.append(cb / ca)
            sat.append(100 * (np.mean(b["saturation_fraction"]) - np.mean(a["saturation_fraction"])))
        if not w:
            continue
        lower = sum(r < 1 for r in w)
        parts.append(f"{c}: window RMSE {_span(w, '×{:.2f}')} (lower in {lower} of {len(w)} cases), "
                     f"chattering {_span(ch, '×{:.2f}')}, saturated time {_span(sat, '{:+.1f}')} points")
    return ["", f"`{name}` against `{base}`, where they differ: " + "; ".join(parts) + "."] if parts else []


def presets_figure(all_runs: dict[str, list], names: list[str], path: Path) -> None:
    """Window RMSE per case, controller and preset set, as grouped bars (a set's colour in every
    case; merged sets, ``scenario = hydroarm``, in the first one's)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    colour = {n: f"C{i}" for i, n in enumerate(names)}
    fig, axes = plt.subplots(1, len(all_runs), figsize=(2.4 * len(all_runs) + 1, 3.4), squeeze=False)
    for ax, (case, case_runs) in zip(axes[0], all_runs.items(), strict=True):
        ctrls = [c for c in PAPER_ORDER if any(c in mets for _, _, mets in case_runs)]
        width = 0.8 / len(case_runs)
        for k, (label, _, mets) in enumerate(case_runs):
            x = [i + (k - (len(case_runs) - 1) / 2) * width for i, c in enumerate(ctrls) if c in mets]
            ax.bar(x, [window_deg(mets[c]) for c in ctrls if c in mets], width,
                   color=colour[label.split(" = ")[0]])
        ax.set_xticks(range(len(ctrls)), ctrls)
        ax.set_title(case.removeprefix("paper-"), fontsize=9)
        ax.tick_params(labelsize=8)
    axes[0][0].set_ylabel("window RMSE [deg]")
    drawn = {label.split(" = ")[0] for case_runs in all_runs.values() for label, _, _ in case_runs}
    fig.legend(handles=[Patch(color=colour[n], label=n) for n in names if n in drawn],
               loc="upper center", ncol=len(names), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --- command line --------------------------------------------------------------------------------

def _parser():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__.split("\n\n", 2)[2],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated cases (default: the six)")
    ap.add_argument("--presets", default=DEFAULT_PRESETS, metavar="SET,SET",
                    help=f"comma-separated preset sets, the first one drawn in the figures "
                         f"(default: {DEFAULT_PRESETS}; sets: {', '.join(PRESET_SETS)})")
    ap.add_argument("--duration", type=float, default=None, help="shorten every run [s] (for a quick look)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="override a scenario field in every run (the `scenario` set's preset included)")
    ap.add_argument("--window", metavar="T0:T1", help="metrics.window of every run [s], e.g. --window 0.5:")
    ap.add_argument("--out", metavar="DIR", default=None,
                    help=f"runs folder (default: {DEFAULT_OUT.relative_to(ROOT)})")
    ap.add_argument("--reuse", action="store_true",
                    help="do not run again a run whose folder holds the scenario this one would simulate and "
                         "is newer than the preset file it names (to rewrite the text; changes to the code are "
                         "not seen)")
    ap.add_argument("--no-figures", action="store_true", help="write no figures")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (1: in this process)")
    return ap


def _parse(argv):
    from hydroarm.commands._common import overrides_from

    args = _parser().parse_args(argv)
    cases = [c for c in args.cases.split(",") if c]
    bad = [c for c in cases if c not in CASES]
    if bad or not cases:
        raise UsageError(f"--cases {args.cases!r}: unknown case {bad[0] if bad else '(none)'!r}; "
                         f"cases: {', '.join(CASES)}")
    names = [s.strip() for s in args.presets.split(",") if s.strip()]
    bad = [s for s in names if s not in PRESET_SETS]
    if bad or not names or len(set(names)) != len(names):
        raise UsageError(f"--presets {args.presets!r}: expected distinct preset sets from {', '.join(PRESET_SETS)}")
    if args.duration is not None and not args.duration > 0:
        raise UsageError(f"--duration {args.duration:g}: expected a duration > 0 [s]")
    if args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: expected at least 1 worker")
    overrides = overrides_from(args)
    if args.duration:
        overrides["duration"] = args.duration
    return args, cases, names, overrides


def main(argv=None) -> int:
    from hydroarm.errors import HydroarmError

    try:
        return _main(argv)
    except (UsageError, HydroarmError) as exc:
        print(f"reproduce: {exc}", file=sys.stderr)
        return 2


def _main(argv) -> int:
    from hydroarm.sim import load_result, load_scenario
    from hydroarm.sim.metrics import metrics_table

    args, cases, names, overrides = _parse(argv)
    runs = Path(args.out) if args.out else DEFAULT_OUT
    full = (cases == list(CASES) and names == DEFAULT_PRESETS.split(",") and not overrides and args.out is None
            and not args.no_figures)
    groups = {}
    for case in cases:
        sc = load_scenario(case, overrides=overrides)  # bad --set / --window: one line, before any run
        groups[case] = (sc, group_sets(names, case, sc.controller.preset))
    jobs = {}
    for case, (_, sets) in groups.items():
        for _, presets in sets:
            for c, p in presets.items():
                jobs[run_dir(runs, case, c, p)] = (case, c, p)
    missing = sorted({p for _, _, p in jobs.values() if p.endswith(".toml") and not Path(p).is_file()})
    if missing:
        raise UsageError(f"tuned preset file {missing[0]} is missing (docs/tuning.md says how to make it)")
    t0 = time.perf_counter()
    todo = [(case, c, p, str(d), overrides) for d, (case, c, p) in jobs.items()
            if not (args.reuse and _reusable(case, c, p, d, overrides))]
    reused = len(jobs) - len(todo)
    if reused:
        print(f"  {reused} of {len(jobs)} runs reused from {runs}", flush=True)
    with ExitStack() as stack:
        if args.jobs == 1:
            done = (_run(*job) for job in todo)
        else:
            pool = stack.enter_context(ProcessPoolExecutor(max_workers=args.jobs))
            done = pool.map(_run, *zip(*todo, strict=True)) if todo else ()
        for case, ctrl, preset in done:
            print(f"  {case} [{ctrl}, {preset_label(preset)}] done", flush=True)
    wall = time.perf_counter() - t0

    sim_s = sum(float(load_result(d).meta.get("wall_time_s") or 0.0) for d in jobs)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True, cwd=ROOT).stdout.strip()
    target = DOCS / "reproduction.md" if full else runs / "reproduction.md"  # a partial run never replaces the doc
    fig_root, fig_link = (DOCS / "reproduction", "reproduction") if full else (runs / "figures", "figures")
    length = f"{args.duration:g} s runs" if args.duration else "full-length runs"
    lines = ["# Reproduction of the paper's six cases", "",
             f"Generated by `make reproduce` (tools/reproduce.py) from commit `{commit or 'unknown'}`: "
             f"{len(jobs)} {length}, {sim_s:.0f} s of simulation (the runs' wall times summed)"
             + (f", {reused} of them reused from an earlier invocation with the same scenarios (`--reuse`)"
                if reused else f", {wall:.0f} s on {args.jobs} worker(s)")
             + ". Every number and figure below "
             "comes from the current code. Preset sets (`python tools/reproduce.py --help`): "
             + ", ".join(f"`{n}`" for n in names) + ". `scenario`: each scenario's own gain preset "
             "(docs/parameters.md): `hydroarm` in the simulation cases, `paper-exp` (the paper's Sec. 5 "
             "outer-loop gains, `hydroarm`'s inner loop) in the experiment cases; `hydroarm`: that preset "
             "in every case; `tuned`: the presets `hydroarm tune` found against a ±50 % flow-gain error "
             "(hydroarm/tunes/presets/, docs/tuning.md; PID has none). Figures and the detailed tables "
             f"are the `{names[0]}` set's.", "",
             "**Claim check.** The paper's claim: AFBSMC has the smallest error and overshoot at the payload "
             "changes, then FBSMC, then BSMC. It is checked on the **window RMSE** (metrics.window, from 2 s): "
             "the simulation cases start up to 66° from the reference, and the first second's reaching, at "
             "the valves' flow limit and nearly the same for every controller, dominates their whole-run "
             "RMSE (the spread below). The whole-run order and the peak error in the 2 s after each "
             "payload change are checked beside it.", ""]
    all_runs = {}
    body = []
    for case, (sc, sets) in groups.items():
        case_runs = []
        for label, presets in sets:
            mets = {c: load_result(run_dir(runs, case, c, p)).metrics() for c, p in presets.items()}
            case_runs.append((label, presets, mets))
        all_runs[case] = case_runs
        first_label, first_presets, first = case_runs[0]
        body += [f"## {case}", "", sc.description, "", f"Control rate: {sc.control_rate_note}", "",
                 f"### Preset set `{first_label}`", "", metrics_table(first), "",
                 "### Every preset set", "",
                 "Window RMSE against the first set's for the same controller in \"vs first set\".", "",
                 *comparison_table(case_runs), "",
                 "**Claim check.**", "", *claim_table(case_runs), ""]
        if not args.no_figures:
            from hydroarm.viz.figures import write_figures

            write_figures({c: load_result(run_dir(runs, case, c, p)) for c, p in first_presets.items()},
                          fig_root / case, formats=("png",))
            for fig in ("joint_tracking", "load_torques", "valve_voltages", "fuzzy_gains"):
                body.append(f"![{case} {fig}]({fig_link}/{case}/{fig}.png)")
            if case.startswith("paper-sim-taskspace"):
                body += [f"![{case} cartesian]({fig_link}/{case}/cartesian_tracking.png)",
                         f"![{case} path]({fig_link}/{case}/path_3d.png)"]
            body.append("")
    lines += ["## Summary", "", *summary(all_runs), ""]
    if not args.no_figures:
        presets_figure(all_runs, names, fig_root / "presets_window_rmse.png")
        lines += [f"![window RMSE per preset set]({fig_link}/presets_window_rmse.png)", "",
                  "Window RMSE of each controller under each preset set (a set merged into an earlier one, "
                  "as `hydroarm` into `scenario` in the simulation cases, is drawn in that one's colour).", ""]
    lines += body
    discussion = DOCS / "reproduction-discussion.md"
    if discussion.is_file():
        lines += [discussion.read_text()]
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text("\n".join(lines))
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
