"""Compiled hot path: all three actuators' pressure derivatives in one numba call (Eq. 3–13).

The simulator's RK4 evaluates the actuators four times per step (800 000 times in the paper's
20 s run at 1e-4 s), so this module composes, for the three actuators at once, the compiled
scalar laws of the component modules — :mod:`~hydroarm.actuators.base_actuator` (Eq. 8, the
Eq. 9–10 volumes and brackets, the controller's terms of Eq. 15–16),
:mod:`~hydroarm.actuators.chamber` (Eq. 9–10), :mod:`~hydroarm.actuators.servo_valve` (Eq. 11–13),
:mod:`~hydroarm.actuators.orifice`, :mod:`~hydroarm.actuators.fluid`,
:mod:`~hydroarm.actuators.relief_valve`, :mod:`~hydroarm.actuators.friction` and
:mod:`~hydroarm.actuators.linkage` (Eq. 3–4) — and writes none of them again. Every parameter
is read from one flat float64 array built by :func:`pack` (or ``ArmActuators.packed_params``).
All arrays are float64, C-contiguous; the functions allocate nothing and write into ``out``
arrays the caller preallocates, so they can be called from another ``@njit`` function (the
simulator's RK4 step) or from Python.

Signatures (q, qd: joint angle [rad] / velocity [rad/s], shape (3,); p: chamber pressures [Pa]
``[P1_1, P2_1, P1_2, P2_2, P1_3, P2_3]``, shape (6,); prm: ``packed_params``, shape (N_PARAMS,)):

``pressure_rates(q, qd, p, x_v, prm, dp) -> None``
    dp (6,) ← dP/dt [Pa/s]. ``x_v`` (3,) is the valve opening [V]: the command u for static
    valves (Eq. 14), the spool position ``xs[0:3]`` with spool dynamics; it is saturated to
    ±max_command inside.
``spool_rates(xs, u, prm, dxs) -> None``
    dxs (6,) ← d/dt of the spool state ``xs = [x_v1, x_v2, x_v3, ẋ_v1, ẋ_v2, ẋ_v3]`` [V, V/s]
    for the command u (3,) [V] (Eq. 13). Only meaningful when ``prm[G_SPOOL] == 1``.
``actuator_torques(q, qd, p, prm, tau) -> None``
    tau (3,) ← joint torques [N·m]: J_a (A1 P1 − A2 P2 − F_f(J_a q̇)) (Eq. 5, 8 with friction).
``actuator_positions(q, prm, y, ja) -> None``
    y (3,) ← actuator positions [rad, rad, m], ja (3,) ← J_a = dy/dq [1, 1, m/rad] (Eq. 3–4, 6).
``actuator_terms(q, p, prm, floor, u_sign, out) -> None``
    out (4, 3) ← the controller's terms x3, F1, F2, J_a of Eq. 15–16 (``ArmActuators.control_terms``;
    the controllers' kernel calls the per-actuator :func:`control_terms` inline).
``actuator_stiffnesses(q, prm, out) -> None``
    out (3, 3) ← κ1, κ2 (Eq. 15) and J_a.

Pressures are absolute; the hinge is valid for 0 < q3 < π. Positions past a stop clip the swept
volume at zero (the end stops themselves are the simulator's). Compiled with ``cache=True``: the
first import in a fresh checkout compiles for a few seconds, later ones load the cache.

Layout of ``prm``: actuator i (0, 1, 2) occupies ``prm[i*NA : (i+1)*NA]`` indexed by the ``I_*``
offsets of :data:`ACTUATOR`; the global block :data:`GLOBAL` starts at ``G0 = 3*NA`` and is indexed
by the ``G_*`` constants. Both are declared once below (:func:`hydroarm._layout.layout`).
"""

from __future__ import annotations

import numpy as np
from hydroarm.actuators.base_actuator import (
    actuator_force,
    chamber_volumes,
    command_coefficient,
    net_inflows,
    oil_stiffnesses,
    velocity_coefficient,
)
from hydroarm.actuators.chamber import pressure_rate
from hydroarm.actuators.friction import friction_force
from hydroarm.actuators.linkage import hinge_jacobian, hinge_length
from hydroarm.actuators.relief_valve import relief_flow
from hydroarm.actuators.servo_valve import flow_1, flow_2, saturate, spool_acceleration, xi_1, xi_2
from numba import njit

