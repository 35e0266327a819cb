"""``hydroarm rig run virtual`` and the virtual rig agree on the scenario, a run past the
deadline-miss threshold ends non-zero, and a rig that is gone is not reported as safe."""

from __future__ import annotations

import json
import subprocess

import pytest

from hydroarm.rig import protocol as P
from hydroarm.rig.loop import LoopReport
from hydroarm.rig.runner import check_deadlines
from hydroarm.sim import load_scenario

from .helpers import EXP, VirtualRigProcess, rig_command


def test_scenario_identity_follows_what_the_rig_simulates():
    noload, five = load_scenario(EXP), load_scenario("paper-exp-sine-5kg")
    assert P.scenario_identity(noload) != P.scenario_identity(five)  # another payload schedule
    other_ref = load_scenario(EXP, overrides={"reference.period": 7.0})
    assert P.scenario_identity(other_ref) == P.scenario_identity(noload)  # the reference is the client's
    heavier = load_scenario(EXP, overrides={"arm.mass_scale": 1.1})
    assert P.scenario_identity(heavier) != P.scenario_identity(noload)


def test_rig_run_refuses_a_virtual_rig_of_another_scenario(tmp_path):
    with VirtualRigProcess(duration=60, scenario=EXP) as vr:
        r = subprocess.run(rig_command("run", "virtual", "--rig-set", f"udp.port={vr.port}",
                                       "--scenario", "paper-exp-sine-5kg", "--duration", "1",
                                       "--out", str(tmp_path / "run")),
                           capture_output=True, text=True, timeout=120)
        counters = vr.stop()
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "serves scenario 'paper-exp-sine-noload'" in lines[0] and "--scenario paper-exp-sine-5kg" in lines[0]
    assert not (tmp_path / "run" / "result.npz").exists()
    assert "byes 1" in counters  # the client left the rig at the safe command


def _report(pct, status="completed", log_dir=None):
    return LoopReport(status=status, reason="trajectory done", samples=1000, periods=1000, rate_hz=1000.0,
                      clock="wall", paced=True, wall_s=1.0, safe=True,
                      timing={"missed_deadlines": int(10 * pct), "missed_deadlines_pct": pct}, log_dir=log_dir)


def test_too_many_missed_deadlines_is_degraded(tmp_path):
    (tmp_path / "meta.json").write_text(json.dumps({"status": "completed", "message": "trajectory done"}))
    rep = check_deadlines(_report(49.0, log_dir=str(tmp_path)), 5.0)
    assert rep.status == "degraded" and "49.0 %" in rep.reason and "max_missed_deadlines_pct = 5 %" in rep.reason
    assert json.loads((tmp_path / "meta.json").read_text())["status"] == "degraded"
    assert check_deadlines(_report(4.9), 5.0).status == "completed"
    assert check_deadlines(_report(49.0, status="stopped"), 5.0).status == "stopped"  # a stop says more
    simulated = _report(49.0)
    simulated.clock = "simulated"  # the plant waits for the loop: late periods change nothing
    assert check_deadlines(simulated, 5.0).status == "completed"


@pytest.mark.long
def test_rig_run_past_the_threshold_exits_non_zero(tmp_path):
    """A threshold of 0 %: any missed deadline of this loaded machine's run makes it degraded;
    a run that missed none stays completed (both checked against the log)."""
    from hydroarm.sim import load_result

    out = tmp_path / "run"
    with VirtualRigProcess(duration=60, scenario=EXP) as vr:
        r = subprocess.run(rig_command("run", "virtual", "--rig-set", f"udp.port={vr.port}",
                                       "--rig-set", "safety.max_missed_deadlines_pct=0",
                                       "--rig-set", "pacing.mode=hybrid",  # leave the rig process the CPU
                                       "--rig-set", "safety.watchdog_periods=1000",
                                       "--rig-set", "safety.late_periods=1000",
                                       "--rig-set", "safety.velocity_limit_rad_s=[10, 10, 10]",  # a stall is no stop
                                       "--scenario", EXP, "--duration", "1", "--approach", "0", "--out", str(out)),
                           capture_output=True, text=True, timeout=120)
    log = load_result(out)
    missed = log.meta["loop_report"]["timing"]["missed_deadlines"]
    if missed:
        assert r.returncode == 1 and "degraded: missed" in r.stdout and log.status == "degraded", r.stdout
    else:
        assert r.returncode == 0 and log.status == "completed", r.stdout


@pytest.mark.long
def test_a_rig_gone_before_bye_is_not_safe(tmp_path):
    """The virtual rig killed mid-run: the BYE is refused ("connection refused"), so the summary
    must not confirm the safe state."""
    import select
    import time

    vr = VirtualRigProcess(duration=60, scenario=EXP)
    p = subprocess.Popen(rig_command("run", "virtual", "--rig-set", f"udp.port={vr.port}",
                                     "--rig-set", "safety.watchdog_periods=100000",
                                     "--rig-set", "safety.late_periods=100000",
                                     "--rig-set", "safety.max_missed_deadlines_pct=100",
                                     "--rig-set", "pacing.mode=hybrid",
                                     "--scenario", EXP, "--duration", "3", "--approach", "0",
                                     "--out", str(tmp_path / "run")),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 90
    while time.monotonic() < end:
        r, _, _ = select.select([p.stdout], [], [], 1.0)
        if r and p.stdout.readline().startswith("hydroarm rig run:"):
            break
    time.sleep(1.0)
    vr.kill()
    out, err = p.communicate(timeout=60)
    assert "Traceback" not in err, err
    assert "safe_stop_error" in out, out
    assert "safe state: NOT CONFIRMED" in out and "safe state: yes" not in out, out
