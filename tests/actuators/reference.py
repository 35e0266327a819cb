"""Plain-numpy transcription of the actuator equations (Eq. 3–13), independent of the package.

The package writes each law once, as a compiled scalar function that the kernels and the
component classes share; this module writes them again, from the papers' formulas and the
component docstrings, in numpy and in different terms (the hinge with cos(π − q3), the valve
branches with ``np.where``, the volumes with the swept stroke clipped before the area), and
reads every parameter from the component dataclasses rather than from ``packed_params``, so a
test comparing the two catches a law or a packing offset that is wrong in the package.
"""

from __future__ import annotations

import numpy as np


def hinge(lk, q3):
    """(y, J_a3) of the hinge: L = sqrt(d1² + d2² − 2 d1 d2 cos(π − q3)), y = L − d0,
    J_a3 = −d1 d2 sin(π − q3) / L (Eq. 3–4)."""
    L = np.sqrt(lk.d1**2 + lk.d2**2 - 2.0 * lk.d1 * lk.d2 * np.cos(np.pi - q3))
    return L - lk.d0, -lk.d1 * lk.d2 * np.sin(np.pi - q3) / L


def positions(acts, q):
    """(y, J_a) (3,) each: rotaries y = q, J_a = 1 (Eq. 6); the cylinder through the hinge."""
    y3, j3 = hinge(acts.linkage, q[2])
    return np.array([q[0], q[1], y3]), np.array([1.0, 1.0, j3])


def root(dp, pt):
    """sign(ΔP) sqrt(|ΔP|) above p_t, sqrt(p_t) g(|ΔP|/p_t) with g(s) = (45 s − 18 s³ + 5 s⁵)/32 below."""
    a = np.abs(dp)
    s = np.minimum(a / pt, 1.0)
    laminar = np.sqrt(pt) * (45.0 * s - 18.0 * s**3 + 5.0 * s**5) / 32.0
    return np.sign(dp) * np.where(a >= pt, np.sqrt(a), laminar)


def valve_flows(valve, x, p1, p2, ps, pr):
    """(Q1, Q2) of Eq. 11–12 with the opening saturated to ±max_command."""
    x = np.clip(x, -valve.max_command, valve.max_command)
    pt = valve.transition_pressure
    r1 = np.where(x >= 0.0, root(ps - p1, pt), root(p1 - pr, pt))
    r2 = np.where(x >= 0.0, root(p2 - pr, pt), root(ps - p2, pt))
    return valve.flow_gain * x * r1, valve.flow_gain * x * r2


def relief(rv, p):
    """Relief flow: 0 below cracking, K x²/(2δ) in the band, K (x − δ/2) above."""
    x = p - rv.cracking_pressure
    d = rv.smoothing_band
    return np.where(x <= 0.0, 0.0, np.where(x < d, rv.gain * x * x / (2.0 * d), rv.gain * (x - 0.5 * d)))


def chamber_rate(fluid, p, vol, q):
    """β/V [max(q, 0) + w(P) min(q, 0)], w = 1 / s + s² − s³ / s above / in / below the band."""
    s = (p - fluid.cavitation_pressure) / fluid.cavitation_band
    w = np.where(s >= 1.0, 1.0, np.where(s >= 0.0, s + s**2 - s**3, s))
    return fluid.bulk_modulus / vol * (np.maximum(q, 0.0) + w * np.minimum(q, 0.0))


def pressure_derivatives(acts, q, qd, p, u):
    """dP/dt (6,) [Pa/s] of the three actuators for openings u [V] (Eq. 3–4, 9–12)."""
    q, qd, p, u = (np.asarray(a, dtype=float) for a in (q, qd, p, u))
    y, ja = positions(acts, q)
    ps, pr = acts.supply.supply_pressure, acts.supply.return_pressure
    out = np.empty(6)
    for i, (act, valve) in enumerate(zip(acts.actuators, acts.valves, strict=True)):
        p1, p2 = p[2 * i], p[2 * i + 1]
        yd = ja[i] * qd[i]
        v1 = act.dead_volume_1 + act.area_1 * max(y[i] - act.position_min, 0.0)
        v2 = act.dead_volume_2 + act.area_2 * max(act.position_max - y[i], 0.0)
        Q1, Q2 = valve_flows(valve, u[i], p1, p2, ps, pr)
        leak = act.internal_leakage * (p1 - p2)
        q1 = Q1 - act.area_1 * yd - leak - act.external_leakage_1 * (p1 - pr) - relief(acts.relief, p1)
        q2 = -Q2 + act.area_2 * yd + leak - act.external_leakage_2 * (p2 - pr) - relief(acts.relief, p2)
        out[2 * i] = chamber_rate(acts.fluid, p1, v1, q1)
        out[2 * i + 1] = chamber_rate(acts.fluid, p2, v2, q2)
    return out


