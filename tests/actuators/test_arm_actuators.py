"""ArmActuators: the controller's Eq. 15–16 terms against the full plant, initial state, limits,
natural frequencies and modified plants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydroarm.actuators import ArmActuators

from hydroarm.errors import ParameterError
from tests.actuators.actuator_helpers import BETA, PR, PS, rk4_step

D = 1.15e-4
A1 = math.pi * 0.0442**2 / 4
A2 = math.pi * (0.0442**2 - 0.025**2) / 4
AREAS = np.array([[D, D], [D, D], [A1, A2]])


def _regular_states(acts, rng, n):
    """States where the plant and the controller's model coincide: every metering edge has
    |ΔP| > p_t (the printed law holds exactly there), the chambers are above the cavitation band and below the
    relief."""
    lim = acts.joint_limits
    pt = 5e5
    lo, hi = PR + 1.2 * pt, PS - 1.2 * pt
    for _ in range(n):
        yield (
            rng.uniform(lim[:, 0], lim[:, 1]),
            rng.uniform(-2, 2, 3),
            rng.uniform(lo, hi, 6),
            rng.uniform(-15, 15, 3),
        )


def test_force_rate_equals_f1_qdot_plus_f2_u_plus_leakage(acts, rng):
    """ẋ3 = A1 Ṗ1 − A2 Ṗ2 of the full model = F1 q̇ + F2 U + Δ_leak (Eq. 16)."""
    for q, qd, p, u in _regular_states(acts, rng, 500):
        dp = acts.pressure_derivatives(q, qd, p, u)
        x3dot = AREAS[:, 0] * dp[0::2] - AREAS[:, 1] * dp[1::2]
        x3, F1, F2, Ja = acts.control_terms(q, qd, p, np.sign(u))
        model = F1 * qd + F2 * u + acts.force_rate_leakage(q, p)
        np.testing.assert_allclose(model, x3dot, rtol=1e-9, atol=1e-6 * np.abs(x3dot).max())
        np.testing.assert_allclose(x3, AREAS[:, 0] * p[0::2] - AREAS[:, 1] * p[1::2], rtol=1e-12)


def test_force_rate_by_finite_differences_in_time(acts, rng):
    """Integrate the full model (q moving) for 1e-6 s and compare Δx3/Δt with F1 q̇ + F2 U."""
    h = 1e-6
    for q, qd, p, u in _regular_states(acts, rng, 50):
        x = np.concatenate([q, p])

        def f(s, qd=qd, u=u):
            return np.concatenate([qd, acts.pressure_derivatives(s[:3], qd, s[3:], u)])

        xp, xm = rk4_step(f, x, h), rk4_step(f, x, -h)
        x3p = acts.control_terms(xp[:3], qd, xp[3:], u).x3
        x3m = acts.control_terms(xm[:3], qd, xm[3:], u).x3
        _, F1, F2, _ = acts.control_terms(q, qd, p, u)
        model = F1 * qd + F2 * u + acts.force_rate_leakage(q, p)
        np.testing.assert_allclose((x3p - x3m) / (2 * h), model, rtol=1e-6, atol=1.0)


def test_f1_and_ja_closed_forms(acts):
    q = np.array([0.2, 0.5, math.radians(90.0)])
    _, F1, F2, Ja = acts.control_terms(q, np.zeros(3), np.full(6, 50e5), np.ones(3))
    v1 = 1.2e-4 + D * (0.2 + math.radians(120.0))
    v2 = 1.2e-4 + D * (math.radians(120.0) - 0.2)
    assert math.isclose(F1[0], -BETA * D * D * (1 / v1 + 1 / v2), rel_tol=1e-12)
    ja3 = -0.3 * 0.075 / math.hypot(0.3, 0.075)
    np.testing.assert_allclose(Ja, [1.0, 1.0, ja3], rtol=1e-12)
    assert F1[2] > 0.0  # J_a3 < 0
    assert np.all(F2 > 0.0)


def test_f2_stays_positive_at_the_pressure_extremes(acts):
    """Remark 2: ξ → 0 when P1 = Ps (supply branch) or P2 = Pr; the floor keeps F2 > 0."""
    q = np.array([0.0, 0.5, 1.0])
    p = np.array([PS, PR, PS, PR, PS, PR])
    terms = acts.control_terms(q, np.zeros(3), p, np.ones(3))
    F2 = terms.F2
    assert np.all(F2 > 0.0) and np.all(np.isfinite(F2))
    # exactly κ1 k_q sqrt(floor) + κ2 k_q sqrt(floor) for joint 1
    v1 = 1.2e-4 + D * math.radians(120.0)
    floor = 2.16e-8 * math.sqrt(acts.xi_floor_pressure)
    assert math.isclose(F2[0], 2 * BETA * D / v1 * floor, rel_tol=1e-12)
    assert terms.Ja[0] == 1.0


def test_initial_pressures_hold_the_load_and_are_an_equilibrium(acts):
    q = np.array([0.1, 0.6, 0.8])  # the paper's q(0)
    load = np.array([5.0, 180.0, -40.0])
    p = acts.initial_pressures(q, load)
    # static torque balance and P1 + P2 = Ps + Pr
    np.testing.assert_allclose(acts.joint_torques(q, np.zeros(3), p), load, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(p[0::2] + p[1::2], PS + PR, rtol=1e-14)
    # the critically-centred valve holds it: the command that feeds the cross-port leakage through
    # both edges (u* = C_in ΔP / (k_q sqrt(Ps − P1)) for ΔP > 0) gives dP/dt = 0
    cin = np.array([5e-13, 5e-13, 1e-13])
    kq = np.array([2.16e-8, 2.16e-8, 3.5e-8])
    dpl = p[0::2] - p[1::2]
    head = np.where(dpl >= 0, PS - p[0::2], p[0::2] - PR)
    u_hold = cin * dpl / (kq * np.sqrt(head))
    dp = acts.pressure_derivatives(q, np.zeros(3), p, u_hold)
    np.testing.assert_allclose(dp, 0.0, atol=1e-3)
    with pytest.raises(ParameterError, match="joint 2"):
        acts.initial_pressures(q, np.array([0.0, 5000.0, 0.0]))
    np.testing.assert_allclose(acts.initial_pressures(q)[:2], (PS + PR) / 2)


def test_hydraulic_natural_frequency_closed_form(acts):
    q = np.array([0.0, math.radians(45.0), math.radians(90.0)])
    inertia = np.array([2.0, 3.0, 0.2])
    w = acts.hydraulic_natural_frequencies(q, inertia)
    v = 1.2e-4 + D * math.radians(120.0)
    assert math.isclose(w[0], math.sqrt(BETA * D * D * (2 / v) / 2.0), rel_tol=1e-12)
    y = math.hypot(0.3, 0.075) - acts.linkage.d0
    v1 = 1.2e-4 + A1 * y
    v2 = 1.2e-4 + A2 * (acts.joint_3.stroke - y)
    ja = -0.3 * 0.075 / math.hypot(0.3, 0.075)
    assert math.isclose(w[2], math.sqrt(BETA * (A1**2 / v1 + A2**2 / v2) * ja**2 / 0.2), rel_tol=1e-12)
    with pytest.raises(ParameterError, match="inertia_diag"):
        acts.hydraulic_natural_frequencies(q, np.array([1.0, 0.0, 1.0]))


def test_limits(acts):
    np.testing.assert_allclose(
        np.degrees(acts.joint_limits), [[-120, 120], [-30, 120], [10, 160]], rtol=0, atol=1e-9
    )
    sl = acts.stroke_limits
    np.testing.assert_allclose(sl[:2], np.radians([[-120, 120], [-30, 120]]), rtol=1e-15)
    assert sl[2, 0] == 0.0 and sl[2, 1] == acts.joint_3.stroke
    np.testing.assert_allclose(acts.max_commands, 15.0)


def test_reduced_bulk_modulus_scales_every_pressure_rate(acts, rng):
    """dP/dt ∝ β everywhere (outside nothing else depends on β): −30 % β ⇒ −30 % rates."""
    weak = acts.replace(bulk_modulus=0.7 * 1.25e9)
    assert weak.fluid.bulk_modulus == pytest.approx(0.875e9)
    assert acts.fluid.bulk_modulus == 1.25e9  # the nominal plant is untouched
    lim = acts.joint_limits
    for _ in range(50):
        q = rng.uniform(lim[:, 0], lim[:, 1])
        qd, p, u = rng.uniform(-2, 2, 3), rng.uniform(0, PS, 6), rng.uniform(-15, 15, 3)
        np.testing.assert_allclose(
            weak.pressure_derivatives(q, qd, p, u), 0.7 * acts.pressure_derivatives(q, qd, p, u), rtol=1e-12
        )


def test_replace_routes_component_fields_and_rejects_ambiguous_names(acts):
    m = acts.replace(valve_3__flow_gain=4e-8, supply_pressure=120e5,
                     relief=acts.relief.replace(cracking_pressure=130e5))
    assert m.valve_3.flow_gain == 4e-8 and m.valve_1.flow_gain == 2.16e-8
    assert m.supply.supply_pressure == 120e5
    assert m.packed_params is not acts.packed_params
    with pytest.raises(ParameterError, match="valve_1__flow_gain"):
        acts.replace(flow_gain=1e-8)
    with pytest.raises(ParameterError, match="no component"):
        acts.replace(not_a_field=1.0)
    with pytest.raises(ParameterError, match="no field"):
        acts.replace(valve_1__bogus=1.0)
    with pytest.raises(ParameterError, match="cracking_pressure"):
        acts.replace(supply_pressure=115e5)  # relief must stay above supply


def test_spool_dynamics_variant(rng):
    acts = ArmActuators.paper(spool_dynamics=True)
    static = ArmActuators.paper()
    q, qd, p = np.array([0.1, 0.6, 0.8]), np.array([0.1, -0.2, 0.3]), rng.uniform(10e5, 90e5, 6)
    xv = np.array([2.0, -1.0, 20.0, 100.0, -50.0, 0.0])
    u = np.array([3.0, 3.0, -3.0])
    dp, dxv = acts.derivatives(q, qd, p, xv, u)
    # the flows use the spool position (saturated), not the command
    np.testing.assert_allclose(dp, static.pressure_derivatives(q, qd, p, [2.0, -1.0, 15.0]), rtol=1e-14)
    wn, z = 2 * math.pi * 80.0, 0.7
    np.testing.assert_allclose(dxv[:3], xv[3:])
    np.testing.assert_allclose(dxv[3:], wn**2 * (u - xv[:3]) - 2 * z * wn * xv[3:], rtol=1e-14)
    dps, dxs = static.derivatives(q, qd, p, np.zeros(0), u)
    assert dxs.shape == (0,)
    np.testing.assert_allclose(dps, static.pressure_derivatives(q, qd, p, u))
    with pytest.raises(ParameterError, match="static"):
        static.spool_derivatives(np.zeros(6), u)


def test_wrapper_rejects_wrong_shapes(acts):
    with pytest.raises(ParameterError, match=r"p must have shape \(6,\)"):
        acts.pressure_derivatives(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(ParameterError, match="u must have shape"):
        acts.pressure_derivatives(np.zeros(3), np.zeros(3), np.zeros(6), np.zeros(2))
