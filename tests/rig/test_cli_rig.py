"""``hydroarm rig``: SIGINT and SIGTERM to a running ``rig run`` end at the safe command with a
readable log (Must-show 3); ``rig check``; user errors are one line and exit code 2."""

import select
import signal
import subprocess
import time

import numpy as np
import pytest

from hydroarm.sim import load_result

from .helpers import EXP, VirtualRigProcess, rig_command, wait_for


def _start_run(*args, timeout=90.0):
    p = subprocess.Popen(rig_command("run", *args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + timeout
    while time.monotonic() < end:  # wait for the run to start (bounded)
        r, _, _ = select.select([p.stdout], [], [], 1.0)
        if r:
            line = p.stdout.readline()
            if line.startswith("hydroarm rig run:") or not line:
                return p, line
    p.kill()
    raise AssertionError("hydroarm rig run did not start")


def test_sigint_to_rig_run_stops_safely_with_a_readable_log(tmp_path):
    out = tmp_path / "run"
    with VirtualRigProcess(duration=60) as vr:
        p, banner = _start_run("virtual", "--rig-set", f"udp.port={vr.port}",
                               "--rig-set", "safety.watchdog_periods=1000", "--rig-set", "safety.late_periods=1000",
                               "--rig-set", "safety.velocity_limit_rad_s=[10, 10, 10]",
                               "--scenario", EXP, "--controller", "fbsmc",
                               "--duration", "20", "--out", str(out))
        assert "fbsmc on virtual (udp, wall clock)" in banner, banner
        # the banner comes before the kernels load (seconds on a loaded machine): wait for the loop
        assert wait_for(lambda: _raw_count(out) > 1500, timeout=60.0), "the loop did not start"
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=30)
        counters = vr.stop()
    assert p.returncode == 130, (stdout, stderr)
    assert "stopped: SIGINT at t = " in stdout and "safe state: yes" in stdout
    log = load_result(out)
    assert log.status == "stopped" and log.message.startswith("SIGINT at t = ")
    assert 1000 < len(log) < 20000 and (out / "rig.toml").is_file()
    assert "byes 1" in counters  # the virtual rig got the safe command and BYE


def test_sigterm_to_rig_run_on_the_sim_rig(tmp_path):
    out = tmp_path / "run"
    p, banner = _start_run("sim", "--rig-set", "safety.watchdog_periods=1000", "--rig-set", "safety.late_periods=1000",
                           "--rig-set", "safety.velocity_limit_rad_s=[10, 10, 10]",
                           "--scenario", EXP, "--controller", "fbsmc", "--duration", "20", "--out", str(out))
    assert "fbsmc on sim (sim, simulated clock)" in banner, banner
    assert wait_for(lambda: _raw_count(out) > 800, timeout=60.0), "the loop did not start"
    p.send_signal(signal.SIGTERM)
    stdout, stderr = p.communicate(timeout=30)
    assert p.returncode == 143, (stdout, stderr)
    log = load_result(out)
    assert log.status == "stopped" and log.message.startswith("SIGTERM at t = ")
    assert np.isfinite(log.q).all() and len(log) > 500


def test_rig_check_prints_the_channel_table():
    r = subprocess.run(rig_command("check", "bench"), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "device Dev1, timing auto" in r.stdout
    assert "ao2" in r.stdout and "ctr2" in r.stdout and "20000" in r.stdout


def test_user_errors_are_one_line_and_exit_2(tmp_path):
    r = subprocess.run(rig_command("run", str(tmp_path / "missing.toml"), "--scenario", EXP), capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "missing.toml' does not exist" in r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "udp"\n[udp]\nhost = "10.1.2.3"\n')
    r = subprocess.run(rig_command("run", str(bad), "--scenario", EXP), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "udp.host" in r.stderr and "loopback only" in r.stderr


def _raw_count(out) -> int:
    try:
        return int(np.fromfile(out / "raw" / "count.i64", dtype=np.int64)[0])
    except (OSError, IndexError):
        return 0


@pytest.mark.long
def test_rig_recover_after_sigkill_gives_a_result_report_and_play_accept(tmp_path):
    """The loop and its log writer killed together (kill -9 of the process group: a power cut
    as far as the log knows); ``rig recover`` rebuilds the folder from its raw rows."""
    import os
    import sys

    out = tmp_path / "run"
    p = subprocess.Popen(rig_command("run", "sim", "--rig-set", "safety.watchdog_periods=1000",
                                     "--rig-set", "safety.late_periods=1000",
                                     "--rig-set", "safety.velocity_limit_rad_s=[10, 10, 10]",
                                     "--scenario", EXP, "--controller", "fbsmc", "--duration", "20",
                                     "--out", str(out)),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        end = time.monotonic() + 90.0
        while time.monotonic() < end and not p.stdout.readline().startswith("hydroarm rig run:"):
            assert p.poll() is None, p.stderr.read()
        assert wait_for(lambda: _raw_count(out) > 800, timeout=30.0)
        os.killpg(p.pid, signal.SIGKILL)  # the loop and the writer it started: nothing closes the log
        p.wait(timeout=10)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=10)
    p.stdout.close()
    p.stderr.close()
    time.sleep(0.2)
    n_raw = _raw_count(out)
    assert (out / "raw").is_dir() and load_result(out).status == "running"  # the writer never saw the end

    r = subprocess.run(rig_command("recover", str(out)), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"recovered {n_raw} samples" in r.stdout
    res = load_result(out)
    assert res.status == "killed" and len(res) == n_raw and "recovered from the raw rows" in res.message
    assert np.all(np.diff(res.t) > 0) and np.isfinite(res.q).all()
    assert np.abs(res.ee).max() > 0.1 and (out / "metrics.json").is_file()  # end-effector series filled in

    cli = [sys.executable, "-m", "hydroarm.cli"]
    rep = subprocess.run([*cli, "report", str(out), "--out", str(tmp_path / "figures")], capture_output=True,
                         text=True, timeout=300)
    assert rep.returncode == 0, rep.stderr
    assert "partial results" in rep.stdout and "killed" in rep.stdout
    html = tmp_path / "run.html"
    play = subprocess.run([*cli, "play", str(out), "--html", str(html)], capture_output=True, text=True,
                          timeout=300)
    assert play.returncode == 0, play.stderr
    assert html.stat().st_size > 10_000


def test_rig_recover_refuses_a_closed_run_in_one_line(tmp_path):
    from hydroarm.rig import RunLog

    from .test_logger import COLS

    RunLog(tmp_path / "done", COLS, 10, writer=False).close("completed", "")
    r = subprocess.run(rig_command("recover", str(tmp_path / "done")), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert "it is a closed run: nothing to recover" in r.stderr
    r = subprocess.run(rig_command("recover", str(tmp_path / "nowhere")), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "is not a folder" in r.stderr
