"""Compiled pieces of the plant's classic RK4 step (the simulator's hot path).

:func:`rk4_steps` runs all the substeps of a control period in one numba call, the rigid-body
acceleration from :mod:`hydroarm.sim._rigid` (RNEA in numba, itself tested against ``pin.aba``)
and the actuators from :mod:`hydroarm.actuators.kernel`. It is tested against a plant that takes
``pin.aba`` at every stage (tests/sim/pinocchio_plant.py) and against ``solve_ivp``
(tests/sim/test_integration.py). State layout ``x = [q(3), q̇(3), p(6), x_spool(0 or 6)]``.

Per logged sample, :func:`sample_terms` gives the joint torque, the actuator forces and the true
load torque of Eq. 2 in one call, and :func:`state_within` the simulator's divergence check.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydroarm._layout import layout
from hydroarm.actuators.kernel import NA, actuator_positions, actuator_torques, force, pressure_rates, spool_rates
from hydroarm.sim._rigid import N_WS, forward_dynamics_ws, rnea

#: Entries of ``fric``, the plant's joint terms beside the actuators (built by :func:`pack_fric`).
FRIC = layout(
    ("B", 3),  # [N·m·s/rad] viscous joint friction per joint
    ("QMIN", 3),  # [rad] lower end stop per joint
    ("QMAX", 3),  # [rad] upper end stop per joint
    ("KSTOP", 1),  # [N·m/rad] stop stiffness (0: no stops)
    ("CSTOP", 1),  # [N·m·s/rad] stop damping
    ("DSTOP", 1),  # [rad] onset depth over which the stop blends in
)
# module-level ints, frozen by numba as compile-time constants (tests/test_layouts.py checks them)
F_B = FRIC["B"]
F_QMIN = FRIC["QMIN"]
F_QMAX = FRIC["QMAX"]
F_KSTOP = FRIC["KSTOP"]
F_CSTOP = FRIC["CSTOP"]
F_DSTOP = FRIC["DSTOP"]
N_FRIC = FRIC.size


def pack_fric(joint_friction, lower, upper, stiffness: float, damping: float, onset: float) -> np.ndarray:
    """The ``fric`` array of the kernels (:data:`FRIC`): viscous joint friction (3,)
    [N·m·s/rad], the end stops ``lower``, ``upper`` (3,) [rad], their stiffness [N·m/rad],
    damping [N·m·s/rad] and onset depth [rad] (:func:`_stop_torque`; stiffness 0: no stops)."""
    fric = np.zeros(N_FRIC)
    fric[FRIC.slice("B")] = joint_friction
    fric[FRIC.slice("QMIN")] = lower
    fric[FRIC.slice("QMAX")] = upper
    fric[F_KSTOP] = stiffness
    fric[F_CSTOP] = damping
    fric[F_DSTOP] = onset
    return fric


@njit(cache=True, inline="always")
def _stop_torque(depth, v, k, c, d0):
    """Torque of an end stop penetrated by ``depth`` > 0 [rad] at inward speed ``v`` [rad/s]:
    k d0 P(s) + c w(s) v with s = depth / d0, P(s) = s²/2 below s = 1 and s − 1/2 above, and
    w(s) = s² (3 − 2 s) below s = 1 and 1 above. Zero with zero slope at contact (C¹ in the
    state), a spring of stiffness k and a damper c once deeper than d0."""
    s = depth / d0
    if s < 1.0:
        return k * d0 * 0.5 * s * s + c * s * s * (3.0 - 2.0 * s) * v
    return k * (depth - 0.5 * d0) + c * v


@njit(cache=True, inline="always")
def _joint_torques(xs, prm, fric, qs, vs, tau):
    """qs, vs ← xs's q, q̇; tau ← actuator torque minus viscous joint friction and end-stop
    torque (the torque part of :func:`evaluate`)."""
    for i in range(3):
        qs[i] = xs[i]
        vs[i] = xs[3 + i]
    p = xs[6:12]
    actuator_torques(qs, vs, p, prm, tau)
    k_stop = fric[F_KSTOP]
    c_stop = fric[F_CSTOP]
    d_stop = fric[F_DSTOP]
    for i in range(3):
        tau[i] -= fric[F_B + i] * vs[i]
        if k_stop > 0.0:
            lo = fric[F_QMIN + i] - qs[i]
            hi = qs[i] - fric[F_QMAX + i]
            if lo > 0.0:  # mechanical end stop, pushing towards +q
                tau[i] += _stop_torque(lo, -vs[i], k_stop, c_stop, d_stop)
            elif hi > 0.0:
                tau[i] -= _stop_torque(hi, vs[i], k_stop, c_stop, d_stop)


@njit(cache=True)
def evaluate(xs, u, prm, fric, spool, qs, vs, tau, dh):
    """qs, vs ← xs's q, q̇; tau ← actuator torque minus viscous joint friction and end-stop torque;
    dh ← dp (and dxs). ``fric`` (layout :data:`FRIC`, :func:`pack_fric`): joint friction
    [N·m·s/rad], the stops [rad], stop stiffness [N·m/rad], damping [N·m·s/rad] and onset depth
    [rad] (:func:`_stop_torque`; stiffness 0: no stops)."""
    _joint_torques(xs, prm, fric, qs, vs, tau)
    p = xs[6:12]
    if spool:
        pressure_rates(qs, vs, p, xs[12:15], prm, dh[0:6])
        spool_rates(xs[12:18], u, prm, dh[6:12])
    else:
        pressure_rates(qs, vs, p, u, prm, dh[0:6])


@njit(cache=True)
def derivative(x, u, prm, fric, spool, body, dx, qs, vs, tau, dh, qdd, ws):
    """dx ← ẋ at x with the compiled rigid-body dynamics (hydroarm.sim._rigid)."""
    evaluate(x, u, prm, fric, spool, qs, vs, tau, dh)
    forward_dynamics_ws(body, qs, vs, tau, qdd, ws)
    for i in range(3):
        dx[i] = vs[i]
        dx[3 + i] = qdd[i]
    for j in range(6, x.size):
        dx[j] = dh[j - 6]


@njit(cache=True)
def rk4_steps(x, u, dt, n, prm, fric, spool, body):
    """x ← x after ``n`` classic RK4 steps of ``dt`` with u held, all in one compiled call."""
    m = x.size
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    xt = np.empty(m)
    qs = np.empty(3)
    vs = np.empty(3)
    tau = np.empty(3)
    qdd = np.empty(3)
    dh = np.empty(m - 6)
    ws = np.zeros(N_WS)
    h2 = 0.5 * dt
    h6 = dt / 6.0
    for _ in range(n):
        derivative(x, u, prm, fric, spool, body, k1, qs, vs, tau, dh, qdd, ws)
        for j in range(m):
            xt[j] = x[j] + h2 * k1[j]
        derivative(xt, u, prm, fric, spool, body, k2, qs, vs, tau, dh, qdd, ws)
        for j in range(m):
            xt[j] = x[j] + h2 * k2[j]
        derivative(xt, u, prm, fric, spool, body, k3, qs, vs, tau, dh, qdd, ws)
        for j in range(m):
            xt[j] = x[j] + dt * k3[j]
        derivative(xt, u, prm, fric, spool, body, k4, qs, vs, tau, dh, qdd, ws)
        for j in range(m):
            x[j] += h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@njit(cache=True)
def _terms_into(x, prm, fric, body, nominal, nominal_prm, out, qs, vs, tau, qdd, ws, y, ja, tau_nom):
    """:func:`sample_terms` on caller-owned scratch (qs … tau_nom, each (3,) but ``ws``)."""
    _joint_torques(x, prm, fric, qs, vs, tau)
    forward_dynamics_ws(body, qs, vs, tau, qdd, ws)
    actuator_positions(qs, nominal_prm, y, ja)
    rnea(nominal, qs, vs, qdd, True, tau_nom)
    for i in range(3):
        x3 = force(x[6 + 2 * i], x[7 + 2 * i], prm, i * NA)
        out[0, i] = tau[i]
        out[1, i] = x3
        out[2, i] = tau_nom[i] - ja[i] * force(x[6 + 2 * i], x[7 + 2 * i], nominal_prm, i * NA)


@njit(cache=True)
def sample_terms(x, prm, fric, spool, body, nominal, nominal_prm, out):
    """out (3, 3) ← rows: τ (actuator torque minus friction and end stops) [N·m], x3 = A1 P1 −
    A2 P2 [N·m or N], and the true load torque of Eq. 2, d = M̂ q̈ + Ĉ q̇ + Ĝ − Ĵ_a x̂3 [N·m]
    (q̈ from the plant ``body`` under τ; M̂, Ĉ, Ĝ from the ``nominal`` body, RNEA; Ĵ_a and
    x̂3 = Â1 P1 − Â2 P2 from the nominal actuators ``nominal_prm``, the pressures the plant's).
    None of them depends on the valve state, so ``spool`` does not matter."""
    _terms_into(x, prm, fric, body, nominal, nominal_prm, out, np.empty(3), np.empty(3), np.empty(3),
                np.empty(3), np.zeros(N_WS), np.empty(3), np.empty(3), np.empty(3))


@njit(cache=True)
def sample_terms_rows(states, prm, fric, body, nominal, nominal_prm, out):
    """``out[k]`` (3, 3) = :func:`sample_terms` of ``states[k]`` for every row, in one pass on one
    set of scratch arrays."""
    qs = np.empty(3)
    vs = np.empty(3)
    tau = np.empty(3)
    qdd = np.empty(3)
    ws = np.zeros(N_WS)
    y = np.empty(3)
    ja = np.empty(3)
    tau_nom = np.empty(3)
    for k in range(states.shape[0]):
        _terms_into(states[k], prm, fric, body, nominal, nominal_prm, out[k], qs, vs, tau, qdd, ws, y, ja, tau_nom)


@njit(cache=True)
def state_within(x, v_bound, p_bound):
    """True if every entry of x is finite, |q̇_i| <= v_bound[i] (3,) and |p| <= p_bound."""
    for j in range(x.size):
        if not math.isfinite(x[j]):
            return False
    for j in range(3):
        if abs(x[3 + j]) > v_bound[j]:
            return False
    for j in range(6, 12):
        if abs(x[j]) > p_bound:
            return False
    return True
