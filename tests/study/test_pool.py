"""The local pool's workers: forked from a warmed-up parent where that is safe, spawned otherwise;
either way the table is the one a single process writes, and a forked worker takes a worker's signal
handling, not the parent's."""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from hydroarm.study import engine, load_study, run_study

STUDY = """
name = "pool"
scenarios = ["paper-sim-sine"]
controllers = ["pid", "afbsmc"]
[set]
duration = 0.2
[[design]]
grid = { "plant.flow_gain_scale" = [0.9, 1.2], seed = [3, 8] }
"""

TIMING = ("wall_s", "cpu_s", "worker_pid")

linux_fork = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers are forked on Linux only")


def _table(rows):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def _same(a, b) -> bool:
    return (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)) or a == b


@linux_fork
def test_a_fresh_process_forks_and_one_with_another_thread_spawns():
    code = "from hydroarm.study.engine import start_method; print(start_method())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "fork"
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, daemon=True)
    t.start()
    try:
        assert engine.start_method() == "spawn"  # a live thread could hold a lock a fork would copy
    finally:
        stop.set()
        t.join()


def test_the_progress_bar_starts_no_thread(capsys):
    before = threading.active_count()
    bar = engine._Progress(total=5, initial=1, desc="pool", enabled=True, quiet_interval=0.0)
    try:
        for status in ("completed", "diverged"):
            bar.done({"status": status, "message": "m"}, "a run")
        assert threading.active_count() == before
    finally:
        bar.close()
    assert "diverged: a run: m" in capsys.readouterr().err


@linux_fork
def test_forked_and_spawned_workers_give_the_table_of_one_process(tmp_path, monkeypatch):
    p = tmp_path / "s.toml"
    p.write_text(STUDY)
    study = load_study(p)
    inline = run_study(study, tmp_path / "one", jobs=1, progress=False).rows
    assert len(inline) == 8 and all(r["status"] == "completed" for r in inline)
    tables = {}
    for method in ("fork", "spawn"):
        monkeypatch.setattr(engine, "start_method", lambda m=method: m)
        parent_warm = []

        def spy(warm, seen=parent_warm, real=engine.warm_up):
            seen.append(len(warm))
            real(warm)

        monkeypatch.setattr(engine, "warm_up", spy)
        rows = run_study(study, tmp_path / method, jobs=2, progress=False).rows
        monkeypatch.undo()
        # forked: this process warmed up (both controllers) before the fork; spawned: the workers did
        assert parent_warm == ([2] if method == "fork" else [])
        pids = {r["worker_pid"] for r in rows}  # (a worker that starts first may take all 8 short runs)
        assert 1 <= len(pids) <= 2 and os.getpid() not in pids, (method, pids)
        tables[method] = _table(rows)
    for method, table in tables.items():
        assert len(table) == len(inline)
        for r1, r2 in zip(_table(inline), table, strict=True):
            assert r1.keys() == r2.keys(), method
            for k in r1:
                assert _same(r1[k], r2[k]), (method, r1["run_id"], k, r1[k], r2[k])


def _worker_body(ready) -> None:
    engine.init_worker([])
    ready.set()
    time.sleep(60)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@linux_fork
def test_a_forked_worker_ignores_ctrl_c_and_ends_on_sigterm_despite_the_parents_handlers():
    """The parent (the CLI) turns SIGINT and SIGTERM into exceptions; a forked worker starts with
    those handlers and must replace them, or a SIGTERM from the parent would be an exception the
    pool's worker loop catches and survives."""
    ctx = mp.get_context("fork")
    old = {s: signal.signal(s, _raise_interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        ready = ctx.Event()
        proc = ctx.Process(target=_worker_body, args=(ready,))
        proc.start()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    try:
        assert ready.wait(60)
        os.kill(proc.pid, signal.SIGINT)
        proc.join(1.0)
        assert proc.is_alive()  # Ctrl-C is the parent's to handle
        proc.terminate()
        proc.join(30)
        assert proc.exitcode == -signal.SIGTERM
    finally:
        if proc.is_alive():
            proc.kill()
            proc.join()