from hydroarm._layout import layout

#: One actuator's block of ``prm`` (each entry one float).
ACTUATOR = layout(
    ("KIND", 1),  # 0 = rotary (y = q, J_a = 1), 1 = cylinder through the hinge (Eq. 3–4)
    ("A1", 1),  # [m²] or [m³/rad]
    ("A2", 1),  # [m²] or [m³/rad]
    ("YMIN", 1),  # [m] or [rad] stop where chamber 1 is at its dead volume
    ("YMAX", 1),  # [m] or [rad] stop where chamber 2 is at its dead volume
    ("V01", 1),  # [m³]
    ("V02", 1),  # [m³]
    ("CIN", 1),  # [m³/(s·Pa)]
    ("CEX1", 1),  # [m³/(s·Pa)]
    ("CEX2", 1),  # [m³/(s·Pa)]
    ("KQ", 1),  # [m³/(s·V·√Pa)]
    ("UMAX", 1),  # [V]
    ("PT", 1),  # [Pa] orifice laminar transition
    ("WV", 1),  # [rad/s] spool natural frequency (0 = static)
    ("ZV", 1),  # [-] spool damping
    ("BV", 1),  # [N·s/m] or [N·m·s/rad] viscous friction
    ("FC", 1),  # [N] or [N·m] Coulomb friction
    ("VC", 1),  # [m/s] or [rad/s] Coulomb tanh velocity scale
    ("D0", 1),  # [m] hinge retracted length (cylinder only)
    ("D1", 1),  # [m] hinge distance on the upper arm (cylinder only)
    ("D2", 1),  # [m] hinge distance on the forearm (cylinder only)
)
NA = ACTUATOR.size
#: The global block of ``prm``, after the three actuator blocks.
GLOBAL = layout(
    ("PS", 1),  # [Pa] supply pressure
    ("PR", 1),  # [Pa] return pressure
    ("BETA", 1),  # [Pa] bulk modulus
    ("PCAV", 1),  # [Pa] cavitation floor
    ("DCAV", 1),  # [Pa] cavitation band
    ("PCRACK", 1),  # [Pa] relief cracking pressure
    ("DREL", 1),  # [Pa] relief smoothing band
    ("KREL", 1),  # [m³/(s·Pa)] relief gain
    ("SPOOL", 1),  # 1.0 if the valves have spool dynamics, else 0.0
    base=3 * NA,
)
G0 = GLOBAL.base
N_PARAMS = GLOBAL.end
# module-level ints, frozen by numba as compile-time constants (tests/test_layouts.py checks them)
I_KIND = ACTUATOR["KIND"]
I_A1 = ACTUATOR["A1"]
I_A2 = ACTUATOR["A2"]
I_YMIN = ACTUATOR["YMIN"]
I_YMAX = ACTUATOR["YMAX"]
I_V01 = ACTUATOR["V01"]
I_V02 = ACTUATOR["V02"]
I_CIN = ACTUATOR["CIN"]
I_CEX1 = ACTUATOR["CEX1"]
I_CEX2 = ACTUATOR["CEX2"]
I_KQ = ACTUATOR["KQ"]
I_UMAX = ACTUATOR["UMAX"]
I_PT = ACTUATOR["PT"]
I_WV = ACTUATOR["WV"]
I_ZV = ACTUATOR["ZV"]
I_BV = ACTUATOR["BV"]
I_FC = ACTUATOR["FC"]
I_VC = ACTUATOR["VC"]
I_D0 = ACTUATOR["D0"]
I_D1 = ACTUATOR["D1"]
I_D2 = ACTUATOR["D2"]
G_PS = GLOBAL["PS"]
G_PR = GLOBAL["PR"]
G_BETA = GLOBAL["BETA"]
G_PCAV = GLOBAL["PCAV"]
G_DCAV = GLOBAL["DCAV"]
G_PCRACK = GLOBAL["PCRACK"]
G_DREL = GLOBAL["DREL"]
G_KREL = GLOBAL["KREL"]
G_SPOOL = GLOBAL["SPOOL"]


