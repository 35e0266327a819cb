"""Running a study: each (case, controller) is one run on a worker; rows are kept as runs end.

Two engines give the same table for the same file (runs are deterministic, seeded, and rows are
put in table order at the end):

- ``local`` (default): a process pool (:class:`concurrent.futures.ProcessPoolExecutor`) of
  ``jobs`` workers, all cores by default;
- ``ray``: one Ray task per run on a Ray cluster (``address``: a running cluster's address,
  ``"auto"``, or None for a local one started here), ``jobs`` of them in flight (the cluster's
  CPUs by default), each new one submitted as one ends so that no worker waits while runs are
  left.

The kernels are loaded (or compiled) once per process by :func:`warm_up`, which simulates a few
samples of every controller, so runs after that pay no compilation. The local pool's workers are
forked from this process after it has warmed up (:func:`start_method`), so they start with
hydroarm imported and the kernels loaded and end without tearing the interpreter down; where a
fork is not safe they are spawned and each warms up on its own, as every Ray worker does in its
first task (:func:`run_one_warm`). A run
that diverges or raises is a row with its status and message. Ctrl-C (SIGINT) stops the pool,
keeps every finished row (they are on disk as soon as they end) and writes the tables.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path

from hydroarm.errors import HydroarmError
from hydroarm.study.spec import Study, run_id
from hydroarm.study.table import DONE, RowLog, flatten_metrics, write_tables

__all__ = ["ENGINES", "StudyOutcome", "connect_ray", "ray_rows", "run_study"]

ENGINES = ("local", "ray")
RUNS = "runs"  # folder of kept result folders
COLUMNS = "columns.json"  # which table columns are parameters, which are metrics


# ---------------------------------------------------------------- worker side (picklable, top level)

def warm_up(warm: list[tuple[str, dict]]) -> None:
    """Load the kernels by simulating a few samples of each (scenario, overrides)."""
    import dataclasses

    from hydroarm.errors import SimulationDiverged
    from hydroarm.sim import load_scenario, simulate

    for source, overrides in warm:
        sc = load_scenario(source, overrides=overrides)
        short = dataclasses.replace(sc, duration=5 * sc.dt_control,
                                    payload=dataclasses.replace(sc.payload, times=(0.0,),
                                                                masses=(sc.payload.masses[0],)))
        try:
            simulate(short, progress=False)
        except SimulationDiverged:
            pass


_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def init_worker(warm: list[tuple[str, dict]], ignore_sigint: bool = True) -> None:
    """Once per worker: the signal handling of a worker, then :func:`warm_up` (a forked worker
    gets ``warm = []``: it inherited the loaded kernels)."""
    if ignore_sigint:  # the parent decides what a Ctrl-C does; a worker just gets stopped
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        # a forked worker inherits the parent's handlers; SIGTERM (how the parent stops it) must end it
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        if hasattr(signal, "pthread_sigmask"):
            signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)  # blocked while it was forked
    warm_up(warm)


def run_one(task: dict) -> dict:
    """One run: a row with status, message, metrics, wall and CPU time (never raises)."""
    from hydroarm.errors import SimulationDiverged
    from hydroarm.sim import load_scenario, simulate

    row = {"run_id": task["run_id"], "status": "completed", "message": ""}
    wall0, cpu0 = time.perf_counter(), time.process_time()
    res = None
    try:
        sc = load_scenario(task["scenario"], overrides=task["overrides"])
        row["integrator"] = describe_integrator(sc.integrator)
        try:
            res = simulate(sc, progress=False)
        except SimulationDiverged as exc:
            res = getattr(exc, "result", None)
            row["status"], row["message"] = "diverged", str(exc)
        if res is not None:
            row.update(flatten_metrics(res.metrics()))
    except Exception as exc:  # noqa: BLE001 — a run's own failure is a row, never a crashed study
        row["status"] = "error"
        row["message"] = f"{type(exc).__name__}: {exc}".splitlines()[0][:500]
        row["traceback"] = traceback.format_exc(limit=6)[-2000:]
    row["wall_s"] = time.perf_counter() - wall0
    row["cpu_s"] = time.process_time() - cpu0
    keep = task.get("keep_dir")
    if keep and res is not None and (task["keep"] == "all" or row["status"] != "completed"):
        try:
            res.save(keep)
            row["result_dir"] = keep
        except HydroarmError as exc:
            row["message"] = (row["message"] + f"; result not saved: {exc}").lstrip("; ")
    row["worker_pid"] = os.getpid()
    return row


# ---------------------------------------------------------------- parent side

class StudyOutcome:
    """What :func:`run_study` did: rows in table order, and counts."""

    def __init__(self, rows, ran, skipped, interrupted, directory, tables):
        self.rows, self.ran, self.skipped = rows, ran, skipped
        self.interrupted, self.directory, self.tables = interrupted, directory, tables

    @property
    def failed(self) -> int:
        return sum(r.get("status") != "completed" for r in self.rows)


def _tasks(study: Study, todo: list[tuple], out: Path) -> list[dict]:
    keep = study.file.keep
    tasks = []
    for case, ctrl in todo:
        rid = run_id(case, ctrl)
        tasks.append({"run_id": rid, "scenario": case.scenario_path, "keep": keep,
                      "overrides": {**case.overrides, "controller.name": ctrl},
                      "keep_dir": str(out / RUNS / rid) if keep != "none" else None})
    return tasks


def _warm_list(study: Study) -> list[tuple[str, dict]]:
    first = study.cases[0]
    return [(first.scenario_path, {**first.overrides, "controller.name": c}) for c in study.controllers]


def _case_columns(case, ctrl: str) -> dict:
    cols = {"run_id": run_id(case, ctrl), "case_id": case.case_id, "case": case.index,
            "scenario": case.scenario, "design": case.design, "controller": ctrl, "seed": case.seed}
    cols.update(param_columns(case.params))
    return cols


def param_columns(params: dict) -> dict:
    """A case's parameters as columns: a list value ``payload.masses`` -> ``payload.masses_1``, ..."""
    cols = {}
    for k, v in params.items():
        if isinstance(v, (list, tuple)):
            for i, x in enumerate(v, start=1):
                cols[f"{k}_{i}"] = x
        else:
            cols[k] = v
    return cols


