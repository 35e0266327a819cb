"""BSMC (Eq. 17–29) sample by sample against an independent numpy evaluation of the equations
(tests/control/law_reference.py), and its degenerate inputs: ξ → 0, NaN, long saturation."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hydroarm.control.bsmc import BSMC
from hydroarm.control.gains import Gains
from hydroarm.control.interface import Measurement, Reference

from hydroarm.arm import load_arm
from hydroarm.errors import MeasurementError, ParameterError

from .law_reference import DT, random_case, reference_law
from .loop_helpers import PR, PS


@pytest.mark.parametrize("cross_term", ["corrected", "printed"])
@pytest.mark.parametrize("phi", [0.0, 1.0])
def test_first_two_samples_equal_the_equations(arm, acts, rng, cross_term, phi):
    g = Gains.preset("hydroarm", {"xd_cutoff_hz": math.inf, "cross_term": cross_term, "phi1": 0.02 * phi,
                                  "phi2": [30 * phi, 30 * phi, 300 * phi]})
    umax = 1e6  # no saturation: compare the raw law
    ctrl = BSMC(arm, acts, DT, g, voltage_limit=umax)
    for _ in range(20):
        ctrl.reset()
        m, r = random_case(rng, arm, acts)
        cmd = ctrl.update(0.0, m, r)
        want = reference_law(arm, acts, g, m, r, np.array(g.K1), np.array(g.eta), np.zeros(3), np.zeros(3), umax)
        d = cmd.diagnostics
        for key in ("s1", "s2", "x3d"):
            np.testing.assert_allclose(getattr(d, key), want[key], rtol=1e-9, atol=1e-9, err_msg=key)
        np.testing.assert_allclose(cmd.u, want["u"], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ctrl.upsilon2, want["ups"], rtol=1e-12, atol=1e-15)
        # second sample: ẋ3d is the backward difference (cutoff inf) and υ2 accumulates
        m2 = Measurement(DT, m.q + DT * m.qd, m.qd, m.p + 1e4)
        cmd2 = ctrl.update(DT, m2, r)
        x3d1 = want["x3d"]
        want2 = reference_law(arm, acts, g, m2, r, np.array(g.K1), np.array(g.eta), np.zeros(3),
                              want["ups"], umax)
        dx3d = (want2["x3d"] - x3d1) / DT
        want2 = reference_law(arm, acts, g, m2, r, np.array(g.K1), np.array(g.eta), dx3d, want["ups"], umax)
        np.testing.assert_allclose(ctrl.x3d_rate, dx3d, rtol=1e-7, atol=1e-6)
        np.testing.assert_allclose(cmd2.u, want2["u"], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(ctrl.upsilon2, want2["ups"], rtol=1e-12, atol=1e-15)


def test_cross_term_variants_differ_by_one_minus_ja_times_s1(arm, acts, rng):
    """Printed (−s1) minus corrected (−J_a s1): ΔU = (J_a − 1) s1 / F2; zero for joints 1–2."""
    m, r = random_case(rng, arm, acts)
    out = {}
    for ct in ("corrected", "printed"):
        ctrl = BSMC(arm, acts, DT, Gains.preset("hydroarm", {"cross_term": ct}), voltage_limit=1e6)
        out[ct] = ctrl.update(0.0, m, r)
    du = out["printed"].u - out["corrected"].u
    s1 = np.asarray(out["corrected"].diagnostics.s1)
    _, ja = acts.actuator_positions(m.q)
    num_sign = np.sign(out["corrected"].u)
    F2 = np.array([acts.control_terms(m.q, m.qd, m.p, num_sign).F2[i] for i in range(3)])
    assert du[0] == du[1] == 0.0
    assert ja[2] < 0.0
    assert du[2] == pytest.approx((ja[2] - 1.0) * s1[2] / F2[2], rel=1e-6)


def test_x3d_rate_filter_is_a_first_order_low_pass(arm, acts, rng):
    fc = 20.0
    g = Gains.preset("hydroarm", {"xd_cutoff_hz": fc})
    ctrl = BSMC(arm, acts, DT, g, voltage_limit=1e6)
    m, r = random_case(rng, arm, acts)
    c = 1.0 - math.exp(-2.0 * math.pi * fc * DT)
    x3d_prev = np.asarray(ctrl.update(0.0, m, r).diagnostics.x3d)
    assert np.all(ctrl.x3d_rate == 0.0)  # first sample after reset
    filt = np.zeros(3)
    for k in range(1, 30):
        mk = Measurement(k * DT, m.q + 0.01 * k * DT, m.qd, m.p)
        x3d = np.asarray(ctrl.update(k * DT, mk, r).diagnostics.x3d)
        filt = filt + c * ((x3d - x3d_prev) / DT - filt)
        x3d_prev = x3d
        np.testing.assert_allclose(ctrl.x3d_rate, filt, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("p", [np.full(6, PS), np.full(6, PR), np.array([PS, PR] * 3), np.full(6, PS + 1e5)])
def test_xi_to_zero_gives_a_finite_bounded_command(arm, acts, p):
    """Remark 2: with P1 = Ps (sqrt(Ps − P1) = 0) or P at Pr, F2 is floored and U stays finite."""
    q = np.array([0.1, 0.6, 0.8])
    for cls_gains in ("paper-sim", "hydroarm"):
        ctrl = BSMC(arm, acts, DT, Gains.preset(cls_gains))
        for qd_d in (np.full(3, 0.5), np.full(3, -0.5)):
            ctrl.reset()
            cmd = ctrl.update(0.0, Measurement(0.0, q, np.zeros(3), p), Reference(q, qd_d, np.zeros(3)))
            assert np.all(np.isfinite(cmd.u)) and np.all(np.abs(cmd.u) <= 15.0)
    # the unclipped law stays finite too
    ctrl = BSMC(arm, acts, DT, Gains.preset("hydroarm"), voltage_limit=1e300)
    cmd = ctrl.update(0.0, Measurement(0.0, q, np.zeros(3), p), Reference(q + 0.01, np.zeros(3), np.zeros(3)))
    assert np.all(np.isfinite(cmd.u)) and np.all(np.abs(cmd.u) > 0.0)


def test_nan_measurement_raises_measurement_error(arm, acts):
    q = np.array([0.1, 0.6, 0.8])
    p = acts.initial_pressures(q, arm.gravity(q))
    ctrl = BSMC(arm, acts, DT)
    with pytest.raises(MeasurementError, match="p"):
        Measurement(0.0, q, np.zeros(3), np.where(np.arange(6) == 4, np.nan, p))
    # a duck-typed record that skipped Measurement's validation: the controller checks itself
    for field in ("q", "qd", "p"):
        bad = dict(t=0.0, q=q.copy(), qd=np.zeros(3), p=p.copy())
        bad[field] = bad[field].copy()
        bad[field][1] = np.nan
        with pytest.raises(MeasurementError, match=f"{field}="):
            ctrl.update(0.0, SimpleNamespace(**bad), Reference.hold(q))
    bad_ref = SimpleNamespace(q_d=q, qd_d=np.array([0.0, np.inf, 0.0]), qdd_d=np.zeros(3))
    with pytest.raises(MeasurementError, match="qd_d"):
        ctrl.update(0.0, Measurement(0.0, q, np.zeros(3), p), bad_ref)
    # and the controller still works after the error
    assert np.all(np.isfinite(ctrl.update(0.0, Measurement(0.0, q, np.zeros(3), p), Reference.hold(q)).u))


def test_saturation_is_flagged_and_clipped(arm, acts):
    q = np.array([0.1, 0.6, 0.8])
    p = acts.initial_pressures(q, arm.gravity(q))
    ctrl = BSMC(arm, acts, DT, Gains.preset("hydroarm"), voltage_limit=2.5)
    cmd = ctrl.update(0.0, Measurement(0.0, q, np.zeros(3), p), Reference.hold(q + np.array([0.5, -0.5, 0.5])))
    assert np.all(cmd.diagnostics.saturated)
    np.testing.assert_allclose(np.abs(cmd.u), 2.5)
    ctrl.reset()
    cmd = ctrl.update(0.0, Measurement(0.0, q, np.zeros(3), p), Reference.hold(q))
    assert not np.any(cmd.diagnostics.saturated) and np.all(np.abs(cmd.u) < 2.5)


def test_integrator_holds_while_saturated_deeper_and_integrates_back(arm, acts):
    """Conditional integration: on a blocked arm far from its target υ2 stops once U saturates."""
    q = np.array([0.1, 0.6, 0.8])
    p = acts.initial_pressures(q, arm.gravity(q))
    ctrl = BSMC(arm, acts, DT, Gains.preset("hydroarm"))
    m = Measurement(0.0, q, np.zeros(3), p)
    far = Reference.hold(q + np.array([0.5, -0.5, 0.5]))
    ups, sat = [], []
    for k in range(2000):
        cmd = ctrl.update(k * DT, m, far)
        ups.append(ctrl.upsilon2)
        sat.append(cmd.diagnostics.saturated)
    ups, sat = np.array(ups), np.array(sat)
    assert sat[0, 0] and sat[0, 1] and not sat[0, 2]  # joint 3 saturates only through υ2
    assert np.all(sat[-1000:])
    np.testing.assert_array_equal(ups[:, :2], 0.0)  # joints 1–2: every step would have deepened it
    k3 = int(np.argmax(sat[:, 2]))  # joint 3 integrates until its U reaches the limit, then holds
    assert 0 < k3 < 1000
    assert np.all(np.diff(np.abs(ups[:k3 + 1, 2])) > 0.0)
    np.testing.assert_array_equal(ups[k3:, 2], ups[k3, 2])
    assert cmd.u[2] == -15.0
    # without the hold υ2 would be ≈ 2 [s] × s2 by the end: much more
    s2 = np.asarray(cmd.diagnostics.s2)
    assert np.all(np.abs(2.0 * s2) > 10.0 * np.abs(ups[-1]))
    # the unit check of the partial step: the held υ2 puts U exactly on the limit
    want = reference_law(arm, acts, ctrl.gains, m, far, np.array(ctrl.gains.K1), np.array(ctrl.gains.eta),
                         np.zeros(3), ups[k3 - 1], 15.0)
    np.testing.assert_allclose(want["ups"], ups[k3], rtol=1e-12)
    # a step that pulls U back from the limit is integrated
    ctrl2 = BSMC(arm, acts, DT, Gains.preset("hydroarm"))
    near = Reference.hold(q + 1e-4)
    cmd = ctrl2.update(0.0, m, near)
    assert not np.any(cmd.diagnostics.saturated)
    np.testing.assert_allclose(ctrl2.upsilon2, DT * np.asarray(cmd.diagnostics.s2), rtol=1e-12)


def test_reset_restarts_deterministically(arm, acts, rng):
    ctrl = BSMC(arm, acts, DT, Gains.preset("hydroarm"))
    cases = [random_case(rng, arm, acts) for _ in range(5)]
    runs = []
    for _ in range(2):
        ctrl.reset()
        runs.append(np.array([ctrl.update(k * DT, m, r).u for k, (m, r) in enumerate(cases)]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0][0], runs[0][1])


def test_own_model_and_validation(arm, acts):
    ctrl = BSMC(arm, acts, DT)
    assert ctrl.model_arm is arm and ctrl.name == "bsmc" and ctrl.dt == DT
    assert ctrl.gains == Gains.preset("paper-sim")
    with pytest.raises(ParameterError, match="voltage_limit"):
        BSMC(arm, acts, DT, voltage_limit=0.0)
    with pytest.raises(ParameterError, match="dt"):
        BSMC(arm, acts, 0.0)
    with pytest.raises(ParameterError, match="Gains"):
        BSMC(arm, acts, DT, {"K2": 1.0})  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="Arm"):
        BSMC(object(), acts, DT)
    with pytest.raises(ParameterError, match="ArmActuators"):
        BSMC(arm, object(), DT)


def test_the_controller_model_ignores_the_plant_payload(acts):
    """The controller's model is its own Arm: a payload on another Arm object does not reach it."""
    plant_arm, model_arm = load_arm(payload_kg=20.0), load_arm()
    q = np.array([0.1, 0.6, 0.8])
    p = acts.initial_pressures(q, model_arm.gravity(q))
    m, r = Measurement(0.0, q, np.zeros(3), p), Reference.hold(q)
    x3d = BSMC(model_arm, acts, DT).update(0.0, m, r).diagnostics.x3d
    _, ja = acts.actuator_positions(q)
    eta = np.array(Gains.preset("paper-sim").eta)  # sign(s1 = 0) = 1 as printed
    np.testing.assert_allclose(np.asarray(x3d) * ja, model_arm.gravity(q) - eta, rtol=1e-9, atol=1e-9)
    assert not np.allclose(plant_arm.gravity(q), model_arm.gravity(q), rtol=0.1)


