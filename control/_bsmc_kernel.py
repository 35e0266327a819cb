"""Compiled hot path of the backstepping sliding mode controllers (private; Eq. 15–29).

One numba call evaluates the whole control law of :mod:`hydroarm.control.bsmc` for the three
joints with scalar arithmetic (small-array numpy costs more in call overhead than the maths at
this size). It reads the nominal actuator parameters from the flat array
``ArmActuators.packed_params`` (layout: :mod:`hydroarm.actuators.kernel`) and takes the actuator
terms (x3, F1, F2, J_a of Eq. 15–16) from that kernel's ``control_terms``, inlined here, the same
code ``ArmActuators.control_terms`` runs (``actuator_terms`` is that kernel's, re-exported).

``gains`` rows (each shape (3,), per joint): ``G_LAMBDA`` λ, ``G_PHI1`` φ1, ``G_K2`` K2,
``G_GAMMA`` Γ, ``G_ETA2`` η2, ``G_PHI2`` φ2. ``scal``: ``S_DT`` dt [s], ``S_CF`` the low-pass
coefficient 1 − exp(−2π f_c dt) of ẋ3d (1: raw difference), ``S_UMAX`` voltage limit [V],
``S_FLOOR`` Remark 2's pressure floor [Pa], ``S_CORRECTED`` 1.0 for the −J_a s1 cross term,
0.0 for the printed −s1. ``state`` rows: ``X_PREV`` x3d of the previous sample, ``X_DX3D`` the
filtered ẋ3d, ``X_UPS`` υ2, ``X_FIRST`` (row 3, entry 0) 1.0 right after a reset. ``out`` rows:
``O_U`` U [V], ``O_S1``, ``O_S2``, ``O_X3D``, ``O_SAT`` (1.0 if saturated), ``O_X3``, ``O_JA``,
``O_DX3D``.
"""

from __future__ import annotations

import math

from hydroarm.actuators import kernel as act
from hydroarm.actuators.kernel import actuator_terms as actuator_terms
from numba import njit

from hydroarm._layout import layout

#: Rows of ``gains`` (each row one value per joint).
GAINS = layout(("LAMBDA", 1), ("PHI1", 1), ("K2", 1), ("GAMMA", 1), ("ETA2", 1), ("PHI2", 1))
#: Entries of ``scal``.
SCAL = layout(("DT", 1), ("CF", 1), ("UMAX", 1), ("FLOOR", 1), ("CORRECTED", 1))
#: Rows of ``state``.
STATE = layout(("PREV", 1), ("DX3D", 1), ("UPS", 1), ("FIRST", 1))
#: Rows of ``out``.
OUT = layout(("U", 1), ("S1", 1), ("S2", 1), ("X3D", 1), ("SAT", 1), ("X3", 1), ("JA", 1), ("DX3D", 1))
G_LAMBDA, G_PHI1, G_K2 = GAINS["LAMBDA"], GAINS["PHI1"], GAINS["K2"]
G_GAMMA, G_ETA2, G_PHI2 = GAINS["GAMMA"], GAINS["ETA2"], GAINS["PHI2"]
N_GAINS = GAINS.size
S_DT, S_CF, S_UMAX, S_FLOOR, S_CORRECTED = SCAL["DT"], SCAL["CF"], SCAL["UMAX"], SCAL["FLOOR"], SCAL["CORRECTED"]
N_SCAL = SCAL.size
X_PREV, X_DX3D, X_UPS, X_FIRST = STATE["PREV"], STATE["DX3D"], STATE["UPS"], STATE["FIRST"]
N_STATE = STATE.size
O_U, O_S1, O_S2, O_X3D = OUT["U"], OUT["S1"], OUT["S2"], OUT["X3D"]
O_SAT, O_X3, O_JA, O_DX3D = OUT["SAT"], OUT["X3"], OUT["JA"], OUT["DX3D"]
N_OUT = OUT.size

OK, BAD_INPUT, BAD_OUTPUT = 0, 1, 2


@njit(cache=True, inline="always")
def _sat(s, phi):
    """sign(s) as printed (1 for s >= 0, −1 below) if phi == 0, else sat(s/phi)."""
    if phi <= 0.0:
        return 1.0 if s >= 0.0 else -1.0
    x = s / phi
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x


@njit(cache=True)
def joint_torques(q, p, prm, tau):
    """tau (3,) ← J_a (A1 P1 − A2 P2): the joint torque the controller infers from pressures."""
    for i in range(3):
        b = i * act.NA
        _, ja = act.position(q[i], prm, b)
        tau[i] = ja * act.force(p[2 * i], p[2 * i + 1], prm, b)


@njit(cache=True)
def model_terms(M, C, G, qd, M_sym, n):
    """M_sym ← M from its upper triangle (Pinocchio's CRBA fills only that), n ← C q̇ + G."""
    for i in range(3):
        for j in range(3):
            M_sym[i, j] = M[i, j] if i <= j else M[j, i]
        n[i] = G[i] + C[i, 0] * qd[0] + C[i, 1] * qd[1] + C[i, 2] * qd[2]


