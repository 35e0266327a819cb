"""Pacing on absolute deadlines (no drift) and the timing summary."""

import time

import numpy as np
import pytest

from hydroarm.rig import Pacer, timing_summary


@pytest.mark.wallclock
def test_absolute_deadlines_do_not_drift():
    p = Pacer(1e-3)
    t0 = p.start(lead=1e-3)
    wakes = []
    for k in range(300):
        wakes.append(p.wait(k))
        if k == 100:
            time.sleep(3e-3)  # a late period must not shift the later deadlines
    wakes = np.array(wakes)
    assert np.all(wakes >= t0 + np.arange(300) * 1e-3)  # never early
    # after the hiccup, the deadlines are where they were: the last wake is near t0 + 299 ms
    assert wakes[-1] - (t0 + 0.299) < 5e-3


def test_summary_figures():
    T = 1e-3
    wake = np.arange(1000) * T + np.r_[np.zeros(999), 2e-4]
    s = timing_summary(T, wake, np.full(1000, 1e-5), np.linspace(0, 1e-4, 1000), np.full(1000, 2e-4), 5, 1000)
    assert s["compute_max_us"] == pytest.approx(100.0) and s["compute_p50_us"] == pytest.approx(50.0)
    assert s["missed_deadlines_pct"] == pytest.approx(0.5) and s["period_jitter_max_us"] == pytest.approx(200.0)


def _affinity():
    import os

    return os.sched_getaffinity(0)


needs_affinity = pytest.mark.skipif(not hasattr(__import__("os"), "sched_setaffinity"),
                                    reason="CPU affinity is Linux-only")


@needs_affinity
def test_spin_pins_the_loop_to_one_cpu_and_restores_it():
    from hydroarm.rig.timing import Pacing, engage_pacing

    before = _affinity()
    if len(before) < 2:
        pytest.skip("needs two usable CPUs")
    st = engage_pacing(Pacing("spin", cpu=min(before), rt_priority=0, lock_memory=False))
    try:
        assert st.mode == "spin" and not st.fallback and st.cpu == min(before)
        assert _affinity() == {min(before)}
        assert st.describe().startswith(f"spin (CPU {min(before)}, normal)")
    finally:
        st.restore()
    assert _affinity() == before


@needs_affinity
def test_spin_falls_back_to_hybrid_with_the_reason_when_no_cpu_can_be_given():
    from hydroarm.rig.timing import Pacing, engage_pacing

    before = _affinity()
    st = engage_pacing(Pacing("spin", cpu=4095, rt_priority=0))
    try:
        assert st.mode == "hybrid" and st.requested == "spin" and _affinity() == before
        assert "pacing.cpu = 4095 is not among the CPUs" in st.fallback or "needs a CPU of its own" in st.fallback
        line = st.describe()
        assert line.startswith("hybrid (normal) instead of spin: ") and "\n" not in line
        assert not st.memory_locked  # the lock belongs to spin only
    finally:
        st.restore()


def test_each_mode_waits_its_own_way():
    from hydroarm.rig.timing import Pacing

    assert Pacing("sleep").pacer(1e-3).spin_s == 0.0 and not Pacing("sleep").busy_read
    assert Pacing("hybrid", spin_s=3e-4).pacer(1e-3).spin_s == 3e-4 and Pacing("hybrid").busy_read
    spin = Pacing("spin", yield_s=4e-5).pacer(1e-3)
    assert spin.spin_s == 1e-3 and spin.yield_s == 4e-5 and Pacing("spin").busy_read
    with pytest.raises(Exception, match="pacing mode 'fast' is not one of sleep, hybrid, spin"):
        Pacing("fast")


def test_pacing_from_the_rig_file_in_si_units():
    from hydroarm.rig import load_rig_config

    cfg = load_rig_config("virtual", {"pacing.spin_ms": 0.4, "pacing.yield_us": 80.0})
    p = cfg.pacing.to_pacing()
    assert p.mode == "spin" and p.spin_s == pytest.approx(4e-4) and p.yield_s == pytest.approx(8e-5)
    assert load_rig_config("sim").pacing.mode == "hybrid"
    for override, message in [({"pacing.mode": "fast"}, "pacing.mode: 'fast' is not one of 'sleep', 'hybrid', 'spin'"),
                              ({"pacing.yield_us": -5.0}, r"pacing.yield_us: must be >= 0 \[us\], got -5"),
                              ({"udp.read_margin_ms": 500.0}, r"udp.read_margin_ms: must be <= 100 \[ms\], got 500")]:
        with pytest.raises(Exception, match=message):
            load_rig_config("virtual", override)


def test_rt_throttling_is_read_from_the_kernel_settings(tmp_path):
    from hydroarm.rig.timing import rt_throttling

    (tmp_path / "sched_rt_period_us").write_text("1000000\n")
    (tmp_path / "sched_rt_runtime_us").write_text("950000\n")
    assert rt_throttling(str(tmp_path)) == "sched_rt_runtime_us = 950000 of 1000000"
    (tmp_path / "sched_rt_runtime_us").write_text("-1\n")  # throttling off
    assert rt_throttling(str(tmp_path)) is None
    (tmp_path / "sched_rt_runtime_us").write_text("1000000\n")  # the whole period: never throttled
    assert rt_throttling(str(tmp_path)) is None
    assert rt_throttling(str(tmp_path / "missing")) is None


