"""FBSMC (K1 from FLS 1) and AFBSMC (observer + FLS 2, Eq. 35) sample by sample, and the
observer inside the controller on the ideal-torque arm with an unknown payload."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydroarm.control import DisturbanceObserver, load_fls1, load_fls2
from hydroarm.control.afbsmc import AFBSMC
from hydroarm.control.fbsmc import FBSMC
from hydroarm.control.gains import Gains
from hydroarm.control.interface import Measurement, Reference

from hydroarm.arm import load_arm
from hydroarm.errors import MeasurementError, ParameterError

from . import loop_helpers as loops
from .law_reference import DT, random_case, reference_law

G_ACC = 9.81


def test_fbsmc_gains_are_fls1_of_the_error(arm, acts, rng):
    g = Gains.preset("hydroarm", {"xd_cutoff_hz": math.inf})
    ctrl = FBSMC(arm, acts, DT, g, voltage_limit=1e6)
    fls1 = load_fls1()
    for _ in range(10):
        ctrl.reset()
        m, r = random_case(rng, arm, acts)
        cmd = ctrl.update(0.0, m, r)
        K1 = fls1(m.q - r.q_d, m.qd - r.qd_d)
        np.testing.assert_allclose(cmd.diagnostics.K1, K1, rtol=1e-12)
        want = reference_law(arm, acts, g, m, r, K1, K1 / 1000.0, np.zeros(3), np.zeros(3), 1e6)
        np.testing.assert_allclose(cmd.diagnostics.x3d, want["x3d"], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(cmd.u, want["u"], rtol=1e-9, atol=1e-12)
        assert np.all(cmd.diagnostics.Km == 0.0)


@pytest.mark.parametrize("ff", [0.0, 1.0])
def test_afbsmc_uses_k1_plus_km_and_the_observer(arm, acts, rng, ff):
    """Eq. 35 with d̂ from an independent DisturbanceObserver fed the mean of J_a x3."""
    g = Gains.preset("hydroarm", {"xd_cutoff_hz": math.inf, "d_hat_feedforward": ff, "alpha": 30.0})
    ctrl = AFBSMC(arm, acts, DT, g, voltage_limit=1e6)
    fls1, fls2 = load_fls1(), load_fls2()
    obs = DisturbanceObserver(load_arm(), 30.0, DT)
    m0, r = random_case(rng, arm, acts)
    ctrl.reset()
    x3d_prev, tau_prev, ups = None, None, np.zeros(3)
    for k in range(8):
        q = m0.q + 0.002 * k
        qd = m0.qd + 0.01 * k
        p = m0.p + rng.uniform(-2e5, 2e5, 6)
        m = Measurement(k * DT, q, qd, p)
        cmd = ctrl.update(k * DT, m, r)
        _, ja = acts.actuator_positions(q)
        tau = ja * acts.actuator_forces(p)
        if k == 0:
            obs.reset(q, qd)
            d_hat = np.zeros(3)
        else:
            d_hat = obs.update(q, qd, 0.5 * (tau + tau_prev))
        tau_prev = tau
        K1 = fls1(q - r.q_d, qd - r.qd_d)
        Km = fls2(d_hat, d_hat)
        d = cmd.diagnostics
        np.testing.assert_allclose(d.d_hat, d_hat, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(d.K1, K1, rtol=1e-12)
        np.testing.assert_allclose(d.Km, Km, rtol=1e-9, atol=1e-9)
        K1s = K1 + Km  # Eq. 35
        want = reference_law(arm, acts, g, m, r, K1s, K1s / 1000.0, np.zeros(3), ups, 1e6, d_ff=ff * d_hat)
        dx3d = np.zeros(3) if x3d_prev is None else (want["x3d"] - x3d_prev) / DT
        want = reference_law(arm, acts, g, m, r, K1s, K1s / 1000.0, dx3d, ups, 1e6, d_ff=ff * d_hat)
        np.testing.assert_allclose(d.x3d, want["x3d"], rtol=1e-9, atol=1e-8)
        np.testing.assert_allclose(cmd.u, want["u"], rtol=1e-7, atol=1e-9)
        x3d_prev, ups = want["x3d"], want["ups"]
    assert np.any(np.abs(d_hat) > 1.0)  # the observer did see a load


def test_observer_in_the_loop_estimates_an_unknown_payload(acts):
    """Ideal-torque arm with 10 kg the controller does not know: d̂ → J_eeᵀ (0, 0, −m g).

    With the feed-forward the arm holds its target; without it a steady error remains.
    """
    plant_arm = load_arm(payload_kg=10.0)
    q_hold = np.radians([20.0, 45.0, 70.0])
    errors = {}
    for ff in (0.0, 1.0):
        ctrl = AFBSMC(load_arm(), acts, DT, Gains.preset("hydroarm", {"d_hat_feedforward": ff}))
        log = loops.ideal_torque(ctrl, plant_arm, acts, 2.0, reference=lambda t: Reference.hold(q_hold))
        q_end = log.q[-1]
        want = plant_arm.ee_jacobian(q_end).T @ np.array([0.0, 0.0, -10.0 * G_ACC])
        d_end = log.d_hat[-1]
        np.testing.assert_allclose(d_end[1:], want[1:], rtol=0.02)
        assert abs(d_end[0]) < 0.02 * np.abs(want).max()
        errors[ff] = np.abs(log.e[-200:]).max()
    assert errors[1.0] < 1e-5 < errors[0.0]  # [rad]


def test_observer_restarts_on_reset_and_nan_raises(arm, acts):
    q = np.array([0.1, 0.6, 0.8])
    p = acts.initial_pressures(q, arm.gravity(q) + np.array([0.0, 20.0, 5.0]))
    ctrl = AFBSMC(arm, acts, DT, Gains.preset("hydroarm"))
    m = Measurement(0.0, q, np.zeros(3), p)
    first = ctrl.update(0.0, m, Reference.hold(q))
    assert np.all(first.diagnostics.d_hat == 0.0)
    for k in range(1, 50):
        last = ctrl.update(k * DT, m, Reference.hold(q))
    assert np.abs(last.diagnostics.d_hat).max() > 1.0
    ctrl.reset()
    again = ctrl.update(0.0, m, Reference.hold(q))
    np.testing.assert_array_equal(again.u, first.u)
    assert np.all(again.diagnostics.d_hat == 0.0)
    from types import SimpleNamespace

    bad = SimpleNamespace(t=0.0, q=q, qd=np.array([0.0, np.nan, 0.0]), p=p)
    with pytest.raises(MeasurementError):
        ctrl.update(DT, bad, Reference.hold(q))
    bad = SimpleNamespace(t=0.0, q=q, qd=np.zeros(3), p=np.where(np.arange(6) == 2, np.nan, p))
    ctrl.reset()
    with pytest.raises(MeasurementError):
        ctrl.update(0.0, bad, Reference.hold(q))


def test_fuzzy_systems_are_checked(arm, acts):
    with pytest.raises(ParameterError, match="fls1"):
        FBSMC(arm, acts, DT, fls1="table.toml")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="fls2"):
        AFBSMC(arm, acts, DT, fls2=object())  # type: ignore[arg-type]
    ctrl = AFBSMC(arm, acts, DT, fls1=load_fls1(), fls2=load_fls2())
    assert ctrl.name == "afbsmc" and ctrl.model_arm is arm
    assert ctrl.observer.alpha == ctrl.gains.alpha
