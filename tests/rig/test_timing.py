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
