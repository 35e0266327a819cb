"""Study throughput: the paper's 20 s sine case (AFBSMC) with different sensor seeds, run as a study.

``study.local.runs_per_min``: runs per minute on the local pool with 2 workers, pool start and
each worker's kernel warm-up included (what a user waits for). ``study.local.speedup``: the wall
time of the same runs with 1 worker (in this process, its kernel loading included as each worker's
is) over 2 workers (target ≥ 1.8 on 2 cores). The runs use the studies' default integrator.
``study.ray.overhead_pct``: Ray's ``ray.util.multiprocessing.Pool`` with 2 workers against the
local pool with 2 workers on the same runs, in per cent of the local time (target ≤ 10 %); the
local Ray cluster is started before the clock runs (a cluster is there before a study starts).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

RUNS = 24  # 12 per worker: enough that each process's kernel loading (a few seconds) is a small part

STUDY = f"""
name = "bench"
scenarios = ["paper-sim-sine"]
controllers = ["afbsmc"]
[[design]]
grid = {{ seed = {list(range(1, RUNS + 1))} }}
"""


def _timed(study_path: Path, jobs: int, engine: str = "local") -> float:
    from hydroarm.study import load_study, run_study

    study = load_study(study_path)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        outcome = run_study(study, d, jobs=jobs, engine=engine, progress=False)
        wall = time.perf_counter() - t0
    assert all(r["status"] == "completed" for r in outcome.rows) and len(outcome.rows) == RUNS
    return wall


def run() -> dict:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "bench.toml"
        p.write_text(STUDY)
        t1 = _timed(p, 1)  # (first: this process then loads its kernels inside the timing, as a worker does)
        t2 = _timed(p, 2)
        out = {"study.local.runs_per_min": RUNS / t2 * 60.0, "study.local.speedup": t1 / t2}
        try:
            import ray
        except ImportError:
            return out
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
                 object_store_memory=80 * 1024 * 1024)
        try:
            t_ray = _timed(p, 2, engine="ray")
        finally:
            ray.shutdown()
        out["study.ray.overhead_pct"] = (t_ray - t2) / t2 * 100.0
        return out
