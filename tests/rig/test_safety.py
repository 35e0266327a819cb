"""Safety monitor and watchdog: each limit stops with its reason; commands are clamped and slewed."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hydroarm.control import Measurement, Reference

from hydroarm.rig import SafetyLimits, SafetyMonitor, Watchdog


def _m(q=(0.0, 0.5, 0.7), qd=(0.0, 0.0, 0.0), p=(50e5,) * 6):
    return Measurement(0.0, q, qd, p, qd_measured=False)


LIM = SafetyLimits.default()


@pytest.mark.parametrize("m, ref, message", [
    (_m(q=(math.radians(116), 0.5, 0.7)), None, r"joint 1 angle 116.00 \[deg\] above its soft limit 115 \[deg\]"),
    (_m(q=(0.0, math.radians(-26), 0.7)), None, r"joint 2 angle -26.00 \[deg\] below its soft limit -25"),
    (_m(qd=(0.0, 0.0, -2.6)), None, r"joint 3 velocity -2.600 \[rad/s\] past its limit ±2.5"),
    (_m(p=(50e5, 50e5, 50e5, 120e5, 50e5, 50e5)), None, r"chamber P2_2 pressure 120.0 \[bar\] above its limit 115"),
    (_m(), Reference.hold((0.0, 0.5 + math.radians(16), 0.7)), r"joint 2 tracking error -16.00 \[deg\]"),
])
def test_each_limit_stops_with_its_reason(m, ref, message):
    mon = SafetyMonitor(LIM, 1e-3)
    assert mon.check(_m(), Reference.hold(_m().q), np.zeros(3)) is not None  # inside every limit first
    ref = ref or Reference.hold(m.q)
    assert mon.check(m, ref, np.zeros(3)) is None
    assert mon.reason.startswith("safety: ")
    assert __import__("re").search(message, mon.reason), mon.reason


def test_commands_are_clamped_and_slew_limited():
    mon = SafetyMonitor(replace(LIM, slew_limit=1000.0), 1e-3)  # 1 V per period
    m = _m()
    ref = Reference.hold(m.q)
    out = [mon.check(m, ref, np.array([20.0, -20.0, 0.5])) for _ in range(20)]
    assert np.allclose(out[0], [1.0, -1.0, 0.5])
    assert np.allclose(out[14], [15.0, -15.0, 0.5]) and np.allclose(out[19], [15.0, -15.0, 0.5])
    assert mon.stats()["clamped_samples"] == 20 and mon.stats()["slew_limited_samples"] == 14


def test_watchdog_stale_late_and_stall():
    wd = Watchdog(1e-3, stale_periods=5, late_periods=3)
    assert all(wd.update(fresh=(k % 2 == 0), late=False) is None for k in range(50))  # intermittent is fine
    wd.update(True, False)
    assert [wd.update(False, False) for _ in range(5)][-1].startswith("watchdog: no fresh measurement for 5 periods")
    wd = Watchdog(1e-3, 5, 3)
    assert [wd.update(True, True) for _ in range(3)][-1].startswith("watchdog: compute late for 3 consecutive")
    assert Watchdog(1e-3, 5, 3).update(True, False, skipped=7).startswith("watchdog: the loop stalled for 7 periods")


def test_limits_validate():
    from hydroarm.errors import ParameterError

    with pytest.raises(ParameterError, match="need lower < upper"):
        replace(LIM, lower=LIM.upper)
    with pytest.raises(ParameterError, match="watchdog_periods must be an integer >= 1"):
        replace(LIM, watchdog_periods=0)


def test_a_start_outside_the_soft_limits_may_only_come_back_in():
    mon = SafetyMonitor(LIM, 1e-3)  # joint 1 soft limit 115 deg; the bench starts at its 120 deg end stop
    def at(deg1):
        m = _m(q=(math.radians(deg1), 0.5, 0.7))
        return mon.check_measurement(m.q, m.qd, m.p, m.q)
    assert at(120.0) is None and at(120.9) is None  # 1 deg of slack at the start
    assert at(118.0) is None and at(116.0) is None  # coming back in ...
    assert "above its soft limit 117" in at(117.5)  # ... the limit followed it inward
    mon.reset()
    assert at(120.0) is None and at(114.0) is None and "above its soft limit 115" in at(115.5)


def test_watchdog_grace_counts_but_does_not_stop_then_the_bound_applies_at_once():
    wd = Watchdog(1e-3, stale_periods=5, late_periods=3, grace_periods=10)
    assert wd.update(False, False, skipped=7) is None  # a start-up stall past the bound: counted only
    assert [wd.update(False, True) for _ in range(2)] == [None, None]  # 10 periods elapsed, all in grace
    assert wd.grace_trips == 3 and wd.stats()["grace_trips"] == 3
    # the stale run that began in the grace time goes on past it: the bound applies at once
    assert wd.update(False, False).startswith("watchdog: no fresh measurement for 11 periods")
    wd = Watchdog(1e-3, 5, 3, grace_periods=10)
    assert all(wd.update(False, False) is None for _ in range(10))
    assert wd.update(True, False) is None  # fresh again after the grace time: the run is over
    assert all(wd.update(False, False) is None for _ in range(4))
    assert wd.update(False, False).startswith("watchdog: no fresh measurement for 5 periods")


def test_watchdog_grace_from_the_rig_file():
    from hydroarm.rig import load_rig_config

    cfg = load_rig_config("virtual", {"safety.watchdog_grace_s": 0.25})
    assert SafetyLimits.from_section(cfg.safety).watchdog_grace == 0.25
    with pytest.raises(Exception, match=r"safety.watchdog_grace_s: must be >= 0 \[s\], got -1"):
        load_rig_config("virtual", {"safety.watchdog_grace_s": -1.0})
