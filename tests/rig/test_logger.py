"""The run log: loadable at any time, and after a kill of the loop process."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from hydroarm.rig import RunLog, recover_log
from hydroarm.sim import load_result

from .helpers import wait_for

COLS = {"t": 0, "q": 3, "q_d": 3, "u": 3, "saturated": 3, "d_hat": 3, "tau_load": 3, "payload_kg": 0}


def test_loadable_from_the_start_and_current_every_chunk(tmp_path):
    log = RunLog(tmp_path / "run", COLS, 5000, chunk_s=0.2, scenario_toml='name = "x"\n')
    try:
        first = load_result(tmp_path / "run")
        assert len(first) == 0 and first.status == "running"
        for k in range(1500):
            r = log.row(k)
            r[0] = k * 1e-3
            r[1:4] = k
            log.commit(k + 1)
        assert wait_for(lambda: len(load_result(tmp_path / "run")) == 1500, timeout=5.0)
        mid = load_result(tmp_path / "run")
        assert mid.status == "running" and np.array_equal(mid.q[-1], [1499.0] * 3)
    finally:
        out = log.close("completed", "duration reached")
    final = load_result(out)
    assert final.status == "completed" and final.message == "duration reached" and len(final) == 1500
    assert (out / "metrics.json").is_file() and not (out / "raw").exists()


def test_a_killed_loop_process_leaves_a_readable_log(tmp_path):
    code = textwrap.dedent(f"""
        import time
        from hydroarm.rig import RunLog
        log = RunLog({str(tmp_path / 'run')!r}, {COLS!r}, 100000, chunk_s=0.2)
        print("open", flush=True)
        for k in range(100000):
            log.row(k)[0] = k * 1e-3
            log.commit(k + 1)
            time.sleep(1e-3)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "open"
        time.sleep(1.0)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
        # the writer process notices and saves what reached the map
        assert wait_for(lambda: load_result(tmp_path / "run").status == "killed", timeout=10.0)
    finally:
        if p.poll() is None:
            p.kill()
    res = load_result(tmp_path / "run")
    assert len(res) > 300 and np.all(np.diff(res.t) > 0) and "without closing the log" in res.message
    # and if the writer had died too, the raw rows still rebuild the log
    os.remove(tmp_path / "run" / "result.npz")
    assert recover_log(tmp_path / "run") == len(res)
    assert len(load_result(tmp_path / "run")) == len(res)


def test_refuses_to_overwrite_a_run(tmp_path):
    from hydroarm.errors import RigError

    RunLog(tmp_path / "run", COLS, 10, writer=False).close("completed", "")
    with pytest.raises(RigError, match="already holds a run"):
        RunLog(tmp_path / "run", COLS, 10, writer=False)


@pytest.mark.skipif(not hasattr(os, "SCHED_IDLE"), reason="Linux scheduler classes")
def test_the_writer_process_runs_at_idle_priority(tmp_path):
    """The writer's snapshots never compete with the loop for a CPU (SCHED_IDLE, else nice 19)."""
    log = RunLog(tmp_path / "run", COLS, 100, chunk_s=0.2)
    try:
        pid = log._writer.pid
        policy = os.sched_getscheduler(pid)
        assert policy == os.SCHED_IDLE or os.getpriority(os.PRIO_PROCESS, pid) == 19
        assert os.sched_getscheduler(0) != os.SCHED_IDLE  # the loop process keeps its own
    finally:
        log.close("completed", "")