def test_a_yield_too_close_to_the_throttling_reserve_is_named(tmp_path):
    """The spin mode's slice against the share real-time throttling keeps: a note below twice the
    reserve (whatever the period and the budget), none at or above it, none without throttling."""
    from hydroarm.rig.timing import YIELD_OVER_RESERVE, yield_shortfall

    for runtime_us, rt_period_us, period in [(950000, 1000000, 1e-3), (450000, 500000, 2e-3), (980000, 1000000, 5e-4)]:
        (tmp_path / "sched_rt_period_us").write_text(f"{rt_period_us}\n")
        (tmp_path / "sched_rt_runtime_us").write_text(f"{runtime_us}\n")
        need = YIELD_OVER_RESERVE * (1.0 - runtime_us / rt_period_us) * period  # [s]
        short = yield_shortfall(0.6 * need, period, str(tmp_path))
        assert short is not None and f"give back {need * 1e6:.0f} [us] or more" in short
        assert f"{100.0 * 0.6 * need / period:.1f} % of each {period * 1e3:g} [ms] period" in short
        assert f"sched_rt_runtime_us = {runtime_us} of {rt_period_us}" in short
        assert yield_shortfall(0.99 * need, period, str(tmp_path)) is not None
        assert yield_shortfall(need, period, str(tmp_path)) is None
        assert yield_shortfall(1.5 * need, period, str(tmp_path)) is None
        assert yield_shortfall(0.0, period, str(tmp_path)) is None  # no yield: the other note's case
    (tmp_path / "sched_rt_runtime_us").write_text("-1\n")  # throttling off: any slice will do
    assert yield_shortfall(1e-6, 1e-3, str(tmp_path)) is None
    assert yield_shortfall(1e-6, 1e-3, str(tmp_path / "missing")) is None


def test_the_shipped_spin_files_give_back_enough_under_the_default_throttling(tmp_path):
    from hydroarm.rig import load_rig_config
    from hydroarm.rig.timing import Pacing, yield_shortfall

    (tmp_path / "sched_rt_period_us").write_text("1000000\n")
    (tmp_path / "sched_rt_runtime_us").write_text("950000\n")  # Linux's default
    for name in ("virtual", "bench"):
        cfg = load_rig_config(name)
        assert cfg.pacing.mode == "spin"
        assert yield_shortfall(cfg.pacing.to_pacing().yield_s, 1.0 / cfg.rate_hz, str(tmp_path)) is None, name
    assert yield_shortfall(Pacing("spin").yield_s, 1e-3, str(tmp_path)) is None


@needs_affinity
def test_spin_without_a_yield_under_fifo_says_what_throttling_costs():
    """Under SCHED_FIFO in the spin mode, no yield and too small a yield are named; enough of one
    is not. Where spin cannot run (one usable CPU: it falls back to hybrid) or FIFO is refused,
    neither note may appear."""
    from hydroarm.rig.timing import Pacing, engage_pacing

    def reserve():  # the share of each second real-time throttling keeps, read here on its own
        try:
            with open("/proc/sys/kernel/sched_rt_runtime_us") as f:
                runtime = int(f.read())
            with open("/proc/sys/kernel/sched_rt_period_us") as f:
                period = int(f.read())
        except (OSError, ValueError):
            return 0.0
        return 1.0 - runtime / period if 0 <= runtime < period else 0.0

    def engaged(yield_s):
        st = engage_pacing(Pacing("spin", yield_s=yield_s, rt_priority=10, lock_memory=False), period=1e-3)
        try:
            return st.scheduler.startswith("SCHED_FIFO") and st.mode == "spin", list(st.notes)
        finally:
            st.restore()

    spin_fifo, notes = engaged(0.0)
    assert any("loses one block of ~50 [ms] a second" in n for n in notes) == (spin_fifo and reserve() > 0.0)
    def too_small(yield_s):  # below twice the reserve (beyond round-off: 1 - 0.95 is not 0.05 in floats)
        return yield_s < 2.0 * reserve() * 1e-3 * (1.0 - 1e-9)

    spin_fifo, notes = engaged(1e-4)  # 10 % of the period
    assert not any("loses one block" in n for n in notes)  # a yield each period: no block lost
    assert any("pacing.yield_us" in n for n in notes) == (spin_fifo and too_small(1e-4))
    spin_fifo, notes = engaged(5e-5)  # 5 % of the period
    short = any(n.startswith("pacing.yield_us = 50 gives back 5.0 % of each 1 [ms] period") for n in notes)
    assert short == (spin_fifo and too_small(5e-5))


def test_the_wait_calls_its_rehearsal_once_lead_before_the_deadline():
    """The hook runs inside the spin, no earlier than ``lead`` before the deadline, at most once
    per wait and before the wait returns; a wait that starts past that point skips it (a late
    loop does not rehearse)."""
    calls = []
    p = Pacer(2e-3, spin_s=2e-3, yield_s=1e-4)  # the spin mode's pacer, a wider period for a slow VM
    p.start(lead=2e-3)
    for k in range(1, 11):
        n = len(calls)
        wake = p.wait(k, before=lambda: calls.append(time.perf_counter()), lead=8e-4)
        assert len(calls) - n <= 1 and wake >= p.deadline(k)
        if len(calls) > n:
            assert p.deadline(k) - 8e-4 <= calls[-1] <= wake
    assert len(calls) >= 5  # a stall of the VM can make a wait start late, not half of them
    n = len(calls)
    time.sleep(3e-3)  # now past deadline 11 and its rehearsal time: no call, no wait
    p.wait(11, before=lambda: calls.append(time.perf_counter()), lead=8e-4)
    assert len(calls) == n
