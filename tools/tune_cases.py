"""The paper's six cases with the shipped presets and with the tuned ones (hydroarm/tunes/presets/).

Prints a Markdown section (one table per case, the claim check of tools/reproduce.py for each
preset set) for docs/tuning.md; ``--duration`` shortens every run [s]. Runs go to
out/tune-cases/<case>/<controller>-<shipped|tuned>.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "hydroarm" / "tunes" / "presets"


def _reproduce():
    spec = importlib.util.spec_from_file_location("reproduce", ROOT / "tools" / "reproduce.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(case: str, controller: str, preset: str | None, out: str, duration: float | None):
    from hydroarm.errors import SimulationDiverged
    from hydroarm.sim import load_scenario, simulate

    ov = {"controller.name": controller}
    if preset:
        ov["controller.preset"] = preset
    if duration:
        ov["duration"] = duration
    sc = load_scenario(case, overrides=ov)
    try:
        res = simulate(sc, progress=False)
    except SimulationDiverged as exc:
        res = exc.result
    res.save(out)
    return out


def main(argv=None) -> int:
    rep = _reproduce()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    from hydroarm.sim import load_result, load_scenario

    tuned = {c: PRESETS / f"{c}-robust.toml" for c in rep.PAPER_ORDER if (PRESETS / f"{c}-robust.toml").is_file()}
    runs = ROOT / "out" / "tune-cases"
    jobs = []
    for case, ctrls in rep.CASES.items():
        for c in ctrls:
            if c not in rep.PAPER_ORDER:
                continue
            jobs.append((case, c, None, str(runs / case / f"{c}-shipped"), args.duration))
            if c in tuned:
                jobs.append((case, c, str(tuned[c]), str(runs / case / f"{c}-tuned"), args.duration))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        list(pool.map(_run, *zip(*jobs, strict=True)))
    length = f"{args.duration:g} s each" if args.duration else "each scenario's full length"
    lines = [f"Runs: {len(jobs)} ({length}), {time.perf_counter() - t0:.0f} s "
             f"on {args.jobs} workers. Tuned presets: {', '.join(f'`{p.name}`' for p in tuned.values())}.", ""]
    for case, ctrls in rep.CASES.items():
        sc = load_scenario(case)
        present = [c for c in rep.PAPER_ORDER if c in ctrls]
        lines += [f"### {case}", "", f"{sc.description}; scenario preset `{sc.controller.preset}`.", "",
                  "| controller | preset | status | RMSE [deg] | window RMSE [deg] | peak after changes [deg] |",
                  "|---|---|---|---|---|---|"]
        by = {}
        for label in ("shipped", "tuned"):
            mets = {}
            for c in present:
                d = runs / case / f"{c}-{label}"
                if not d.is_dir():
                    continue
                m = load_result(d).metrics()
                mets[c] = m
                w = (m.get("window") or {}).get("rmse_overall_rad")
                peak = rep._peak_after_changes_deg(m)
                lines.append(f"| {c} | {label} | {m['status']} | {rep._overall_deg(m):.3f} | "
                             f"{math.degrees(w) if w is not None else float('nan'):.3f} | "
                             f"{peak:.2f} |")
            by[label] = mets
        lines.append("")
        for label, mets in by.items():
            if mets:
                lines.append(f"- **{label}:** {rep.verdict(mets)}")
        lines.append("")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