@pytest.mark.parametrize("cross_term", ["corrected", "printed"])
def test_lyapunov_derivative_is_eq_33_only_with_the_corrected_cross_term(arm, acts, rng, cross_term):
    """V̇2 of Eq. 32 evaluated on the nominal plant (τ = J_a x3, ẋ3 = F1 q̇ + F2 U, no disturbance)
    at random states, with the controller's U, equals Eq. 33,
    −s1ᵀK1s1 − s2ᵀK2s2 − η s1ᵀsat(s1) − η2 s2ᵀsat(s2), for the −J_a s1 cross term; the printed −s1
    leaves (J_a3 − 1) s1_3 s2_3 (docs/paper-notes.md, C5). Ṁ by central differences of M along q̇."""
    g = Gains.preset("hydroarm", {"cross_term": cross_term})
    ctrl = BSMC(arm, acts, DT, g, voltage_limit=1e9)
    K1, eta, K2, gam, eta2 = (np.array(v) for v in (g.K1, g.eta, g.K2, g.Gamma, g.eta2))
    worst = 0.0
    for _ in range(30):
        ctrl.reset()
        m, r = random_case(rng, arm, acts)
        cmd = ctrl.update(0.0, m, r)
        d = cmd.diagnostics
        s1, s2, ups = np.asarray(d.s1), np.asarray(d.s2), ctrl.upsilon2
        M, C, G = arm.mass_matrix(m.q), arm.coriolis_matrix(m.q, m.qd), arm.gravity(m.q)
        h = 1e-6
        Mdot = (arm.mass_matrix(m.q + h * m.qd) - arm.mass_matrix(m.q - h * m.qd)) / (2 * h)
        _, ja = acts.actuator_positions(m.q)
        x3 = acts.actuator_forces(m.p)
        qdd = np.linalg.solve(M, ja * x3 - C @ m.qd - G)
        s1dot = (qdd - r.qdd_d) + np.array(g.lambda_) * (m.qd - r.qd_d)
        V1dot = s1 @ M @ s1dot + 0.5 * s1 @ Mdot @ s1
        terms = acts.control_terms(m.q, m.qd, m.p, np.sign(cmd.u))
        s2dot = terms.F1 * m.qd + terms.F2 * cmd.u - ctrl.x3d_rate
        V2dot = V1dot + s2 @ s2dot + ups @ (gam * s2)  # Eq. 32
        sat1 = np.clip(s1 / np.array(g.phi1), -1, 1)
        sat2 = np.clip(s2 / np.array(g.phi2), -1, 1)
        eq33 = -s1 @ (K1 * s1) - s2 @ (K2 * s2) - eta @ (s1 * sat1) - eta2 @ (s2 * sat2)
        scale = abs(s2 @ (K2 * s2)) + abs(s2 @ s2dot) + 1.0
        if cross_term == "corrected":
            assert V2dot == pytest.approx(eq33, abs=1e-10 * scale)
        else:
            leftover = (ja[2] - 1.0) * s1[2] * s2[2]
            assert V2dot - eq33 == pytest.approx(leftover, abs=1e-10 * scale)
            worst = max(worst, abs(leftover) / (1e-10 * scale))
    if cross_term == "printed":
        assert worst > 100.0  # the leftover is well above the tolerance: the identity fails
        # ... but −K1 s1² − K2 s2² + (J_a3 − 1) s1 s2 stays negative definite: (1 − J_a3)² < 4 K1 K2
        assert (1.0 - acts.actuator_positions(np.array([0.0, 0.0, 0.2]))[1][2]) ** 2 < 4 * K1[2] * K2[2]
