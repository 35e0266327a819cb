"""The cylinder of joint 3: load flow of an unequal-area actuator, volume balance (Eq. 8–12)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize

from tests.actuators.actuator_helpers import BETA, PR, PS, rk4_step

A1 = math.pi * 0.0442**2 / 4  # [m²] Table 4
A2 = math.pi * (0.0442**2 - 0.025**2) / 4  # [m²] Table 4
KQ = 3.5e-8  # [m³/(s·V·√Pa)] Sec. 4


def _steady_velocity(u, load, b, fc, vc):
    """Closed-form load flow of a single-rod cylinder without leakage, r = A1/A2.

    Extending (u > 0): Q1 = A1 v, Q2 = A2 v ⇒ Ps − P1 = r² (P2 − Pr);
    with A1 P1 − A2 P2 = F: P2 = (A1 Ps + A1 r² Pr − F)/(A1 r² + A2), v = k u sqrt(P2 − Pr)/A2.
    Retracting (u < 0): P1 − Pr = r² (Ps − P2) ⇒ P2 = (A1 Pr + A1 r² Ps − F)/(A1 r² + A2),
    v = −k |u| sqrt(Ps − P2)/A2. F = F_load + b v + F_c tanh(v/v_c) (root found on v).
    """
    r2 = (A1 / A2) ** 2

    def residual(v):
        force = load + b * v + fc * math.tanh(v / vc)
        if u > 0:
            p2 = (A1 * PS + A1 * r2 * PR - force) / (A1 * r2 + A2)
            return v - KQ * u * math.sqrt(p2 - PR) / A2
        p2 = (A1 * PR + A1 * r2 * PS - force) / (A1 * r2 + A2)
        return v + KQ * -u * math.sqrt(PS - p2) / A2

    lo, hi = (0.0, 2.0) if u > 0 else (-2.0, 0.0)
    return scipy.optimize.brentq(residual, lo, hi, xtol=1e-15)


@pytest.mark.parametrize(("u", "load", "y0"), [(0.8, 2000.0, 0.03), (-1.0, -1500.0, 0.11), (1.5, -3000.0, 0.02)])
def test_steady_velocity_matches_closed_form_load_flow_within_one_percent(acts, u, load, y0):
    """Cylinder with a 100 kg slider and constant load force, in its own stroke coordinate."""
    cyl = acts.joint_3.replace(internal_leakage=0.0)
    valve, supply, fluid, relief = acts.valve_3, acts.supply, acts.fluid, acts.relief
    mass = 100.0

    def f(x):
        y, yd, p1, p2 = x
        dp1, dp2 = cyl.pressure_rates(y, yd, p1, p2, u, valve, supply, fluid, relief)
        return np.array([yd, (cyl.output_force(yd, p1, p2) - load) / mass, dp1, dp2])

    p1 = (load + A2 * (PS + PR)) / (A1 + A2)
    x = np.array([y0, 0.0, p1, PS + PR - p1])
    dt = 2e-4
    speeds = []
    for k in range(4000):
        x = rk4_step(f, x, dt)
        if k >= 3000:
            speeds.append(x[1])
    v_sim = float(np.mean(speeds))
    v_ref = _steady_velocity(u, load, cyl.viscous_friction, cyl.coulomb_friction, cyl.coulomb_velocity)
    assert 0.0 < x[0] < cyl.stroke
    assert abs(v_sim - v_ref) <= 0.01 * abs(v_ref), (v_sim, v_ref)


def test_volume_balance_integral_of_net_flow_equals_dv_plus_v_over_beta_dp(acts):
    """Joint 3 driven along q3(t) while a pressure loop sets the command: for each chamber
    ∫ Q_in dt = ΔV + ∫ V/β dP, Q_in from the valve/leakage laws, P from the compiled kernel."""
    cyl, lk, valve = acts.joint_3, acts.linkage, acts.valve_3
    w = 2 * math.pi * 1.0

    def q3(t):
        return 1.4 + 0.2 * math.sin(w * t), 0.2 * w * math.cos(w * t)

    def u3(t, p1):
        p_ref = 50e5 + 10e5 * math.sin(2 * math.pi * 8 * t)
        return 0.5 * (p_ref - p1) / 1e5

    def f(t, p):
        qa, qda = q3(t)
        u = np.array([0.0, 0.0, u3(t, p[4])])
        return acts.pressure_derivatives(np.array([0.0, 0.0, qa]), np.array([0.0, 0.0, qda]), p, u)

    dt, n = 2e-5, 10000
    p = np.array([51e5, 51e5, 51e5, 51e5, 50e5, 60e5])
    ts = np.arange(n + 1) * dt
    ps = np.empty((n + 1, 2))
    ps[0] = p[4:]
    for k in range(n):
        t = ts[k]
        k1 = f(t, p)
        k2 = f(t + dt / 2, p + dt / 2 * k1)
        k3 = f(t + dt / 2, p + dt / 2 * k2)
        k4 = f(t + dt, p + dt * k3)
        p = p + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ps[k + 1] = p[4:]
    assert ps.min() > 5e5 and ps.max() < PS  # away from the floor and the relief
    qa = np.array([q3(t)[0] for t in ts])
    us = np.array([u3(t, pc) for t, pc in zip(ts, ps[:, 0], strict=True)])
    y = lk.position(qa)
    v1 = cyl.dead_volume_1 + A1 * y
    v2 = cyl.dead_volume_2 + A2 * (cyl.stroke - y)
    q1v, q2v = valve.flows(us, ps[:, 0], ps[:, 1], acts.supply)
    leak = cyl.internal_leakage * (ps[:, 0] - ps[:, 1])
    qin1 = q1v - leak
    qin2 = -q2v + leak
    for qin, vol, pc in ((qin1, v1, ps[:, 0]), (qin2, v2, ps[:, 1])):
        lhs = np.trapezoid(qin, ts)
        rhs = (vol[-1] - vol[0]) + np.trapezoid(vol / BETA, pc)
        scale = np.trapezoid(np.abs(qin), ts)
        assert abs(lhs - rhs) <= 1e-5 * scale, (lhs, rhs, scale)


def test_joint_torque_is_hinge_jacobian_times_net_force(acts):
    q = np.array([0.0, 0.5, math.radians(70.0)])
    qd = np.array([0.0, 0.0, 0.4])
    p = np.array([51e5, 51e5, 51e5, 51e5, 60e5, 30e5])
    lk = acts.linkage
    ja = -0.3 * 0.075 * math.sin(q[2]) / lk.length(q[2])
    yd = ja * qd[2]
    friction = 1000.0 * yd + 150.0 * math.tanh(yd / 5e-3)
    expected = ja * (A1 * 60e5 - A2 * 30e5 - friction)
    assert math.isclose(acts.joint_torques(q, qd, p)[2], expected, rel_tol=1e-12)
