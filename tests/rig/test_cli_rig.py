"""``hydroarm rig``: SIGINT and SIGTERM to a running ``rig run`` end at the safe command with a
readable log (Must-show 3); ``rig check``; user errors are one line and exit code 2."""

import select
import signal
import subprocess
import time

import numpy as np

from hydroarm.sim import load_result

from .helpers import EXP, VirtualRigProcess, rig_command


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
        time.sleep(2.0)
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
    time.sleep(1.5)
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