@njit(cache=True, inline="always")
def position(qi, prm, b):
    """(y, J_a) of actuator block b at joint angle qi: (qi, 1) for a rotary (Eq. 6), the hinge's
    stroke L(qi) − d0 and J_a3 for the cylinder (Eq. 3–4)."""
    if prm[b + I_KIND] == 0.0:
        return qi, 1.0
    d1 = prm[b + I_D1]
    d2 = prm[b + I_D2]
    L = hinge_length(qi, d1, d2)
    return L - prm[b + I_D0], hinge_jacobian(qi, d1, d2, L)


@njit(cache=True, inline="always")
def volumes(y, prm, b):
    """(V1, V2) [m³] of actuator block b at position y (Eq. 9–10 volumes)."""
    return chamber_volumes(y, prm[b + I_A1], prm[b + I_A2], prm[b + I_YMIN], prm[b + I_YMAX],
                           prm[b + I_V01], prm[b + I_V02])


@njit(cache=True, inline="always")
def force(p1, p2, prm, b):
    """x3 = A1 P1 − A2 P2 of actuator block b (Eq. 8)."""
    return actuator_force(prm[b + I_A1], p1, prm[b + I_A2], p2)


@njit(cache=True, inline="always")
def stiffnesses(qi, prm, b):
    """(κ1, κ2, J_a) of actuator block b at joint angle qi: κ_i = β A_i / V_i (Eq. 15)."""
    y, ja = position(qi, prm, b)
    v1, v2 = volumes(y, prm, b)
    k1, k2 = oil_stiffnesses(prm[b + I_A1], prm[b + I_A2], v1, v2, prm[G_BETA])
    return k1, k2, ja


@njit(cache=True, inline="always")
def control_terms(qi, p1, p2, prm, b, floor):
    """(x3, F1, F2 for U ≥ 0, F2 for U < 0, J_a) of actuator block b (Eq. 15–16) at joint angle
    qi and pressures p1, p2, with ξ_i ≥ k_q sqrt(floor) (Remark 2; ``floor`` [Pa]). U ≥ 0 is the
    branch supply → chamber 1."""
    k1, k2, ja = stiffnesses(qi, prm, b)
    ps = prm[G_PS]
    pr = prm[G_PR]
    kq = prm[b + I_KQ]
    f1 = velocity_coefficient(k1, k2, prm[b + I_A1], prm[b + I_A2], ja)
    f2p = command_coefficient(k1, k2, xi_1(True, p1, ps, pr, kq, floor), xi_2(True, p2, ps, pr, kq, floor))
    f2n = command_coefficient(k1, k2, xi_1(False, p1, ps, pr, kq, floor), xi_2(False, p2, ps, pr, kq, floor))
    return force(p1, p2, prm, b), f1, f2p, f2n, ja


@njit(cache=True)
def actuator_terms(q, p, prm, floor, u_sign, out):
    """out (4, 3) ← rows x3, F1, F2 (the branch of u_sign: ≥ 0 supply → chamber 1), J_a of the
    three actuators (Eq. 15–16, Remark 2's floor [Pa])."""
    for i in range(3):
        x3, f1, f2p, f2n, ja = control_terms(q[i], p[2 * i], p[2 * i + 1], prm, i * NA, floor)
        out[0, i] = x3
        out[1, i] = f1
        out[2, i] = f2p if u_sign[i] >= 0.0 else f2n
        out[3, i] = ja


@njit(cache=True)
def actuator_stiffnesses(q, prm, out):
    """out (3, 3) ← rows κ1, κ2 (Eq. 15), J_a of the three actuators at q."""
    for i in range(3):
        out[0, i], out[1, i], out[2, i] = stiffnesses(q[i], prm, i * NA)


@njit(cache=True)
def actuator_positions(q, prm, y, ja):
    """y (3,) ← actuator positions, ja (3,) ← J_a = dy/dq (Eq. 3–4, 6)."""
    for i in range(3):
        y[i], ja[i] = position(q[i], prm, i * NA)