@njit(cache=True)
def finite(a):
    for x in a:
        if not math.isfinite(x):
            return False
    return True


@njit(cache=True)
def bsmc_step(q, qd, p, q_d, qd_d, qdd_d, M, C, G, K1, eta, d_ff, gains, scal, prm, state, out):
    """One sample of Eq. 17–29 for the three joints (module docstring); returns a status code.

    ``M`` is read from its upper triangle. ``K1`` [N·m·s/rad] and ``eta`` [N·m] are the outer
    gains to use this sample (fixed, FLS 1, or FLS 1 + FLS 2); ``d_ff`` [N·m] is subtracted from
    τ_d (feed-forward of the observed load torque; zeros for none).
    """
    if not (finite(q) and finite(qd) and finite(p) and finite(q_d) and finite(qd_d) and finite(qdd_d)):
        return BAD_INPUT
    dt = scal[S_DT]
    cf = scal[S_CF]
    umax = scal[S_UMAX]
    floor = scal[S_FLOOR]
    corrected = scal[S_CORRECTED] != 0.0
    first = state[X_FIRST, 0] != 0.0
    # Eq. 17–18: errors, sliding variable and reference states (tuples: no arrays to allocate)
    e = (q[0] - q_d[0], q[1] - q_d[1], q[2] - q_d[2])
    ed = (qd[0] - qd_d[0], qd[1] - qd_d[1], qd[2] - qd_d[2])
    lam = (gains[G_LAMBDA, 0], gains[G_LAMBDA, 1], gains[G_LAMBDA, 2])
    s1 = (ed[0] + lam[0] * e[0], ed[1] + lam[1] * e[1], ed[2] + lam[2] * e[2])
    x2s = (qd_d[0] - lam[0] * e[0], qd_d[1] - lam[1] * e[1], qd_d[2] - lam[2] * e[2])
    x2sd = (qdd_d[0] - lam[0] * ed[0], qdd_d[1] - lam[1] * ed[1], qdd_d[2] - lam[2] * ed[2])
    for i in range(3):
        # Eq. 21 (outer loop): τ_d = M ẋ2s + C x2s + G − K1 s1 − η sign(s1) − d_ff, x3d = τ_d / J_a
        acc = G[i] - K1[i] * s1[i] - eta[i] * _sat(s1[i], gains[G_PHI1, i]) - d_ff[i]
        for j in range(3):
            m = M[i, j] if i <= j else M[j, i]
            acc += m * x2sd[j] + C[i, j] * x2s[j]
        x3, f1, f2p, f2n, ja = act.control_terms(q[i], p[2 * i], p[2 * i + 1], prm, i * act.NA, floor)  # Eq. 15–16
        x3d = acc / ja
        # ẋ3d: backward difference of x3d, first-order low-pass (zero on the first sample)
        if first:
            dx3d = 0.0
            ups = 0.0
        else:
            raw = (x3d - state[X_PREV, i]) / dt
            dx3d = state[X_DX3D, i] + cf * (raw - state[X_DX3D, i])
            ups = state[X_UPS, i]
        # Eq. 24, 29 (inner loop)
        s2 = x3 - x3d
        cross = ja * s1[i] if corrected else s1[i]
        gam = gains[G_GAMMA, i]
        base = (dx3d - f1 * qd[i] - gains[G_K2, i] * s2 - cross
                - gains[G_ETA2, i] * _sat(s2, gains[G_PHI2, i]))
        ups_new = ups + dt * s2  # υ2 = ∫ s2 dt, rectangle rule with the current sample
        num = base - gam * ups_new
        u = num / (f2p if num >= 0.0 else f2n)  # F2 > 0, so sign(U) = sign(num) picks ξ's branch
        sat = 0.0
        if u > umax or u < -umax:
            sat = 1.0
            # anti-windup (conditional integration): integrating s2 moves U by −Γ dt s2 / F2.
            # If this sample's step pushes U past the limit it is at, integrate only up to the
            # υ2 that puts U on the limit (none of the step if U was past it already).
            if gam > 0.0 and ((u > umax and s2 < 0.0) or (u < -umax and s2 > 0.0)):
                lim = umax if u > 0.0 else -umax
                ups_lim = (base - lim * (f2p if lim > 0.0 else f2n)) / gam
                lo = ups if ups < ups_new else ups_new
                hi = ups_new if ups < ups_new else ups
                if lo <= ups_lim <= hi:
                    ups_new = ups_lim
                else:
                    ups_new = ups
            if u > umax:
                u = umax
            elif u < -umax:
                u = -umax
        if not math.isfinite(u):
            return BAD_OUTPUT
        state[X_PREV, i] = x3d
        state[X_DX3D, i] = dx3d
        state[X_UPS, i] = ups_new
        out[O_U, i] = u
        out[O_S1, i] = s1[i]
        out[O_S2, i] = s2
        out[O_X3D, i] = x3d
        out[O_SAT, i] = sat
        out[O_X3, i] = x3
        out[O_JA, i] = ja
        out[O_DX3D, i] = dx3d
    state[X_FIRST, 0] = 0.0
    return OK
