"""The loop's stops: a joint-limit violation, a stop request, SIGINT, a controller bug — each ends
at the safe command with a clear reason and a log that ``load_result`` opens."""

import math
import os
import re
import signal
import threading
import time
from dataclasses import replace

import numpy as np
import pytest
from hydroarm.control import Reference

from hydroarm.errors import ParameterError
from hydroarm.rig import (
    LiveFeed,
    SafetyLimits,
    SimRig,
    build_rig_controller,
    reference_table,
    run_loop,
)
from hydroarm.sim import load_result, load_scenario

from .helpers import EXP, ConstantCommand, FailingController, loose_limits


@pytest.fixture(scope="module")
def exp():
    return load_scenario(EXP, {"duration": 3.0})


def test_joint_limit_violation_stops_safely(exp, tmp_path):
    # the reference drives joint 2 from 50 deg up past a soft limit set at 60 deg
    limits = replace(SafetyLimits.default(), upper=np.radians([115.0, 60.0, 155.0]))
    rig = SimRig(exp)
    ctrl = build_rig_controller(exp, "fbsmc", 1000.0)
    n = 3000
    q_d = np.tile(np.asarray(exp.initial.q), (n, 1))
    q_d[:, 1] += np.radians(np.linspace(0.0, 30.0, n))  # 10 deg/s
    qd_d = np.zeros((n, 3))
    qd_d[:, 1] = math.radians(10.0)
    rep = run_loop(rig, ctrl, (q_d, qd_d, np.zeros((n, 3))), samples=n, limits=limits, log_dir=tmp_path / "log",
                   scenario=exp)
    assert rep.status == "stopped"
    assert rep.reason.startswith("safety: joint 2 angle 60.0") and "above its soft limit 60 [deg]" in rep.reason
    assert 0.9 < rep.samples / 1000 < 1.2  # 10 deg at 10 deg/s
    assert rep.safe and not rig.is_open
    log = load_result(tmp_path / "log")
    assert log.status == "stopped" and log.message == rep.reason
    assert len(log) == rep.samples and np.array_equal(log.u[-1], [0.0, 0.0, 0.0])  # the stopping sample: 0 V
    assert np.degrees(log.q_meas[-1, 1]) > 60.0 and np.degrees(log.q_meas[:-1, 1]).max() <= 60.0


class _ActAt(ConstantCommand):
    """Holds 0 V and calls ``action`` once when the loop's time reaches ``t_act``."""

    def __init__(self, t_act, action):
        super().__init__(1e-3, [0.0, 0.0, 0.0])
        self.t_act, self.action, self.done = t_act, action, False

    def update(self, t, m, r):
        if t >= self.t_act and not self.done:
            self.done = True
            self.action()
        return super().update(t, m, r)


def test_stop_event_ends_the_run(exp, tmp_path):
    stop = threading.Event()
    rig = SimRig(exp)
    rep = run_loop(rig, _ActAt(0.3, stop.set), Reference.hold(exp.initial.q), duration=10.0, warmup=0,
                   realtime=True, stop_event=stop, log_dir=tmp_path / "log", scenario=exp)
    assert rep.status == "stopped" and re.fullmatch(r"stop requested at t = 0\.3\d\d \[s\]", rep.reason), rep.reason
    assert 0.25 < rep.wall_s < 2.0 and rep.paced and rep.safe
    assert load_result(tmp_path / "log").status == "stopped"


def test_sigint_stops_between_periods_and_restores_the_handler(exp):
    before = signal.getsignal(signal.SIGINT)
    rig = SimRig(exp)
    rep = run_loop(rig, _ActAt(0.3, lambda: os.kill(os.getpid(), signal.SIGINT)), Reference.hold(exp.initial.q),
                   duration=10.0, warmup=0, realtime=True)
    assert rep.status == "stopped" and re.fullmatch(r"SIGINT at t = 0\.3\d\d \[s\]", rep.reason), rep.reason
    # the period running when the signal came finished (read, compute, write); the next one stopped
    # (a loaded machine may skip a few periods in between)
    assert 301 <= rep.periods <= 350, rep.periods
    assert signal.getsignal(signal.SIGINT) is before and rep.safe


def test_controller_bug_stops_safely_then_raises(exp, tmp_path):
    rig = SimRig(exp)
    with pytest.raises(ZeroDivisionError, match="controller bug"):
        run_loop(rig, FailingController(1e-3, 0.2), Reference.hold(exp.initial.q), duration=1.0,
                 log_dir=tmp_path / "log", scenario=exp)
    assert rig.safe and not rig.is_open
    log = load_result(tmp_path / "log")
    assert log.status == "error" and "ZeroDivisionError: controller bug at t = 0.200" in log.message
    assert len(log) == 200


