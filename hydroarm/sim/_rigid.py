"""Compiled rigid-body dynamics of a 3-joint revolute serial chain, for the RK4 hot path.

Pinocchio is the reference (``pin.aba``); this is the same physics, Featherstone's recursive
Newton–Euler algorithm (RNEA) in body frames with Pinocchio's conventions (motion = (linear,
angular), joint i placed by ``model.jointPlacements[i]`` then rotated about its axis by q_i,
gravity entering as the base acceleration −g), written with numba so the whole RK4 step runs in
one compiled call instead of 4 × (Python → ``pin.aba``). Forward dynamics solves
M q̈ = τ − (C q̇ + G) with C q̇ + G from one RNEA and M column by column from the RNEA's
acceleration terms alone (q̇ = 0, no gravity, unit q̈, the rotations reused).
It is tested against ``pin.aba``, ``pin.crba`` and ``pin.rnea`` at random states and payloads
(tests/sim/test_rigid.py). :func:`pack_model` reads a Pinocchio model into the flat array.

Layout of ``body`` (float64): joint i (0, 1, 2) at ``i*NB``: R of its placement (9, row-major),
translation p (3), unit axis (3), mass (1), centre of mass (3), inertia about the COM
(xx, xy, xz, yy, yz, zz); then gravity (3) at ``3*NB`` (declared once as :data:`JOINT` and
:data:`TAIL`, the scratch memory as :data:`WORKSPACE`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydroarm._layout import layout

#: One joint's block of ``body``.
JOINT = layout(("R", 9), ("P", 3), ("AXIS", 3), ("MASS", 1), ("COM", 3), ("INERTIA", 6))
NB = JOINT.size
B_R, B_P, B_AXIS, B_MASS = JOINT["R"], JOINT["P"], JOINT["AXIS"], JOINT["MASS"]
B_COM, B_INERTIA = JOINT["COM"], JOINT["INERTIA"]
#: After the three joints' blocks: gravity.
TAIL = layout(("GRAVITY", 3), base=3 * NB)
G_GRAVITY = TAIL["GRAVITY"]
N_BODY = TAIL.end
#: Scratch memory of :func:`forward_dynamics_ws`: rotations, spatial forces, M, C q̇ + G, one
#: column of M and zeros.
WORKSPACE = layout(("RS", 27), ("F", 18), ("M", 9), ("NLE", 3), ("COL", 3), ("ZERO", 3))
WS_RS, WS_F, WS_M, WS_NLE = WORKSPACE["RS"], WORKSPACE["F"], WORKSPACE["M"], WORKSPACE["NLE"]
WS_COL, WS_ZERO = WORKSPACE["COL"], WORKSPACE["ZERO"]
N_WS = WORKSPACE.size


def pack_model(model) -> np.ndarray:
    """The ``body`` array of a Pinocchio model with 3 revolute joints in a serial chain."""
    if model.nq != 3 or model.nv != 3 or list(model.parents)[1:] != [0, 1, 2]:
        raise ValueError(f"compiled dynamics need a 3-joint serial chain, got parents {list(model.parents)}")
    out = np.zeros(N_BODY)
    for i in range(3):
        j = model.joints[i + 1]
        kind = j.shortname()
        if kind in ("JointModelRX", "JointModelRY", "JointModelRZ"):
            axis = np.zeros(3)
            axis["XYZ".index(kind[-1])] = 1.0
        elif kind == "JointModelRevoluteUnaligned":
            axis = np.asarray(j.extract().axis, float)
        else:
            raise ValueError(f"compiled dynamics support revolute joints only, joint {i + 1} is {kind}")
        pl = model.jointPlacements[i + 1]
        inert = model.inertias[i + 1]
        inertia = inert.inertia
        b = i * NB
        out[b + B_R:b + B_R + 9] = pl.rotation.reshape(-1)
        out[b + B_P:b + B_P + 3] = pl.translation
        out[b + B_AXIS:b + B_AXIS + 3] = axis / np.linalg.norm(axis)
        out[b + B_MASS] = inert.mass
        out[b + B_COM:b + B_COM + 3] = inert.lever
        out[b + B_INERTIA:b + B_INERTIA + 6] = [inertia[0, 0], inertia[0, 1], inertia[0, 2], inertia[1, 1],
                                                          inertia[1, 2], inertia[2, 2]]
    out[G_GRAVITY:G_GRAVITY + 3] = model.gravity.linear
    return out


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def _motion_to_child(R, p0, p1, p2, w0, w1, w2, l0, l1, l2):
    """A parent's spatial motion (angular w, linear l at its origin) moved to the child joint's
    origin p and expressed in the child frame: (Rᵀ w, Rᵀ (l + w × p))."""
    x0, x1, x2 = _cross(w0, w1, w2, p0, p1, p2)
    u0, u1, u2 = l0 + x0, l1 + x1, l2 + x2
    return (R[0, 0] * w0 + R[1, 0] * w1 + R[2, 0] * w2,
            R[0, 1] * w0 + R[1, 1] * w1 + R[2, 1] * w2,
            R[0, 2] * w0 + R[1, 2] * w1 + R[2, 2] * w2,
            R[0, 0] * u0 + R[1, 0] * u1 + R[2, 0] * u2,
            R[0, 1] * u0 + R[1, 1] * u1 + R[2, 1] * u2,
            R[0, 2] * u0 + R[1, 2] * u1 + R[2, 2] * u2)


@njit(cache=True, inline="always")
def _inertia_times(body, b, l0, l1, l2, w0, w1, w2):
    """Body block b's spatial inertia times the motion (linear l, angular w) in its frame:
    (m (l − c × w), I_c w + c × m (l − c × w))."""
    m = body[b + B_MASS]
    cx, cy, cz = body[b + B_COM], body[b + B_COM + 1], body[b + B_COM + 2]
    n = b + B_INERTIA
    Ixx, Ixy, Ixz, Iyy, Iyz, Izz = body[n], body[n + 1], body[n + 2], body[n + 3], body[n + 4], body[n + 5]
    k0, k1, k2 = _cross(cx, cy, cz, w0, w1, w2)
    fa0, fa1, fa2 = m * (l0 - k0), m * (l1 - k1), m * (l2 - k2)
    k0, k1, k2 = _cross(cx, cy, cz, fa0, fa1, fa2)
    return (fa0, fa1, fa2,
            Ixx * w0 + Ixy * w1 + Ixz * w2 + k0,
            Ixy * w0 + Iyy * w1 + Iyz * w2 + k1,
            Ixz * w0 + Iyz * w1 + Izz * w2 + k2)


@njit(cache=True, inline="always")
def _force_to_parent(body, i, Rs, f):
    """f[i − 1] += body i's spatial force f[i] expressed in its parent's frame (backward pass)."""
    b = i * NB
    R = Rs[i]
    p0, p1, p2 = body[b + B_P], body[b + B_P + 1], body[b + B_P + 2]
    r0 = R[0, 0] * f[i, 0] + R[0, 1] * f[i, 1] + R[0, 2] * f[i, 2]
    r1 = R[1, 0] * f[i, 0] + R[1, 1] * f[i, 1] + R[1, 2] * f[i, 2]
    r2 = R[2, 0] * f[i, 0] + R[2, 1] * f[i, 1] + R[2, 2] * f[i, 2]
    n0 = R[0, 0] * f[i, 3] + R[0, 1] * f[i, 4] + R[0, 2] * f[i, 5]
    n1 = R[1, 0] * f[i, 3] + R[1, 1] * f[i, 4] + R[1, 2] * f[i, 5]
    n2 = R[2, 0] * f[i, 3] + R[2, 1] * f[i, 4] + R[2, 2] * f[i, 5]
    k0, k1, k2 = _cross(p0, p1, p2, r0, r1, r2)
    f[i - 1, 0] += r0
    f[i - 1, 1] += r1
    f[i - 1, 2] += r2
    f[i - 1, 3] += n0 + k0
    f[i - 1, 4] += n1 + k1
    f[i - 1, 5] += n2 + k2


@njit(cache=True, inline="always")
def _backward(body, Rs, f, out):
    """out[i] ← the joint-axis component of body i's force, for i = 2, 1, 0, each body's force
    passed on to its parent (the RNEA's backward pass)."""
    for i in range(2, -1, -1):
        b = i * NB
        out[i] = body[b + B_AXIS] * f[i, 3] + body[b + B_AXIS + 1] * f[i, 4] + body[b + B_AXIS + 2] * f[i, 5]
        if i > 0:
            _force_to_parent(body, i, Rs, f)


@njit(cache=True)
def rnea(body, q, v, a, gravity, tau):
    """tau (3,) ← M(q) a + C(q, v) v + [G(q) if gravity] (Pinocchio's RNEA, in body frames)."""
    _rnea(body, q, v, a, gravity, tau, np.empty((3, 3, 3)), np.empty((3, 6)))


@njit(cache=True)
def _rnea(body, q, v, a, gravity, tau, Rs, f):
    """:func:`rnea` with its workspace passed in: Rs (3, 3, 3) rotations, f (3, 6) forces."""
    g = G_GRAVITY
    w0 = w1 = w2 = 0.0  # parent angular velocity
    l0 = l1 = l2 = 0.0  # parent linear velocity
    dw0 = dw1 = dw2 = 0.0
    if gravity:
        dl0, dl1, dl2 = -body[g], -body[g + 1], -body[g + 2]
    else:
        dl0 = dl1 = dl2 = 0.0
    for i in range(3):
        b = i * NB
        ax0, ax1, ax2 = body[b + B_AXIS], body[b + B_AXIS + 1], body[b + B_AXIS + 2]
        # rotation about the axis by q_i (Rodrigues), then R = R_place · R_joint
        c, s = math.cos(q[i]), math.sin(q[i])
        t = 1.0 - c
        J00 = c + t * ax0 * ax0
        J01 = t * ax0 * ax1 - s * ax2
        J02 = t * ax0 * ax2 + s * ax1
        J10 = t * ax0 * ax1 + s * ax2
        J11 = c + t * ax1 * ax1
        J12 = t * ax1 * ax2 - s * ax0
        J20 = t * ax0 * ax2 - s * ax1
        J21 = t * ax1 * ax2 + s * ax0
        J22 = c + t * ax2 * ax2
        for r in range(3):
            P0, P1, P2 = body[b + B_R + 3 * r], body[b + B_R + 3 * r + 1], body[b + B_R + 3 * r + 2]
            Rs[i, r, 0] = P0 * J00 + P1 * J10 + P2 * J20
            Rs[i, r, 1] = P0 * J01 + P1 * J11 + P2 * J21
            Rs[i, r, 2] = P0 * J02 + P1 * J12 + P2 * J22
        R = Rs[i]
        p0, p1, p2 = body[b + B_P], body[b + B_P + 1], body[b + B_P + 2]
        # parent velocity and acceleration moved to this joint's origin, in the child frame
        nw0, nw1, nw2, nl0, nl1, nl2 = _motion_to_child(R, p0, p1, p2, w0, w1, w2, l0, l1, l2)
        ndw0, ndw1, ndw2, ndl0, ndl1, ndl2 = _motion_to_child(R, p0, p1, p2, dw0, dw1, dw2, dl0, dl1, dl2)
        qd, qdd = v[i], a[i]
        sw0, sw1, sw2 = ax0 * qd, ax1 * qd, ax2 * qd  # S q̇ (angular)
        w0, w1, w2 = nw0 + sw0, nw1 + sw1, nw2 + sw2
        l0, l1, l2 = nl0, nl1, nl2
        # a = X a_parent + S q̈ + v × (S q̇)
        c0, c1, c2 = _cross(w0, w1, w2, sw0, sw1, sw2)
        dw0, dw1, dw2 = ndw0 + ax0 * qdd + c0, ndw1 + ax1 * qdd + c1, ndw2 + ax2 * qdd + c2
        c0, c1, c2 = _cross(l0, l1, l2, sw0, sw1, sw2)
        dl0, dl1, dl2 = ndl0 + c0, ndl1 + c1, ndl2 + c2
        # f = I a + v ×* (I v)
        fa0, fa1, fa2, fb0, fb1, fb2 = _inertia_times(body, b, dl0, dl1, dl2, dw0, dw1, dw2)
        ha0, ha1, ha2, hb0, hb1, hb2 = _inertia_times(body, b, l0, l1, l2, w0, w1, w2)
        k0, k1, k2 = _cross(w0, w1, w2, ha0, ha1, ha2)
        f[i, 0], f[i, 1], f[i, 2] = fa0 + k0, fa1 + k1, fa2 + k2
        k0, k1, k2 = _cross(w0, w1, w2, hb0, hb1, hb2)
        j0, j1, j2 = _cross(l0, l1, l2, ha0, ha1, ha2)
        f[i, 3], f[i, 4], f[i, 5] = fb0 + k0 + j0, fb1 + k1 + j1, fb2 + k2 + j2
    _backward(body, Rs, f, tau)


def workspace() -> np.ndarray:
    """Scratch memory for :func:`forward_dynamics_ws` (allocate once, reuse)."""
    return np.zeros(N_WS)


@njit(cache=True)
def _mass_column(body, j, Rs, col, f):
    """col ← column j of M(q): the RNEA of q̇ = 0, no gravity, q̈ = e_j, on the rotations Rs
    of a previous :func:`_rnea` at the same q. Bodies before j do not move, and nothing
    depends on velocity, so only the acceleration and inertia-force terms are left."""
    dw0 = dw1 = dw2 = 0.0
    dl0 = dl1 = dl2 = 0.0
    for i in range(3):
        if i < j:
            for k in range(6):
                f[i, k] = 0.0
            continue
        b = i * NB
        ax0, ax1, ax2 = body[b + B_AXIS], body[b + B_AXIS + 1], body[b + B_AXIS + 2]
        if i > j:
            p0, p1, p2 = body[b + B_P], body[b + B_P + 1], body[b + B_P + 2]
            dw0, dw1, dw2, dl0, dl1, dl2 = _motion_to_child(Rs[i], p0, p1, p2, dw0, dw1, dw2, dl0, dl1, dl2)
        else:  # i == j: the unit acceleration of this joint
            dw0, dw1, dw2 = ax0, ax1, ax2
        f[i, 0], f[i, 1], f[i, 2], f[i, 3], f[i, 4], f[i, 5] = _inertia_times(body, b, dl0, dl1, dl2,
                                                                              dw0, dw1, dw2)
    _backward(body, Rs, f, col)


@njit(cache=True)
def forward_dynamics(body, q, v, tau, qdd):
    """qdd (3,) ← M⁻¹ (τ − C q̇ − G): RNEA for C q̇ + G, :func:`_mass_column` for M."""
    forward_dynamics_ws(body, q, v, tau, qdd, np.zeros(N_WS))


@njit(cache=True, inline="always")
def _mass_matrix(body, Rs, col, f, M):
    """M (3, 3) column by column (:func:`_mass_column`) at the rotations ``Rs`` an RNEA pass left."""
    for j in range(3):
        _mass_column(body, j, Rs, col, f)
        for r in range(3):
            M[r, j] = col[r]


@njit(cache=True)
def forward_dynamics_ws(body, q, v, tau, qdd, ws):
    """:func:`forward_dynamics` with its scratch memory ``ws`` (:func:`workspace`) passed in."""
    Rs = ws[WS_RS:WS_RS + 27].reshape((3, 3, 3))
    f = ws[WS_F:WS_F + 18].reshape((3, 6))
    M = ws[WS_M:WS_M + 9].reshape((3, 3))
    nle = ws[WS_NLE:WS_NLE + 3]
    col = ws[WS_COL:WS_COL + 3]
    zero = ws[WS_ZERO:WS_ZERO + 3]
    zero[:] = 0.0
    _rnea(body, q, v, zero, True, nle, Rs, f)  # also leaves the rotations of q in Rs
    _mass_matrix(body, Rs, col, f, M)
    b0, b1, b2 = tau[0] - nle[0], tau[1] - nle[1], tau[2] - nle[2]
    # symmetric positive definite 3×3: Cholesky
    a00 = M[0, 0]
    a10, a11 = 0.5 * (M[1, 0] + M[0, 1]), M[1, 1]
    a20, a21, a22 = 0.5 * (M[2, 0] + M[0, 2]), 0.5 * (M[2, 1] + M[1, 2]), M[2, 2]
    L00 = math.sqrt(a00)
    L10 = a10 / L00
    L20 = a20 / L00
    L11 = math.sqrt(a11 - L10 * L10)
    L21 = (a21 - L20 * L10) / L11
    L22 = math.sqrt(a22 - L20 * L20 - L21 * L21)
    y0 = b0 / L00
    y1 = (b1 - L10 * y0) / L11
    y2 = (b2 - L20 * y0 - L21 * y1) / L22
    qdd[2] = y2 / L22
    qdd[1] = (y1 - L21 * qdd[2]) / L11
    qdd[0] = (y0 - L10 * qdd[1] - L20 * qdd[2]) / L00


@njit(cache=True)
def mass_coriolis_gravity(body, q, v, M, C, G, ws):
    """M (3, 3), C (3, 3) and G (3,) of the chain at (q, q̇ = ``v``), the terms of Eq. 1 a
    controller's law uses, with ``ws`` (:func:`workspace`) as scratch memory.

    G is the RNEA at rest without acceleration; M is built column by column as in
    :func:`forward_dynamics_ws` (full, symmetric). C is the Christoffel form (Ṁ − 2C skew, the
    matrix ``pin.computeCoriolisMatrix`` gives): with the RNEA's velocity terms
    Q(w) = C(q, w) w = Γ(w, w), a quadratic form whose symmetric bilinear form Γ(a, b)_i =
    Σ_jk Γ_ijk a_j b_k holds the Christoffel symbols, column j of C(q, v) is Γ(e_j, v) =
    (Q(v + e_j) − Q(v − e_j)) / 4 (polarisation; e_j a unit velocity of joint j [rad/s])."""
    Rs = ws[WS_RS:WS_RS + 27].reshape((3, 3, 3))
    f = ws[WS_F:WS_F + 18].reshape((3, 6))
    col = ws[WS_COL:WS_COL + 3]
    zero = ws[WS_ZERO:WS_ZERO + 3]
    w = ws[WS_NLE:WS_NLE + 3]
    zero[:] = 0.0
    _rnea(body, q, zero, zero, True, G, Rs, f)  # also leaves the rotations of q in Rs
    _mass_matrix(body, Rs, col, f, M)
    for j in range(3):
        for r in range(3):
            w[r] = v[r]
        w[j] = v[j] + 1.0
        _rnea(body, q, w, zero, False, col, Rs, f)
        for r in range(3):
            C[r, j] = col[r]
        w[j] = v[j] - 1.0
        _rnea(body, q, w, zero, False, col, Rs, f)
        for r in range(3):
            C[r, j] = 0.25 * (C[r, j] - col[r])