@njit(cache=True)
def pressure_rates(q, qd, p, x_v, prm, dp):
    """dp (6,) ← dP/dt [Pa/s] of all chambers for valve openings x_v [V] (Eq. 3–4, 9–12)."""
    ps = prm[G_PS]
    pr = prm[G_PR]
    beta = prm[G_BETA]
    pcav = prm[G_PCAV]
    dcav = prm[G_DCAV]
    crack = prm[G_PCRACK]
    drel = prm[G_DREL]
    krel = prm[G_KREL]
    for i in range(3):
        b = i * NA
        y, ja = position(q[i], prm, b)
        v1, v2 = volumes(y, prm, b)
        p1 = p[2 * i]
        p2 = p[2 * i + 1]
        x = saturate(x_v[i], prm[b + I_UMAX])
        kq = prm[b + I_KQ]
        pt = prm[b + I_PT]
        n1, n2 = net_inflows(ja * qd[i], p1, p2, flow_1(x, p1, ps, pr, kq, pt), flow_2(x, p2, ps, pr, kq, pt),
                             prm[b + I_A1], prm[b + I_A2], prm[b + I_CIN], prm[b + I_CEX1], prm[b + I_CEX2], pr,
                             relief_flow(p1, crack, drel, krel), relief_flow(p2, crack, drel, krel))
        dp[2 * i] = pressure_rate(p1, v1, n1, beta, pcav, dcav)  # Eq. 9
        dp[2 * i + 1] = pressure_rate(p2, v2, n2, beta, pcav, dcav)  # Eq. 10


@njit(cache=True)
def spool_rates(xs, u, prm, dxs):
    """dxs (6,) ← d/dt [x_v, ẋ_v] of the normalised second-order spools (Eq. 13)."""
    for i in range(3):
        b = i * NA
        dxs[i] = xs[3 + i]
        dxs[3 + i] = spool_acceleration(xs[i], xs[3 + i], saturate(u[i], prm[b + I_UMAX]), prm[b + I_WV],
                                        prm[b + I_ZV])


@njit(cache=True)
def actuator_torques(q, qd, p, prm, tau):
    """tau (3,) ← J_a (A1 P1 − A2 P2 − b ẏ − F_c tanh(ẏ/v_c)) [N·m] (Eq. 5, 8)."""
    for i in range(3):
        b = i * NA
        y, ja = position(q[i], prm, b)
        yd = ja * qd[i]
        f = force(p[2 * i], p[2 * i + 1], prm, b) - friction_force(yd, prm[b + I_BV], prm[b + I_FC], prm[b + I_VC])
        tau[i] = ja * f


def pack(supply, fluid, relief, actuators, valves, linkage) -> np.ndarray:
    """The flat parameter array of the kernels (layout in the module docstring).

    ``actuators`` is (rotary, rotary, cylinder) and ``valves`` the matching three valves;
    ``linkage`` is the cylinder's hinge. Static and dynamic valves must not be mixed.
    """
    prm = np.zeros(N_PARAMS)
    for i, (act, valve) in enumerate(zip(actuators, valves, strict=True)):
        b = i * NA
        prm[b + I_KIND] = 1.0 if i == 2 else 0.0
        prm[b + I_A1] = act.area_1
        prm[b + I_A2] = act.area_2
        prm[b + I_YMIN] = act.position_min
        prm[b + I_YMAX] = act.position_max
        prm[b + I_V01] = act.dead_volume_1
        prm[b + I_V02] = act.dead_volume_2
        prm[b + I_CIN] = act.internal_leakage
        prm[b + I_CEX1] = act.external_leakage_1
        prm[b + I_CEX2] = act.external_leakage_2
        prm[b + I_KQ] = valve.flow_gain
        prm[b + I_UMAX] = valve.max_command
        prm[b + I_PT] = valve.transition_pressure
        prm[b + I_WV] = valve.spool_natural_frequency
        prm[b + I_ZV] = valve.spool_damping
        prm[b + I_BV] = act.viscous_friction
        prm[b + I_FC] = act.coulomb_friction
        prm[b + I_VC] = act.coulomb_velocity
        if i == 2:
            prm[b + I_D0] = linkage.d0
            prm[b + I_D1] = linkage.d1
            prm[b + I_D2] = linkage.d2
    prm[G_PS] = supply.supply_pressure
    prm[G_PR] = supply.return_pressure
    prm[G_BETA] = fluid.bulk_modulus
    prm[G_PCAV] = fluid.cavitation_pressure
    prm[G_DCAV] = fluid.cavitation_band
    prm[G_PCRACK] = relief.cracking_pressure
    prm[G_DREL] = relief.smoothing_band
    prm[G_KREL] = relief.gain
    prm[G_SPOOL] = 1.0 if valves[0].is_dynamic else 0.0
    return prm
