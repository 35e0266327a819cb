"""``hydroarm study run STUDY.toml`` / ``hydroarm study report DIR``: many runs from one file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hydroarm.commands._common import writable_dir

HELP = """\
A study file (TOML) names base scenarios, controllers and the parameters to vary; every
controller runs every case (paired), each run is a row of DIR/results.parquet and results.csv.

  name = "flow-gain"                       # output folder: out/study-<name> unless --out
  description = "..."
  scenarios = ["paper-sim-sine"]           # built-in names or TOML paths (relative to this file)
  controllers = ["pid", "bsmc", "fbsmc", "afbsmc"]
  seed = 7                                 # seed of the random designs: same file, same cases
  keep = "failed"                          # "none" (default), "failed" or "all": also save result folders

  [set]                                    # scenario keys for every run (any --set key)
  duration = 10.0
  "payload.times" = [0.0, 5.0]
  [scenario_set.paper-sim-sine]            # ... and for one base scenario's runs only
  "initial.q" = [-1.0471975511965976, 0.3490658503988659, 0.5235987755982989]

  [[design]]                               # a grid: the Cartesian product of the listed values
  grid = { "plant.flow_gain_scale" = [0.5, 1.0, 1.5], "payload.masses" = [[0.0, 0.0], [0.0, 40.0]] }

  [[design]]                               # random: `samples` draws, crossed with its own grid if any
  samples = 20
  sampling = "latin-hypercube"             # or "random"
  random."plant.bulk_modulus_scale" = { dist = "log-uniform", low = 0.5, high = 1.5 }
  random."payload.masses" = { dist = "uniform", low = 0.0, high = 40.0, size = 2 }   # a list of 2
  random."sensors.angle_noise_rad" = { dist = "normal", mean = 1e-4, std = 3e-5, low = 0.0 }
  random.seed = { dist = "integers", low = 0, high = 999 }

  [success]                                # success: completed and metric <= threshold
  metric = "rmse_overall_deg"              # any metric column of the table
  threshold = 2.0                          # in the metric's unit

  [report]
  heatmaps = [["plant.flow_gain_scale", "payload.masses_2", "design1"]]  # x, y (, only this design)
  worst = 5                                # worst cases listed per controller, each with its rerun command

Parameters are dotted scenario keys; list values (payload.masses) become columns _1, _2, ...
A case's id is a digest of the scenario it resolves to: running the same file again into the
same folder skips the runs already done (after Ctrl-C or a crash); a changed case runs anew.

examples:
  hydroarm study run robustness --jobs 2            # a shipped study (hydroarm/studies/)
  hydroarm study run my.toml --engine ray --address auto
  hydroarm study report out/study-robustness
"""


def add_parser(sub) -> None:
    p = sub.add_parser("study", help="sweeps and Monte Carlo studies over many runs",
                       description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    ss = p.add_subparsers(dest="study_command", metavar="run|report", parser_class=type(p))
    r = ss.add_parser("run", help="run a study file", description="Run a study file's runs not yet done in DIR.")
    r.add_argument("study", metavar="STUDY", help="study TOML file, or a shipped study name (robustness, speed)")
    r.add_argument("--jobs", type=int, metavar="N", help="workers (local default: all cores; ray: the cluster's CPUs)")
    r.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="local process pool (default) or a Ray cluster (pip install 'hydroarm[cluster]')")
    r.add_argument("--address", metavar="ADDR",
                   help="with --engine ray: a cluster address (host:port or auto); default: start a local one")
    r.add_argument("--out", metavar="DIR", help="output folder (default: out/study-<name>)")
    r.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="add a scenario key for every run (as the file's [set]), e.g. --set duration=5")
    r.add_argument("--report", action="store_true", help="write the report when the runs are done")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=run)
    q = ss.add_parser("report", help="write report.md and figures from a study folder",
                      description="Write DIR/report.md and DIR/figures/ from DIR/results.parquet (or .csv).")
    q.add_argument("dir", metavar="DIR", help="a study's output folder")
    q.set_defaults(func=report)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run(args) -> int:
    from hydroarm.commands._common import overrides_from
    from hydroarm.study import load_study, run_study

    study = load_study(args.study, extra_set=overrides_from(args))
    out = writable_dir(args.out or Path("out") / f"study-{study.name}")
    n_runs = len(study.cases) * len(study.controllers)
    print(f"{study.name}: {len(study.cases)} cases x {len(study.controllers)} controllers = {n_runs} runs "
          f"-> {out}", flush=True)
    outcome = run_study(study, out, jobs=args.jobs, engine=args.engine, address=args.address,
                        progress=not args.no_progress)
    failed = sum(r["status"] != "completed" for r in outcome.rows)
    print(f"{study.name}: {outcome.ran} runs now, {outcome.skipped} done before, {len(outcome.rows)} rows "
          f"({failed} not completed); tables: {', '.join(str(p) for p in outcome.tables)}", flush=True)
    if outcome.interrupted:
        print("hydroarm study: interrupted; finished rows are kept, run the same command again to resume",
              file=sys.stderr)
        return 130
    if args.report:
        from hydroarm.study import write_report

        print(f"report: {write_report(out)}")
    return 0


def report(args) -> int:
    from hydroarm.study import write_report

    path = write_report(args.dir)
    print(f"report: {path}")
    return 0
