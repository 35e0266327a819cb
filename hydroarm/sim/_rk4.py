"""Compiled pieces of the plant's classic RK4 step (the simulator's hot path).

The rigid-body acceleration comes from Pinocchio's ABA (``pin.aba``), which numba cannot call,
so one RK4 step is 4 × (``pin.aba`` + one call of :func:`advance`). :func:`advance` takes the
stage's acceleration, accumulates the RK4 slope, forms the next stage state and evaluates, in
the same call, the actuator torques and the hydraulic derivatives there
(:mod:`hydroarm.actuators.kernel`). State layout ``x = [q(3), q̇(3), p(6), x_spool(0 or 6)]``.
"""

from __future__ import annotations

from numba import njit

from hydroarm.actuators.kernel import actuator_torques, pressure_rates, spool_rates


@njit(cache=True)
def evaluate(xs, u, prm, fric, spool, qs, vs, tau, dh):
    """qs, vs ← xs's q, q̇; tau ← actuator torque minus viscous joint friction and end-stop torque;
    dh ← dp (and dxs). ``fric`` = [b (3), q_min (3), q_max (3), k_stop, c_stop] (see Plant)."""
    for i in range(3):
        qs[i] = xs[i]
        vs[i] = xs[3 + i]
    p = xs[6:12]
    actuator_torques(qs, vs, p, prm, tau)
    k_stop = fric[9]
    c_stop = fric[10]
    for i in range(3):
        tau[i] -= fric[i] * vs[i]
        lo = qs[i] - fric[3 + i]
        hi = qs[i] - fric[6 + i]
        if lo < 0.0:  # mechanical end stop: stiff spring, damper only while pressing in
            tau[i] -= k_stop * lo + (c_stop * vs[i] if vs[i] < 0.0 else 0.0)
        elif hi > 0.0:
            tau[i] -= k_stop * hi + (c_stop * vs[i] if vs[i] > 0.0 else 0.0)
    if spool:
        pressure_rates(qs, vs, p, xs[12:15], prm, dh[0:6])
        spool_rates(xs[12:18], u, prm, dh[6:12])
    else:
        pressure_rates(qs, vs, p, u, prm, dh[0:6])


@njit(cache=True)
def begin(x0, xs, u, prm, fric, spool, qs, vs, tau, dh):
    """Start a step at x0: xs ← x0 and evaluate there."""
    for j in range(x0.size):
        xs[j] = x0[j]
    evaluate(xs, u, prm, fric, spool, qs, vs, tau, dh)


@njit(cache=True)
def advance(s, x0, xs, a, dh, acc, k, dt, u, prm, fric, spool, qs, vs, tau):
    """Finish RK4 stage ``s`` (0..3) given its acceleration ``a``; after stage 3, x0 ← x(t + dt)
    and the next step's first stage is evaluated (valid while u is unchanged)."""
    n = x0.size
    for j in range(3):
        k[j] = xs[3 + j]
        k[3 + j] = a[j]
    for j in range(6, n):
        k[j] = dh[j - 6]
    w = 1.0 if (s == 0 or s == 3) else 2.0
    if s == 0:
        for j in range(n):
            acc[j] = k[j]
    else:
        for j in range(n):
            acc[j] += w * k[j]
    if s < 3:
        c = 0.5 * dt if s < 2 else dt
        for j in range(n):
            xs[j] = x0[j] + c * k[j]
    else:
        h6 = dt / 6.0
        for j in range(n):
            x0[j] += h6 * acc[j]
            xs[j] = x0[j]
    evaluate(xs, u, prm, fric, spool, qs, vs, tau, dh)
