"""Compiled pieces of the environments: a batch of plants advanced one control period in one
call (the batch vector env), and the observation, reward terms and termination of one step.

Each row of ``X`` is one plant's state; row i is stepped by :func:`hydroarm.sim._rk4.rk4_steps`
with its own valve command ``U[i]``, actuator parameters ``PRM[i]``, friction and end stops
``FRIC[i]`` and rigid body ``BODY[i]`` (:func:`hydroarm.sim._rigid.pack_model`), exactly as
:meth:`hydroarm.sim.plant.Plant.step` would step it alone. Rows with ``active[i] == False`` are
left as they are. :func:`rk4_batch_parallel` spreads the rows over numba's threads.

:func:`finish_step` is the per-step work of :class:`hydroarm.gym.env.HydroarmEnv` after the plant
moved, in one call (tested against its definitions and ``SensorModel.measure``, tests/gym).
"""

from __future__ import annotations

import math

from numba import njit, prange

from hydroarm.sim._rk4 import rk4_steps

__all__ = ["begin_batch", "finish_batch", "finish_step", "outcome_batch", "rk4_batch", "rk4_batch_parallel"]


@njit(cache=True)
def rk4_batch(X, U, dt, n, PRM, FRIC, spool, BODY, active):
    """X[i] ← X[i] after ``n`` RK4 steps of ``dt`` with U[i] held, for every active row."""
    for i in range(X.shape[0]):
        if active[i]:
            rk4_steps(X[i], U[i], dt, n, PRM[i], FRIC[i], spool, BODY[i])


@njit(cache=True, parallel=True)
def rk4_batch_parallel(X, U, dt, n, PRM, FRIC, spool, BODY, active):
    """:func:`rk4_batch` with the rows spread over numba's threads (rows are independent)."""
    for i in prange(X.shape[0]):
        if active[i]:
            rk4_steps(X[i], U[i], dt, n, PRM[i], FRIC[i], spool, BODY[i])


@njit(cache=True)
def finish_step(x, k, a, a_prev, noisy, noise, std, meas, ref, e_scale, lo, hi, p_scale, v_bound, p_bound,
                prev_at, obs, terms):
    """After one period: the observation, the reward terms and the termination of one env.

    ``noisy``: the measurement is x + std ⊙ noise (``std`` = angle, velocity, pressure noise
    stds, ``noise`` the 12 standard normal draws of the sample, as SensorModel.measure lays them
    out); else it is ``meas`` (12) as given. ``ref`` is (n, 9) [q_d, q̇_d, q̈_d], row k is used.
    obs[0:21] ← measured q, q̇, p (× p_scale), reference; obs[prev_at:prev_at + 3] ← a (the
    command just applied, the next decision's previous one) when prev_at >= 0. terms ←
    [tracking (Track), valve travel, effort, saturation, termination].
    Returns 0 (running), 1 (diverged: not finite or past the bounds) or 2 (joint past its limit).
    """
    status = 0
    for j in range(x.size):
        if not math.isfinite(x[j]):
            status = 1
    for j in range(3, 6):
        if abs(x[j]) > v_bound[j - 3]:
            status = 1
    for j in range(6, 12):
        if abs(x[j]) > p_bound:
            status = 1
    if status == 0:
        for i in range(3):
            if x[i] < lo[i] or x[i] > hi[i]:
                status = 2
    if status == 1:
        for j in range(obs.size):
            obs[j] = 0.0
    else:
        if noisy:
            for i in range(3):
                obs[i] = x[i] + std[0] * noise[i]
                obs[3 + i] = x[3 + i] + std[1] * noise[3 + i]
            for j in range(6, 12):
                obs[j] = (x[j] + std[2] * noise[j]) * p_scale
        else:
            for j in range(6):
                obs[j] = meas[j]
            for j in range(6, 12):
                obs[j] = meas[j] * p_scale
        for j in range(9):
            obs[12 + j] = ref[k, j]
        if prev_at >= 0:
            for i in range(3):
                obs[prev_at + i] = a[i]
    e2 = 0.0
    travel = 0.0
    effort = 0.0
    sat = 0.0
    for i in range(3):
        e = (x[i] - ref[k, i]) * e_scale
        e2 += e * e
        d = a[i] - a_prev[i]
        travel += d * d
        effort += a[i] * a[i]
        if abs(a[i]) >= 1.0:
            sat += 1.0 / 3.0
    terms[0] = e2 if math.isfinite(e2) else 0.0
    terms[1] = travel
    terms[2] = effort
    terms[3] = sat
    terms[4] = 1.0 if status != 0 else 0.0
    return status


@njit(cache=True)
def begin_batch(actions, A, U, v_limit, active, K, next_tick):
    """A[i] ← actions[i] clipped to [−1, 1], U[i] ← A[i] · v_limit [V], K[i] += 1, for the
    active rows; returns how many of them reach their next payload change (K[i] >= next_tick[i])."""
    due = 0
    for i in range(A.shape[0]):
        if active[i]:
            for j in range(3):
                a = min(max(actions[i, j], -1.0), 1.0)
                A[i, j] = a
                U[i, j] = a * v_limit
            K[i] += 1
            if K[i] >= next_tick[i]:
                due += 1
    return due


@njit(cache=True)
def finish_batch(X, K, A, A_prev, noisy, NOISE, STD, MEAS, REF, e_scale, lo, hi, p_scale, V_BOUND, P_BOUND,
                 prev_at, OBS, TERMS, active, STATUS):
    """:func:`finish_step` for every active row (row i of each batch array is env i's; V_BOUND (n, 3)
    and P_BOUND (n,) are each env's divergence bounds)."""
    for i in range(X.shape[0]):
        if active[i]:
            STATUS[i] = finish_step(X[i], K[i], A[i], A_prev[i], noisy, NOISE[i], STD[i], MEAS[i], REF[i], e_scale,
                                    lo, hi, p_scale, V_BOUND[i], P_BOUND[i], prev_at, OBS[i], TERMS[i])


@njit(cache=True)
def outcome_batch(TERMS, w, STATUS, K, n_steps, A, A_prev, active, REW, TERM, TRUNC):
    """Rewards (−Σ w·terms, summed left to right as HydroarmEnv.end_step does), terminations,
    truncations; A_prev[i] ← A[i]. Inactive rows (just reset) get 0 and False."""
    for i in range(TERMS.shape[0]):
        if active[i]:
            r = 0.0
            for j in range(w.size):
                r += w[j] * TERMS[i, j]
            REW[i] = -r
            TERM[i] = STATUS[i] != 0
            TRUNC[i] = K[i] >= n_steps and STATUS[i] == 0
            for j in range(3):
                A_prev[i, j] = A[i, j]
        else:
            REW[i] = 0.0
            TERM[i] = False
            TRUNC[i] = False