def joint_torques(acts, q, qd, p):
    """τ (3,) [N·m] = J_a (A1 P1 − A2 P2 − b ẏ − F_c tanh(ẏ / v_c)) (Eq. 5, 8 with friction)."""
    q, qd, p = (np.asarray(a, dtype=float) for a in (q, qd, p))
    _, ja = positions(acts, q)
    tau = np.empty(3)
    for i, act in enumerate(acts.actuators):
        yd = ja[i] * qd[i]
        f = act.area_1 * p[2 * i] - act.area_2 * p[2 * i + 1]
        f -= act.viscous_friction * yd + act.coulomb_friction * np.tanh(yd / act.coulomb_velocity)
        tau[i] = ja[i] * f
    return tau


def plant_torques(plant, x):
    """The plant's joint torques at state x in numpy: the actuators' minus the joint viscous
    friction and the end stops' torque: past a stop by δ, k δ0 P(δ/δ0) + c w(δ/δ0) q̇_in with
    P(s) = s²/2 (s < 1) or s − 1/2, w(s) = s² (3 − 2 s) (s < 1) or 1 (written here from the law
    as documented on Plant, independently of the kernel's ``_stop_torque``)."""
    from hydroarm.sim._rk4 import FRIC

    f = {name: plant.fric[FRIC.slice(name)] for name in FRIC}  # the plant's terms, by their names
    q, v = np.asarray(x[0:3], float), np.asarray(x[3:6], float)
    tau = joint_torques(plant.actuators, q, v, x[6:12]) - f["B"] * v
    k, c, d0 = f["KSTOP"][0], f["CSTOP"][0], f["DSTOP"][0]
    if k == 0.0:
        return tau
    for depth, inward, sign in ((f["QMIN"] - q, -v, 1.0), (q - f["QMAX"], v, -1.0)):
        s = np.maximum(depth, 0.0) / d0
        spring = np.where(s < 1.0, k * d0 * s * s / 2.0, k * (depth - d0 / 2.0))  # k d0 P(s)
        weight = np.where(s < 1.0, s * s * (3.0 - 2.0 * s), 1.0)  # w(s)
        tau += sign * np.where(depth > 0.0, spring + c * weight * inward, 0.0)
    return tau


def control_terms(acts, q, p, u_sign):
    """(x3, F1, F2, J_a) (3,) each of the controller's model (Eq. 15–16), derived here from
    ẋ3 = A1 Ṗ1 − A2 Ṗ2 with Ṗ_i = β q_i / V_i, q1 = Q1 − A1 J_a q̇, q2 = −Q2 + A2 J_a q̇ and
    Q_i = ξ_i U: F1 = −β (A1²/V1 + A2²/V2) J_a, F2 = β (A1 ξ1 / V1 + A2 ξ2 / V2), with the
    printed ξ_i = k_q sqrt(ΔP_i) of the branch u_sign ≥ 0 (supply → chamber 1) floored at
    k_q sqrt(acts.xi_floor_pressure) (Remark 2)."""
    q, p, u_sign = (np.asarray(a, dtype=float) for a in (q, p, u_sign))
    y, ja = positions(acts, q)
    ps, pr = acts.supply.supply_pressure, acts.supply.return_pressure
    beta, floor = acts.fluid.bulk_modulus, acts.xi_floor_pressure
    x3, f1, f2 = np.empty(3), np.empty(3), np.empty(3)
    for i, (act, valve) in enumerate(zip(acts.actuators, acts.valves, strict=True)):
        p1, p2 = p[2 * i], p[2 * i + 1]
        v1 = act.dead_volume_1 + act.area_1 * max(y[i] - act.position_min, 0.0)
        v2 = act.dead_volume_2 + act.area_2 * max(act.position_max - y[i], 0.0)
        d1 = np.where(u_sign[i] >= 0.0, ps - p1, p1 - pr)
        d2 = np.where(u_sign[i] >= 0.0, p2 - pr, ps - p2)
        xi1 = valve.flow_gain * np.sqrt(np.maximum(d1, floor))
        xi2 = valve.flow_gain * np.sqrt(np.maximum(d2, floor))
        x3[i] = act.area_1 * p1 - act.area_2 * p2
        f1[i] = -beta * (act.area_1**2 / v1 + act.area_2**2 / v2) * ja[i]
        f2[i] = beta * (act.area_1 * xi1 / v1 + act.area_2 * xi2 / v2)
    return x3, f1, f2, ja
