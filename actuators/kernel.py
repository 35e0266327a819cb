"""Compiled hot path: all three actuators' pressure derivatives in one numba call (Eq. 3–13).

The simulator's RK4 evaluates the actuators four times per step (800 000 times in the paper's
20 s run at 1e-4 s), so this module holds numba ``@njit(cache=True)`` copies of the equations of
:mod:`~hydroarm.actuators.base_actuator`, :mod:`~hydroarm.actuators.servo_valve`,
:mod:`~hydroarm.actuators.orifice`, :mod:`~hydroarm.actuators.fluid`,
:mod:`~hydroarm.actuators.relief_valve`, :mod:`~hydroarm.actuators.friction` and
:mod:`~hydroarm.actuators.linkage`, reading every parameter from one flat float64 array built by
:func:`pack` (or ``ArmActuators.packed_params``). All arrays are float64, C-contiguous; the
functions allocate nothing and write into ``out`` arrays the caller preallocates, so they can be
called from another ``@njit`` function (the simulator's RK4 step) or from Python.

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

Pressures are absolute; the hinge is valid for 0 < q3 < π. Positions past a stop clip the swept
volume at zero (the end stops themselves are the simulator's). Compiled with ``cache=True``: the
first import in a fresh checkout compiles for a few seconds, later ones load the cache.

Layout of ``prm``: actuator i (0, 1, 2) occupies ``prm[i*NA : (i+1)*NA]`` indexed by the ``I_*``
offsets below; the global block starts at ``G0 = 3*NA`` and is indexed by the ``G_*`` constants.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# --- per-actuator block (offsets inside prm[i*NA:(i+1)*NA]) -----------------------------------
I_KIND = 0  # 0 = rotary (y = q, J_a = 1), 1 = cylinder through the hinge (Eq. 3–4)
I_A1 = 1  # [m²] or [m³/rad]
I_A2 = 2  # [m²] or [m³/rad]
I_YMIN = 3  # [m] or [rad] stop where chamber 1 is at its dead volume
I_YMAX = 4  # [m] or [rad] stop where chamber 2 is at its dead volume
I_V01 = 5  # [m³]
I_V02 = 6  # [m³]
I_CIN = 7  # [m³/(s·Pa)]
I_CEX1 = 8  # [m³/(s·Pa)]
I_CEX2 = 9  # [m³/(s·Pa)]
I_KQ = 10  # [m³/(s·V·√Pa)]
I_UMAX = 11  # [V]
I_PT = 12  # [Pa] orifice laminar transition
I_WV = 13  # [rad/s] spool natural frequency (0 = static)
I_ZV = 14  # [-] spool damping
I_BV = 15  # [N·s/m] or [N·m·s/rad] viscous friction
I_FC = 16  # [N] or [N·m] Coulomb friction
I_VC = 17  # [m/s] or [rad/s] Coulomb tanh velocity scale
I_D0 = 18  # [m] hinge retracted length (cylinder only)
I_D1 = 19  # [m] hinge distance on the upper arm (cylinder only)
I_D2 = 20  # [m] hinge distance on the forearm (cylinder only)
NA = 21
# --- global block (offsets from G0) -----------------------------------------------------------
G0 = 3 * NA
G_PS = G0 + 0  # [Pa] supply pressure
G_PR = G0 + 1  # [Pa] return pressure
G_BETA = G0 + 2  # [Pa] bulk modulus
G_PCAV = G0 + 3  # [Pa] cavitation floor
G_DCAV = G0 + 4  # [Pa] cavitation band
G_PCRACK = G0 + 5  # [Pa] relief cracking pressure
G_DREL = G0 + 6  # [Pa] relief smoothing band
G_KREL = G0 + 7  # [m³/(s·Pa)] relief gain
G_SPOOL = G0 + 8  # 1.0 if the valves have spool dynamics, else 0.0
N_PARAMS = G0 + 9


@njit(cache=True, inline="always")
def _root(dp, pt):
    """Regularised signed sqrt (orifice.py): exact above p_t, C² quintic below (Eq. 11–12)."""
    a = abs(dp)
    if a >= pt:
        r = math.sqrt(a)
    else:
        s = a / pt
        s2 = s * s
        r = math.sqrt(pt) * s * (45.0 - 18.0 * s2 + 5.0 * s2 * s2) * 0.03125
    return r if dp >= 0.0 else -r


@njit(cache=True, inline="always")
def _relief(p, crack, band, gain):
    """Relief flow out of a chamber (relief_valve.py)."""
    x = p - crack
    if x <= 0.0:
        return 0.0
    if x < band:
        return gain * x * x / (2.0 * band)
    return gain * (x - 0.5 * band)


@njit(cache=True, inline="always")
def _rate(p, vol, q, beta, pcav, dcav):
    """β/V [max(q,0) + w(P) min(q,0)] (Eq. 9–10 with the cavitation floor, fluid.py)."""
    if q < 0.0:
        s = (p - pcav) / dcav
        if s < 1.0:
            if s >= 0.0:
                q = q * (s + s * s - s * s * s)
            else:
                q = q * s
    return beta / vol * q


@njit(cache=True, inline="always")
def _position(qi, prm, b):
    """(y, J_a) of actuator block b at joint angle qi (Eq. 3–4, 6)."""
    if prm[b + I_KIND] == 0.0:
        return qi, 1.0
    d1 = prm[b + I_D1]
    d2 = prm[b + I_D2]
    L = math.sqrt(d1 * d1 + d2 * d2 + 2.0 * d1 * d2 * math.cos(qi))  # Eq. 3, cos(π−q) = −cos q
    return L - prm[b + I_D0], -d1 * d2 * math.sin(qi) / L  # Eq. 4


@njit(cache=True)
def actuator_positions(q, prm, y, ja):
    """y (3,) ← actuator positions, ja (3,) ← J_a = dy/dq (Eq. 3–4, 6)."""
    for i in range(3):
        y[i], ja[i] = _position(q[i], prm, i * NA)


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
        y, ja = _position(q[i], prm, b)
        yd = ja * qd[i]
        a1 = prm[b + I_A1]
        a2 = prm[b + I_A2]
        s1 = y - prm[b + I_YMIN]
        s2 = prm[b + I_YMAX] - y
        v1 = prm[b + I_V01] + a1 * (s1 if s1 > 0.0 else 0.0)  # Eq. 9 volume
        v2 = prm[b + I_V02] + a2 * (s2 if s2 > 0.0 else 0.0)  # Eq. 10 volume
        p1 = p[2 * i]
        p2 = p[2 * i + 1]
        umax = prm[b + I_UMAX]
        x = x_v[i]
        if x > umax:
            x = umax
        elif x < -umax:
            x = -umax
        kx = prm[b + I_KQ] * x
        pt = prm[b + I_PT]
        if x >= 0.0:
            q1 = kx * _root(ps - p1, pt)  # Eq. 11
            q2 = kx * _root(p2 - pr, pt)  # Eq. 12
        else:
            q1 = kx * _root(p1 - pr, pt)  # Eq. 11
            q2 = kx * _root(ps - p2, pt)  # Eq. 12
        leak = prm[b + I_CIN] * (p1 - p2)
        n1 = q1 - a1 * yd - leak - prm[b + I_CEX1] * (p1 - pr) - _relief(p1, crack, drel, krel)
        n2 = -q2 + a2 * yd + leak - prm[b + I_CEX2] * (p2 - pr) - _relief(p2, crack, drel, krel)
        dp[2 * i] = _rate(p1, v1, n1, beta, pcav, dcav)  # Eq. 9
        dp[2 * i + 1] = _rate(p2, v2, n2, beta, pcav, dcav)  # Eq. 10


@njit(cache=True)
def spool_rates(xs, u, prm, dxs):
    """dxs (6,) ← d/dt [x_v, ẋ_v] of the normalised second-order spools (Eq. 13)."""
    for i in range(3):
        b = i * NA
        w = prm[b + I_WV]
        umax = prm[b + I_UMAX]
        ui = u[i]
        if ui > umax:
            ui = umax
        elif ui < -umax:
            ui = -umax
        dxs[i] = xs[3 + i]
        dxs[3 + i] = w * w * (ui - xs[i]) - 2.0 * prm[b + I_ZV] * w * xs[3 + i]


@njit(cache=True)
def actuator_torques(q, qd, p, prm, tau):
    """tau (3,) ← J_a (A1 P1 − A2 P2 − b ẏ − F_c tanh(ẏ/v_c)) [N·m] (Eq. 5, 8)."""
    for i in range(3):
        b = i * NA
        y, ja = _position(q[i], prm, b)
        yd = ja * qd[i]
        f = prm[b + I_A1] * p[2 * i] - prm[b + I_A2] * p[2 * i + 1]
        f -= prm[b + I_BV] * yd + prm[b + I_FC] * math.tanh(yd / prm[b + I_VC])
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