FIRST_COLUMNS = ["run_id", "case_id", "case", "scenario", "design", "controller", "seed", "status", "message"]
TAIL_COLUMNS = ("integrator", "wall_s", "cpu_s", "worker_pid", "result_dir", "traceback")


def describe_integrator(ig) -> str:
    """The plant integrator of a scenario's ``[integrator]`` section, in words, with its tolerances."""
    if ig.method == "rk4":
        return "RK4 at the scenario's fixed dt_plant"
    return (f"{ig.method.upper()}, rtol {ig.rtol:g}, atol {ig.atol_angle_rad:g} rad / {ig.atol_velocity_rad_s:g} "
            f"rad/s / {ig.atol_pressure_Pa:g} Pa, max step {ig.max_step:g} s")


def table_rows(study: Study, done: dict[str, dict]) -> list[dict]:
    """The study's rows in table order (runs not done yet are left out)."""
    rows = []
    for case, ctrl in study.runs():
        r = done.get(run_id(case, ctrl))
        if r is None:
            continue
        row = _case_columns(case, ctrl)
        row["status"], row["message"] = r.get("status"), r.get("message", "")
        for k, v in r.items():
            if k not in row and k not in TAIL_COLUMNS:
                row[k] = v
        for k in TAIL_COLUMNS:
            if k in r:
                row[k] = r[k]
        # what reruns it: hydroarm run <scenario_path> --controller <c> --set <key>=<value> ...
        row["scenario_path"] = case.scenario_path
        row["overrides"] = json.dumps(case.overrides, separators=(", ", ": "))
        rows.append(row)
    return rows


def column_kinds(study: Study, rows: list[dict]) -> dict[str, list[str]]:
    """Which columns are the case's parameters and which are the runs' metrics."""
    params: list[str] = []
    for case in study.cases:
        params += [k for k in param_columns(case.params) if k not in params]
    known = set(FIRST_COLUMNS) | set(TAIL_COLUMNS) | set(params) | {"scenario_path", "overrides"}
    metrics: list[str] = []
    for r in rows:
        metrics += [k for k in r if k not in known and k not in metrics]
    return {"params": params, "metrics": metrics}


