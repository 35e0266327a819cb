"""Study throughput: the paper's 20 s sine case (AFBSMC) with different sensor seeds, run as a study.

``study.local.runs_per_min``: runs per minute on the local pool with 2 workers, pool start and
the kernel warm-up included (what a user waits for). ``study.local.speedup``: the wall time of the
same runs with 1 worker (in the study's own process) over 2 workers (target ≥ 1.8 on 2 cores).
Each of these two timings runs in a fresh Python process and starts where ``hydroarm study run``
starts running: the study loaded (hydroarm imported, its first case built), nothing simulated, so
both pay the same kernel warm-up (on Linux the 2-worker pool forks its workers after this process
has warmed up; elsewhere each spawned worker imports hydroarm and warms up on its own) and neither
inherits the other's. The runs use the studies' default integrator.
``study.ray.overhead_pct``: the Ray engine (one Ray task per run, 2 in flight) against the
local pool with 2 workers on the same runs, in per cent of the local time (target ≤ 10 %); the
local Ray cluster is started before the clock runs (a cluster is there before a study starts), and
its workers, new processes, import hydroarm and warm up inside it.

The VM this project runs on changes speed by up to 1.7x within seconds, so one timing of each
says more about the moment than about the engines. The three timings run in ``ROUNDS`` rounds,
one after the other in each round, and each figure is taken from the best (shortest) time of
each engine over the rounds, as ``timeit`` does: the least disturbed measurement of each. Every
round's times go to stderr.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# 48 per worker: a study's start (pool, kernel loading: a few seconds) is a small part of it, as in
# the shipped robustness study (272 runs); with 24 runs of the compiled loop (~0.6 s each) it was a
# third of the 2-worker time
RUNS = 96
ROUNDS = 2

STUDY = f"""
name = "bench"
scenarios = ["paper-sim-sine"]
controllers = ["afbsmc"]
[[design]]
grid = {{ seed = {list(range(1, RUNS + 1))} }}
"""


_CHILD = """
import json, sys, tempfile, time
from hydroarm.study import load_study, run_study
study = load_study(sys.argv[1])
with tempfile.TemporaryDirectory() as d:
    t0 = time.perf_counter()
    outcome = run_study(study, d, jobs=int(sys.argv[2]), progress=False)
    wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "statuses": [r["status"] for r in outcome.rows]}))
"""


def _check(statuses: list[str]) -> None:
    assert len(statuses) == RUNS and all(s == "completed" for s in statuses), statuses


def _timed_fresh(study_path: Path, jobs: int) -> float:
    """The local engine's wall time in a new Python process (see the module's docstring)."""
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(study_path), str(jobs)], capture_output=True,
                          text=True, check=True)
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    _check(out["statuses"])
    return out["wall_s"]


def _timed(study_path: Path, jobs: int, engine: str) -> float:
    from hydroarm.study import load_study, run_study

    study = load_study(study_path)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        outcome = run_study(study, d, jobs=jobs, engine=engine, progress=False)
        wall = time.perf_counter() - t0
    _check([r["status"] for r in outcome.rows])
    return wall


def run() -> dict:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "bench.toml"
        p.write_text(STUDY)
        try:
            import ray
        except ImportError:
            ray = None
        t1, t2, t_ray = [], [], []
        for k in range(ROUNDS):
            t2.append(_timed_fresh(p, 2))
            if ray is not None:
                ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
                         object_store_memory=80 * 1024 * 1024)
                try:
                    t_ray.append(_timed(p, 2, engine="ray"))
                finally:
                    ray.shutdown()
            t1.append(_timed_fresh(p, 1))
            print(f"# study round {k + 1}: 1 worker {t1[-1]:.1f} s, 2 workers {t2[-1]:.1f} s"
                  + (f", Ray 2 workers {t_ray[-1]:.1f} s" if t_ray else "") + f"; load average "
                  f"{os.getloadavg()[0]:.2f}", file=sys.stderr, flush=True)
        out = {"study.local.runs_per_min": RUNS / min(t2) * 60.0, "study.local.speedup": min(t1) / min(t2)}
        if t_ray:
            out["study.ray.overhead_pct"] = (min(t_ray) - min(t2)) / min(t2) * 100.0
        return out