def test_a_controller_failing_in_warm_up_leaves_the_rig_closed_and_safe(exp, tmp_path):
    rig = SimRig(exp)
    with pytest.raises(ZeroDivisionError):
        run_loop(rig, FailingController(1e-3, 0.0), Reference.hold(exp.initial.q), duration=1.0,
                 log_dir=tmp_path / "log", scenario=exp)
    assert rig.safe and not rig.is_open
    log = load_result(tmp_path / "log")
    assert log.status == "error" and "before the first period" in log.message and len(log) == 0


def test_controller_period_must_match_the_loop(exp):
    with pytest.raises(ParameterError, match=r"controller period dt = 0.002 \[s\] differs from the loop period"):
        run_loop(SimRig(exp), ConstantCommand(2e-3, [0, 0, 0]), Reference.hold(exp.initial.q), duration=0.1)


class _SlowView:
    """A stand-in for the MeshCat view that takes 50 ms per frame."""

    def __init__(self):
        self.updates = []

    def update(self, t, q, q_ref, kg):
        time.sleep(0.05)
        self.updates.append(t)

    def close(self):
        pass


@pytest.mark.wallclock
def test_a_slow_live_view_never_delays_the_loop(exp):
    view = _SlowView()
    feed = LiveFeed(None, max_fps=60.0, view_factory=lambda arm: view)
    rig = SimRig(exp)
    rep = run_loop(rig, build_rig_controller(exp, "pid", 1000.0), Reference.hold(exp.initial.q), duration=1.0,
                   realtime=True, viz=feed, limits=loose_limits())
    assert rep.completed
    assert rep.wall_s < 1.3  # 1 s of loop; 20 slow frames (1 s of drawing) ran beside it
    assert 5 <= len(view.updates) <= 25, len(view.updates)  # frames dropped, never queued


def test_reference_table_approach_is_continuous(exp, paper_arm):
    q0 = np.radians([120.0, 120.0, 10.0])  # the mechanical limits, where the bench starts
    q_d, qd_d, qdd_d = reference_table(exp.reference, 1000.0, 1.0, paper_arm, q0, approach_s=2.0)
    assert q_d.shape == (3000, 3) and np.allclose(q_d[0], q0) and np.allclose(qd_d[0], 0.0)
    # at the hand-over the approach meets the scenario's trajectory in position and velocity
    assert np.allclose(q_d[2000], np.radians([0.0, 50.0, 40.0]), atol=1e-9)
    assert np.abs(np.diff(q_d, axis=0)).max() < 3e-3 and np.abs(np.diff(qd_d, axis=0)).max() < 1e-2


@pytest.mark.parametrize("mode", ["sleep", "hybrid", "spin"])
def test_the_report_names_the_pacing_that_ran(exp, mode):
    from hydroarm.rig.timing import Pacing

    rig = SimRig(exp)
    ctrl = ConstantCommand(1e-3, [0.0, 0.0, 0.0])
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    rep = run_loop(rig, ctrl, Reference(np.asarray(exp.initial.q), np.zeros(3), np.zeros(3)), samples=100,
                   limits=loose_limits(), realtime=True, handle_signals=False, warmup=0,
                   pacing=Pacing(mode, rt_priority=0, lock_memory=False))
    pc = rep.timing["pacing"]
    assert rep.status == "completed" and pc["requested"] == mode
    assert pc["mode"] == mode or (mode == "spin" and pc["mode"] == "hybrid" and pc["fallback"])
    line = [s for s in rep.summary().splitlines() if s.startswith("pacing ")]
    assert len(line) == 1 and line[0].startswith(f"pacing {pc['mode']} (") and "stale reads" in line[0]
    assert affinity is None or os.sched_getaffinity(0) == affinity  # restored after the run


class _WallRig:
    """A wall-clocked rig that records the deadline and wait kind each loop read is given."""

    name, clock = "test-wall", "wall"

    def __init__(self, q) -> None:
        from hydroarm.control.interface import Measurement

        self.m = Measurement(0.0, np.asarray(q, float), np.zeros(3), np.full(6, 5e6), qd_measured=False)
        self.is_open, self.fresh, self.safe, self.safe_stop_error = True, True, True, None
        self.calls = []

    def read(self):
        self.calls.append((None, None, time.perf_counter()))
        return self.m

    def read_before(self, deadline, busy=True):
        self.calls.append((deadline, busy, time.perf_counter()))
        return self.m

    def write(self, u):
        pass

    def safe_stop(self):
        return True

    def stats(self):
        return {}