class _Progress:
    """One bar over all runs with ETA; a line per failure. Off a terminal the bar is a plain
    line at most every ``quiet_interval`` seconds."""

    def __init__(self, total: int, initial: int, desc: str, enabled: bool, quiet_interval: float = 30.0):
        self.bar = None
        self.tty = tty = sys.stderr.isatty()
        if not enabled:
            return
        from tqdm import tqdm

        class Bar(tqdm):
            # no monitor thread (tqdm's default starts one): the local pool forks its workers only
            # from a process without other Python threads; with miniters = 1 the bar needs none
            monitor_interval = 0

        self.bar = Bar(total=total, initial=initial, desc=desc, unit="run", dynamic_ncols=True,
                       file=sys.stderr if tty else _Lines(sys.stderr), mininterval=0.5 if tty else quiet_interval,
                       maxinterval=quiet_interval if not tty else 10.0, miniters=1, ascii=not tty, smoothing=0.1)

    def done(self, row: dict, label: str) -> None:
        if row["status"] != "completed":
            line = f"  {row['status']}: {label}: {row['message']}"
            if self.bar is not None and self.tty:
                self.bar.write(line, file=sys.stderr)
            else:  # off a terminal the bar is plain lines: no need to clear it
                print(line, file=sys.stderr, flush=True)
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class _Lines:
    """A file for tqdm off a terminal: each refresh as its own line (no carriage returns)."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, s: str) -> None:
        s = s.replace("\r", "").replace("\x1b[A", "").strip()
        if s:
            self.stream.write(s + "\n")

    def flush(self) -> None:
        self.stream.flush()


def start_method() -> str:
    """How the local pool starts its workers: ``"fork"`` when it is safe, else ``"spawn"``.

    A forked worker begins as a copy of this process (hydroarm imported, the kernels loaded by
    :func:`warm_up`), which saves each worker the seconds of imports and kernel loading a spawned
    one repeats, and it ends with ``os._exit`` instead of tearing the interpreter down. A fork
    copies only the thread that calls it, so it is used only on Linux (macOS system libraries are
    not fork-safe) and only when no other Python thread is alive (one could hold a lock the copy
    would then wait for forever: a live Ray driver, a Jupyter kernel, a leftover pool) and numba's
    parallel thread pool was not started. The native threads an import leaves here are the BLAS
    pools of numpy and scipy (OpenBLAS) and pyarrow's jemalloc thread, which stop and restart
    around a fork through their ``pthread_atfork`` handlers."""
    import multiprocessing as mp
    import threading

    if not sys.platform.startswith("linux") or "fork" not in mp.get_all_start_methods():
        return "spawn"
    if threading.active_count() > 1:
        return "spawn"
    parallel = sys.modules.get("numba.np.ufunc.parallel")
    if parallel is not None and getattr(parallel, "_is_initialized", False):
        return "spawn"
    return "fork"


def _started() -> bool:
    return True


def local_pool(jobs: int, warm: list[tuple[str, dict]]):
    """A ``ProcessPoolExecutor`` of ``jobs`` study workers, started: forked from this process
    after it loaded the kernels (:func:`warm_up`) where :func:`start_method` finds that safe,
    else spawned, each loading them in :func:`init_worker`. The studies' and the tuner's pools."""
    import multiprocessing as mp
    import warnings
    from concurrent.futures import ProcessPoolExecutor

    method = start_method()
    if method == "fork":  # this process loads the kernels once; the forked workers inherit them
        warm_up(warm)
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context(method), initializer=init_worker,
                               initargs=([] if method == "fork" else warm,))
    if method == "fork":
        # The first task forks every worker. The stop signals wait until the workers have set their
        # own handling (a worker must not run the parent's handler), then reach this process.
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
        try:
            with warnings.catch_warnings():
                # Python >= 3.12 warns at any fork while native threads exist; the ones here are
                # fork-aware (start_method)
                warnings.filterwarnings("ignore", message=r".*use of fork\(\) may lead to deadlocks",
                                        category=DeprecationWarning)
                first = pool.submit(_started)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        first.result()
    return pool


def _local_results(tasks, jobs, warm, sink: Callable[[dict], None]) -> None:
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    if jobs == 1:  # in this process: same code path as a worker, no pool
        warm_up(warm)
        for t in tasks:
            sink(run_one(t))
        return
    pool = local_pool(jobs, warm)
    pending = set()
    it = iter(tasks)
    try:
        def refill():
            while len(pending) < 2 * jobs:  # a short queue: Ctrl-C has little to cancel
                t = next(it, None)
                if t is None:
                    return
                pending.add(pool.submit(run_one, t))

        refill()
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                pending.discard(f)
                sink(f.result())
            refill()
    except BrokenProcessPool as exc:
        raise HydroarmError(f"a worker process died ({exc}); finished rows are kept, run the study again "
                            "to resume") from None
    except BaseException:
        for f in pending:
            f.cancel()
        procs = list(getattr(pool, "_processes", {}).values())  # stop runs in progress now
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            p.terminate()
        for p in procs:
            p.join(5)
        raise
    pool.shutdown(wait=True)


_WARMED: list = []  # the warm lists this process has run (a Ray worker runs many tasks)


def run_one_warm(task: dict, warm: list[tuple[str, dict]]) -> dict:
    """:func:`run_one` in a Ray worker: the first task of each worker process loads the kernels
    (:func:`warm_up`, outside the run's own timing), later ones find them loaded."""
    if warm not in _WARMED:
        init_worker(warm, False)  # Ray handles a worker's signals
        _WARMED.append(warm)
    return run_one(task)


def ray_rows(tasks: list[dict], jobs: int, warm: list[tuple[str, dict]]):
    """Yield ``(i, row)`` for ``tasks[i]`` as its run ends, each run a Ray task on the cluster
    this process is connected to: at most ``jobs`` in flight, the next submitted as soon as one
    ends, so Ray's scheduler gives it to whichever worker is free. Closing the generator (or an
    interrupt while it waits) cancels the runs in progress. The studies' and the tuner's Ray path."""
    import ray

    remote = ray.remote(num_cpus=1, max_retries=0)(run_one_warm)
    warm_ref = ray.put(warm)
    pending: dict = {}
    todo = iter(enumerate(tasks))

    def submit() -> None:
        nxt = next(todo, None)
        if nxt is not None:
            pending[remote.remote(nxt[1], warm_ref)] = nxt[0]

    try:
        for _ in range(jobs):
            submit()
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i = pending.pop(ref)
                submit()
                yield i, ray.get(ref)
    finally:
        for ref in pending:  # an interrupt or an error: stop the runs in progress
            ray.cancel(ref, force=True)


def connect_ray(address: str | None) -> bool:
    """Connect to the Ray cluster at ``address`` (None: start a local one) unless this process
    already is; returns whether it connected here (then it should ``ray.shutdown()`` at the end)."""
    try:
        import ray
    except ImportError:
        raise HydroarmError("--engine ray needs Ray: pip install 'hydroarm[cluster]'") from None
    if ray.is_initialized():
        return False
    ray.init(address=address, include_dashboard=False, log_to_driver=False)
    return True


def _ray_results(tasks, jobs, warm, address, sink: Callable[[dict], None]) -> None:
    import contextlib

    started = connect_ray(address)
    try:
        import ray

        if jobs is None:
            jobs = max(1, int(ray.cluster_resources().get("CPU", 1)))
        with contextlib.closing(ray_rows(tasks, jobs, warm)) as rows:
            for _, row in rows:
                sink(row)
    finally:
        if started:
            import ray

            ray.shutdown()


def run_study(study: Study, out: str | Path, jobs: int | None = None, engine: str = "local",
              address: str | None = None, progress: bool = True) -> StudyOutcome:
    """Run the study's runs not already in ``out`` and write its tables; returns a StudyOutcome.

    ``KeyboardInterrupt`` is caught: the finished rows are kept and written, and the outcome has
    ``interrupted = True``."""
    if engine not in ENGINES:
        raise HydroarmError(f"--engine: {engine!r} is not one of {', '.join(ENGINES)}")
    if jobs is not None and jobs < 1:
        raise HydroarmError(f"--jobs: must be >= 1, got {jobs}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.toml").write_text(study.text)
    log = RowLog(out)
    done = {k: r for k, r in log.read().items() if r.get("status") in DONE}
    todo = [(c, k) for c, k in study.runs() if run_id(c, k) not in done]
    total = len(todo) + sum(1 for c, k in study.runs() if run_id(c, k) in done)
    labels = {run_id(c, k): _label(c, k) for c, k in todo}
    if engine == "local" and jobs is None:
        jobs = os.cpu_count() or 1
    bar = _Progress(total, total - len(todo), study.name, progress)
    interrupted = False
    with log.open() as appender:
        def sink(row):
            appender.append(row)
            bar.done(row, labels.get(row["run_id"], row["run_id"]))

        try:
            if todo:
                tasks = _tasks(study, todo, out)
                warm = _warm_list(study)
                if engine == "local":
                    _local_results(tasks, min(jobs, len(tasks)), warm, sink)
                else:
                    _ray_results(tasks, jobs, warm, address, sink)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            bar.close()
    # the table holds what is on disk: a Ctrl-C that lands while a row is being written (during its
    # fsync, say) cannot leave a row in rows.jsonl that the table lacks
    before = done
    done = {k: r for k, r in log.read().items() if r.get("status") in DONE}
    ran = len(done.keys() - before.keys())
    rows = table_rows(study, done)
    tables = write_tables(out, rows, FIRST_COLUMNS)
    (out / COLUMNS).write_text(json.dumps(column_kinds(study, rows), indent=1))
    return StudyOutcome(rows, ran, total - len(todo), interrupted, out, tables)


def _label(case, ctrl: str) -> str:
    shown = ", ".join(f"{k}={v}" for k, v in case.params.items())
    return f"{case.scenario} [{ctrl}] case {case.case_id}" + (f" ({shown})" if shown else "")
