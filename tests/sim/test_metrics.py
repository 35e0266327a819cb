"""Metrics against hand-built series with known answers."""

from __future__ import annotations

import numpy as np

from hydroarm.sim.metrics import compute_metrics, recovery_time
from hydroarm.sim.result import SERIES, Result


def fake_result(e, u=None, payload=None, dt=1e-3):
    n = len(e)
    s = {k: np.zeros((n,) if c == 0 else (n, c)) for k, (c, _, _) in SERIES.items()}
    s["t"] = np.arange(n) * dt
    s["q"] = e.copy()
    if u is not None:
        s["u"] = u
    if payload is not None:
        s["payload_kg"] = payload
    return Result(s, "", "completed")


def test_rmse_max_and_chattering_closed_forms():
    n = 4000
    t = np.arange(n) * 1e-3
    e = np.column_stack([0.01 * np.sin(2 * np.pi * t), 0.02 * np.ones(n), np.zeros(n)])
    u = np.column_stack([np.where(np.arange(n) % 2, 1.0, -1.0), np.zeros(n), np.linspace(0, 4, n)])
    m = compute_metrics(fake_result(e, u))
    assert np.allclose(m["rmse_rad"], [0.01 / np.sqrt(2), 0.02, 0.0], rtol=1e-3)
    assert np.allclose(m["max_abs_error_rad"], [0.01, 0.02, 0.0], rtol=1e-4)
    # alternating ±1 V every sample: total variation 2 V per sample over 4 s
    assert np.isclose(m["chattering_V_per_s"][0], 2.0 * (n - 1) / 4.0)
    assert np.isclose(m["chattering_V_per_s"][2], 4.0 / 4.0, rtol=1e-3)
    assert np.allclose(m["rms_voltage_V"][0], 1.0)
    assert m["observer_error_rms_Nm"] is None  # no observer


def test_recovery_time_is_the_half_decay_time():
    """e = A e^{−t/τ} on each joint: ‖e‖'s moving RMS halves τ ln 2 after its peak (at the start);
    the window's length shifts the reported time by the window (end of the first halved window)."""
    dt, tau = 1e-3, 0.2
    t = np.arange(5000) * dt
    e = np.column_stack([0.01 * np.exp(-t / tau)] * 3)
    rec = recovery_time(t, e, window=50, search=2000)
    assert abs(rec - (tau * np.log(2) + 0.05)) < 0.003, rec
    # a bump that peaks later: measured from its peak on, reported from the change
    bump = np.column_stack([np.where(t < 0.5, 0.02 * t, 0.01 * np.exp(-(t - 0.5) / tau))] * 3)
    rec2 = recovery_time(t, bump, window=50, search=2000)
    assert abs(rec2 - (0.5 + tau * np.log(2) + 0.05)) < 0.03, rec2
    growing = np.column_stack([0.01 * t] * 3)  # peaks at the end of the search and never halves
    assert np.isnan(recovery_time(t, growing, window=50, search=5000))


def test_segments_follow_the_payload_schedule():
    n = 3000
    payload = np.where(np.arange(n) < 1000, 5.0, 20.0)
    e = np.zeros((n, 3))
    e[1000:1100, 1] = 0.05  # a bump right after the change
    m = compute_metrics(fake_result(e, payload=payload))
    assert [s["payload_kg"] for s in m["segments"]] == [5.0, 20.0]
    assert np.isclose(m["segments"][1]["peak_error_after_change_rad"][1], 0.05)
    assert 0.09 < m["segments"][1]["recovery_time_s"] < 0.16  # the bump lasts 0.1 s, window 0.05 s
