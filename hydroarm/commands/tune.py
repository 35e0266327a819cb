"""``hydroarm tune TUNE.toml``: search a controller's gains over a study's cases (Optuna TPE)."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from hydroarm.commands._common import positive_int_arg, writable_dir

HELP = """\
A tune file (TOML) names a controller, the gains to search with their bounds, a study whose
cases score each trial, and the objective. Each trial runs the cases with its gains (hardest
first, as past trials found them) on the study engine's workers; the search is Optuna's TPE,
stored in DIR/optuna.db so that running the same command again continues it.

  name = "afbsmc-robust"                  # output folder: out/tune-<name> unless --out
  controller = "afbsmc"
  base = "hydroarm"                       # preset searched from; its gains are trial 0
  study = "robust-search.toml"            # study file (relative to this file) or shipped name
  trials = 40                             # in total: a rerun continues up to this count
  seed = 1                                # TPE seed: one worker, same seed -> same trials
  startup_trials = 10                     # random trials before TPE

  [set]                                   # scenario keys added to the study's [set]
  duration = 5.0

  [objective]                             # J = statistic + weighted penalties
  metric = "window_rmse_overall_deg"      # a study results column
  statistic = "max"                       # "max", "mean" or "quantile" (quantile = 0.9)
  diverged_value = 90.0                   # the metric of a diverged run
  divergence = 100.0                      # x fraction of cases that diverged
  saturation = 10.0                       # x mean of the worst joint's saturated fraction of time
  chattering = 0.001                      # x mean chattering [V/s]
  prune = true                            # stop a trial at its first diverged case
  bound_prune = true                      # (max) stop once the worst case so far > best objective

  [gains.K2]                              # any gain of the presets (docs/parameters.md)
  low = 100.0
  high = 3000.0
  log = true                              # uniform in log (gains spanning decades)
  per_joint = true                        # K2_1, K2_2, K2_3; false: one value for the joints
  joints = [1, 2, 3]                      # the joints tuned; the others keep the base value
  [gains.eta2]
  low = 0.3
  high = 3.0
  log = true
  scale = true                            # a factor on the base preset's (1e4, 1e4, 1e5)

  [verify]                                # after the search: base vs tuned preset
  study = "robustness"                    # heat map study (default: the search's)
  set = { duration = 8.0 }
  nominal = "paper-sim-sine"              # the nominal case, its window RMSE ratio
  tolerance = 0.10

Output in DIR: optuna.db, history.csv/.parquet (one row per trial), best.toml (a preset file:
--set controller.preset=DIR/best.toml, or controller.preset in a scenario), and with --report
report.md + figures/ (objective against trials, parameter importances, heat maps).

examples:
  hydroarm tune hydroarm/tunes/afbsmc-robust.toml --jobs 2 --report
  hydroarm tune my.toml --trials 80               # continue the same search to 80 trials
  hydroarm tune my.toml --engine ray --address auto
  hydroarm run paper-sim-sine --set controller.preset=out/tune-afbsmc-robust/best.toml
"""


def add_parser(sub) -> None:
    p = sub.add_parser("tune", help="search controller gains over a study's cases (Optuna)",
                       description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("tune", metavar="TUNE", help="tune TOML file, or a shipped tune name (hydroarm/tunes/)")
    p.add_argument("--trials", type=positive_int_arg, metavar="N", help="trials in total (default: the file's)")
    p.add_argument("--jobs", type=positive_int_arg, metavar="N",
                   help="workers (local default: all cores; ray: the cluster's CPUs); 1: in this process")
    p.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="local process pool (default) or a Ray cluster (pip install 'hydroarm[cluster]')")
    p.add_argument("--address", metavar="ADDR", help="with --engine ray: a cluster address; default: a local one")
    p.add_argument("--out", metavar="DIR", help="output folder (default: out/tune-<name>)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="add a scenario key for every case (as the file's [set]), e.g. --set duration=4")
    p.add_argument("--preset-out", metavar="FILE", help="also write the best preset to FILE")
    p.add_argument("--report", action="store_true",
                   help="after the search, run [verify] (base vs tuned) and write report.md")
    p.add_argument("--no-verify", action="store_true", help="with --report: skip [verify] (report the search only)")
    p.set_defaults(func=run)


def run(args) -> int:
    from hydroarm.commands._common import overrides_from
    from hydroarm.tune import load_tune, run_tune, verify, write_report
    from hydroarm.tune.spec import with_trials

    tune = load_tune(args.tune, extra_set=overrides_from(args))
    if args.trials:
        tune = with_trials(tune, args.trials)
    out = writable_dir(args.out or Path("out") / f"tune-{tune.name}")
    print(f"{tune.name}: {tune.file.controller}, {len(tune.search_space())} parameters, "
          f"{len(tune.study.cases)} cases, {tune.file.trials} trials -> {out}", flush=True)
    outcome = run_tune(tune, out, jobs=args.jobs, engine=args.engine, address=args.address,
                       log=lambda s: print(s, flush=True))
    print(f"{tune.name}: {outcome.ran} trials now, {outcome.before} before; history: {out / 'history.csv'}",
          flush=True)
    if outcome.interrupted:
        print("hydroarm tune: interrupted; finished trials are in the storage, run the same command again to "
              "resume", file=sys.stderr)
        return 130
    if outcome.best is None:
        print("hydroarm tune: no trial completed (all pruned); widen the bounds or turn objective.prune off",
              file=sys.stderr)
        return 1
    print(f"best: trial {outcome.best['number']}, objective {outcome.best['value']:.4g}; preset: {out / 'best.toml'}")
    if args.preset_out:
        dest = Path(args.preset_out)
        writable_dir(dest.parent if str(dest.parent) else ".")
        shutil.copyfile(out / "best.toml", dest)
        print(f"preset: {dest}")
    if args.report:
        if tune.file.verify is not None and not args.no_verify:
            res = verify(tune, out, out / "best.toml", jobs=args.jobs, engine=args.engine, address=args.address)
            t = res["presets"]["tuned"]
            print(f"verify: tuned completes {t['completed']}/{t['runs']} runs, nominal ratio "
                  f"{res['nominal']['ratio']:.3f}", flush=True)
        print(f"report: {write_report(tune, out)}")
    return 0