@pytest.mark.parametrize("mode, busy", [("sleep", False), ("hybrid", True)])
def test_each_wall_clock_read_is_given_the_next_deadline(exp, mode, busy):
    rig = _WallRig(exp.initial.q)
    rep = run_loop(rig, ConstantCommand(1e-3, np.zeros(3)), Reference(rig.m.q, np.zeros(3), np.zeros(3)),
                   samples=60, limits=loose_limits(), handle_signals=False, warmup=0, pacing=mode)
    loop_reads = [c for c in rig.calls if c[0] is not None]
    assert len(loop_reads) == rep.samples and {c[1] for c in loop_reads} == {busy}
    deadlines = np.array([c[0] for c in loop_reads])
    called = np.array([c[2] for c in loop_reads])
    # the deadline ahead, the period's end, not its start (a stall of this shared machine between
    # the wake-up and the read can make a few reads late)
    assert np.median(deadlines - called) > 0.0
    steps = np.round(np.diff(deadlines) / 1e-3)
    assert np.all(steps >= 1) and np.allclose(np.diff(deadlines), steps * 1e-3, atol=1e-9)  # on the grid t0 + k·T


def _spy_compiled_steps(monkeypatch):
    from hydroarm.sim import _loop

    calls = []
    inner = _loop.step_period

    def spy(*args):
        calls.append(1)
        return inner(*args)

    monkeypatch.setattr(_loop, "step_period", spy)
    return calls


@pytest.mark.parametrize("name", ["afbsmc", "pid"])
def test_built_in_controllers_run_compiled_and_log_what_the_python_step_logs(name, monkeypatch, tmp_path,
                                                                              paper_arm):
    """The compiled control step (one numba call a period) against ControlStep (update_record)
    on the same simulated rig: the logs agree to round-off (M, C, G of the compiled step are
    computed differently, tests/sim/test_compiled_step.py), the loop's own timing aside."""
    from hydroarm.rig import loop as rig_loop

    sc = load_scenario(EXP, {"duration": 0.4, "controller.name": name})
    ref = reference_table(sc.reference, 1000.0, 0.4, paper_arm, np.asarray(sc.initial.q))
    calls = _spy_compiled_steps(monkeypatch)
    fast = run_loop(SimRig(sc), build_rig_controller(sc, name, 1000.0), ref, duration=0.4,
                    log_dir=tmp_path / "fast", scenario=sc, warmup=5)
    assert fast.status == "completed" and len(calls) == 400 + 5
    monkeypatch.setattr(rig_loop, "compiled_control_step", lambda controller, layout: None)
    slow = run_loop(SimRig(sc), build_rig_controller(sc, name, 1000.0), ref, duration=0.4,
                    log_dir=tmp_path / "slow", scenario=sc, warmup=5)
    assert slow.status == "completed" and len(calls) == 405
    a, b = load_result(tmp_path / "fast"), load_result(tmp_path / "slow")
    assert len(a) == len(b) == 400
    assert np.abs(b.u).max() > 0.1
    for key in a.series:
        if key in ("wake_late_s", "compute_s", "cycle_s"):
            continue
        x, y = a.series[key], b.series[key]
        assert np.abs(x - y).max() <= 1e-9 * max(1.0, np.abs(y).max()), (key, np.abs(x - y).max())


def test_a_user_controller_runs_through_control_step(exp, monkeypatch):
    calls = _spy_compiled_steps(monkeypatch)
    rep = run_loop(SimRig(exp), ConstantCommand(1e-3, [0.1, -0.2, 0.05]), Reference.hold(exp.initial.q),
                   duration=0.05, limits=loose_limits())
    assert rep.status == "completed" and rep.samples == 50 and not calls


def test_the_wait_rehearses_the_compiled_step_and_the_run_logs_the_same(monkeypatch, tmp_path, paper_arm):
    """pacing.rehearse_s: the loop rehearses its compiled step inside the wait of (nearly) every
    period, and the log is bit for bit that of the same run without rehearsals."""
    from hydroarm.rig.timing import Pacing

    sc = load_scenario(EXP, {"duration": 0.3, "controller.name": "afbsmc"})
    ref = reference_table(sc.reference, 1000.0, 0.3, paper_arm, np.asarray(sc.initial.q))
    calls = _spy_compiled_steps(monkeypatch)
    logs = {}
    for label, lead in (("plain", 0.0), ("rehearsed", 2e-4)):
        n0 = len(calls)
        rep = run_loop(SimRig(sc), build_rig_controller(sc, "afbsmc", 1000.0), ref, duration=0.3,
                       log_dir=tmp_path / label, scenario=sc, warmup=5, realtime=True, handle_signals=False,
                       pacing=Pacing("hybrid", spin_s=5e-4, rehearse_s=lead))
        assert rep.status == "completed"
        logs[label] = (load_result(tmp_path / label), len(calls) - n0)
    (a, n_plain), (b, n_rehearsed) = logs["plain"], logs["rehearsed"]
    assert n_plain == 300 + 5
    assert n_rehearsed - n_plain >= 150  # rehearsed in most periods (a stalled VM skips a few)
    for key in a.series:
        if key not in ("wake_late_s", "compute_s", "cycle_s"):
            assert np.array_equal(a.series[key], b.series[key]), key
