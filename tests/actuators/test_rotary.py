"""Rotary actuators (joints 1–2): load flow, leakage decay and mirror symmetry (Eq. 8–12)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from tests.actuators.actuator_helpers import BETA, PR, PS, rk4_step

D = 1.15e-4  # [m³/rad] Table 4
KQ = 2.16e-8  # [m³/(s·V·√Pa)] Sec. 4
Q_MIN = math.radians(-120.0)


def _steady_velocity(u, load, b, fc, vc, c_in):
    """Closed-form load-flow equation of a symmetric actuator, friction and leakage included.

    Q1 = Q2 = D v + C_in P_L and Q1 = k u sqrt(Ps − P1), Q2 = k u sqrt(P2 − Pr) give
    Ps − P1 = P2 − Pr, i.e. Q = k |u| sqrt((Ps − Pr − s P_L) / 2) with s = sign(u); the torque
    balance gives P_L = (τ_load + b v + F_c tanh(v / v_c)) / D.
    """
    s = math.copysign(1.0, u)

    def residual(v):
        pl = (load + b * v + fc * math.tanh(v / vc)) / D
        return D * v + c_in * pl - s * KQ * abs(u) * math.sqrt((PS - PR - s * pl) / 2.0)

    lo, hi = (0.0, 10.0) if u > 0 else (-10.0, 0.0)
    return scipy.optimize.brentq(residual, lo, hi, xtol=1e-14)


@pytest.mark.parametrize(("u", "load", "q0"), [(3.0, 150.0, -1.8), (-2.0, 120.0, 1.8), (6.0, -80.0, -1.8)])
def test_steady_velocity_matches_closed_form_load_flow_within_one_percent(acts, u, load, q0):
    """Joint 1 with inertia 1.5 kg·m², constant command and constant load torque τ_load."""
    inertia = 1.5
    j1 = acts.joint_1
    others_p = np.array([51e5, 51e5, 41e5, 61e5])
    ucmd = np.array([u, 0.0, 0.0])

    def f(x):
        q = np.array([x[0], 0.0, 1.0])
        qd = np.array([x[1], 0.0, 0.0])
        p = np.concatenate([x[2:4], others_p])
        dp = acts.pressure_derivatives(q, qd, p, ucmd)
        tau = acts.joint_torques(q, qd, p)[0]
        return np.array([x[1], (tau - load) / inertia, dp[0], dp[1]])

    p0 = acts.initial_pressures(np.array([q0, 0.0, 1.0]), np.array([load, 0.0, 0.0]))[:2]
    x = np.array([q0, 0.0, *p0])
    dt = 1e-4
    speeds = []
    for k in range(8000):
        x = rk4_step(f, x, dt)
        if k >= 6000:
            speeds.append(x[1])
    v_sim = float(np.mean(speeds))
    v_ref = _steady_velocity(u, load, j1.viscous_friction, j1.coulomb_friction, j1.coulomb_velocity,
                             j1.internal_leakage)
    assert j1.lower_limit < x[0] < j1.upper_limit
    assert abs(v_sim - v_ref) <= 0.01 * abs(v_ref), (v_sim, v_ref)


def _blocked_closed_form(a, b, p0, t):
    """p(t) of the affine system p' = a p + b by the matrix exponential (independent of RK4)."""
    n = len(p0)
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = a
    m[:n, n] = b
    z = scipy.linalg.expm(m * t) @ np.append(p0, 1.0)
    return z[:n]


def test_blocked_actuator_holds_pressure_except_modelled_leakage(acts):
    """u = 0, q̇ = 0: only cross-port and external leakage move the pressures."""
    cex1, cex2, cin = 2e-13, 1e-13, acts.joint_2.internal_leakage
    plant = acts.replace(joint_2__external_leakage_1=cex1, joint_2__external_leakage_2=cex2)
    q = np.array([0.0, 0.4, 1.2])
    qd, u = np.zeros(3), np.zeros(3)
    v1 = 1.2e-4 + D * (0.4 + math.radians(30.0))
    v2 = 1.2e-4 + D * (math.radians(120.0) - 0.4)
    a = BETA * np.array([[-(cin + cex1) / v1, cin / v1], [cin / v2, -(cin + cex2) / v2]])
    b = BETA * np.array([cex1 * PR / v1, cex2 * PR / v2])
    p = np.array([20e5, 20e5, 80e5, 15e5, 41e5, 61e5])
    p0 = p[2:4].copy()
    dt, n = 1e-3, 400
    for _ in range(n):
        p = rk4_step(lambda x: plant.pressure_derivatives(q, qd, x, u), p, dt)
    np.testing.assert_allclose(p[2:4], _blocked_closed_form(a, b, p0, n * dt), rtol=1e-9)
    # joint 1 (equal pressures, no external leakage) holds its pressures exactly
    assert np.all(p[:2] == 20e5)


def test_cross_port_leakage_decay_rate(acts):
    q = np.array([0.5, 0.0, 1.0])
    p = np.array([70e5, 20e5, 51e5, 51e5, 41e5, 61e5])
    v1 = 1.2e-4 + D * (0.5 - Q_MIN)
    v2 = 1.2e-4 + D * (math.radians(120.0) - 0.5)
    rate = BETA * 5e-13 * (1 / v1 + 1 / v2)
    dt, n = 1e-3, 300
    for _ in range(n):
        p = rk4_step(lambda x: acts.pressure_derivatives(q, np.zeros(3), x, np.zeros(3)), p, dt)
    assert math.isclose(p[0] - p[1], 50e5 * math.exp(-rate * n * dt), rel_tol=1e-9)
    # the oil volume is conserved: V1 P1 + V2 P2 constant (no external leakage)
    assert math.isclose(v1 * p[0] + v2 * p[1], v1 * 70e5 + v2 * 20e5, rel_tol=1e-12)


def test_mirrored_state_gives_swapped_pressure_rates_and_opposite_torque(acts, rng):
    """Symmetric actuator (V01 = V02): mirroring q about mid-stroke, swapping the chambers and
    reversing u and q̇ swaps dP1/dt and dP2/dt and reverses the torque."""
    lim = acts.joint_limits
    for _ in range(300):
        q = rng.uniform(lim[:, 0], lim[:, 1])
        qd = rng.uniform(-2, 2, 3)
        p = rng.uniform(0.0, PS, 6)
        u = rng.uniform(-15, 15, 3)
        qm = q.copy()
        qm[:2] = lim[:2, 0] + lim[:2, 1] - q[:2]
        qdm = qd.copy()
        qdm[:2] = -qd[:2]
        pm = p.copy()
        pm[[0, 1, 2, 3]] = p[[1, 0, 3, 2]]
        um = u.copy()
        um[:2] = -u[:2]
        dp = acts.pressure_derivatives(q, qd, p, u)
        dpm = acts.pressure_derivatives(qm, qdm, pm, um)
        np.testing.assert_allclose(dpm[[1, 0, 3, 2]], dp[:4], rtol=1e-12, atol=1e-6)
        np.testing.assert_allclose(
            acts.joint_torques(qm, qdm, pm)[:2], -acts.joint_torques(q, qd, p)[:2], rtol=1e-12, atol=1e-9
        )
