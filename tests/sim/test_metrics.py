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


def test_recovery_time_of_an_exponential_decay():
    """e = floor + 0.01 e^{−t/τ} after a change, floor before it: the 0.1 s moving RMS is back
    within 1.5× floor (+1e-4 rad) when 0.01 e^{−t_mid/τ} ≈ 0.5 floor + 1e-4, t_mid = window middle."""
    dt, tau, floor = 1e-3, 0.2, 2e-3
    t = np.arange(5000) * dt
    e = np.column_stack([floor + 0.01 * np.exp(-t / tau)] * 3)
    rec = recovery_time(t, e, window=100, before=np.full(3, floor))
    t_mid = tau * np.log(0.01 / (0.5 * floor + 1e-4))
    expected = t_mid - 0.05 + 0.1  # the window starts 0.05 s before its middle and is reported at its end
    assert abs(rec - expected) < 0.02, (rec, expected)
    ramp = np.column_stack([floor + 0.01 * t] * 3)  # grows past its own median and never comes back
    assert np.isnan(recovery_time(t, ramp, window=100, before=np.full(3, floor)))
    assert recovery_time(t, np.full((5000, 3), floor), window=100, before=np.full(3, floor)) == 0.0


def test_segments_follow_the_payload_schedule():
    n = 3000
    payload = np.where(np.arange(n) < 1000, 5.0, 20.0)
    e = np.zeros((n, 3))
    e[1000:1100, 1] = 0.05  # a bump right after the change
    m = compute_metrics(fake_result(e, payload=payload))
    assert [s["payload_kg"] for s in m["segments"]] == [5.0, 20.0]
    assert np.isclose(m["segments"][1]["peak_error_after_change_rad"][1], 0.05)
    assert 0.09 < m["segments"][1]["recovery_time_s"] < 0.25
