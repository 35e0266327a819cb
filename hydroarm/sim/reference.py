"""Reference trajectories q_d(t), q̇_d(t), q̈_d(t) for the paper's cases (Sec. 4, Sec. 5).

- ``joint-sine``: q_d = offset + A sin(2π t / period + phase) per joint (Sec. 4 Case 2:
  A = (60, 40, 60)°, offset = (0, 60, 90)°, period 10 s, phase −π/2; Sec. 5: period 5 s).
- ``joint-sawtooth``: the "tooth saw" of Sec. 4 Case 1, a triangle wave offset ± A of the given
  period whose corners are rounded by input shaping: the triangle is convolved with a moving
  average of width ``blend`` twice (a two-impulse-train shaper applied to the velocity), so q̇_d is
  continuous and q̈_d bounded. Computed on a grid of blend/200 and interpolated (q̇_d agrees with
  the finite difference of q_d to 2e-4 rad/s, tests/sim/test_reference.py).
- ``joint-step``: step targets at given times, each transition a quintic (minimum-jerk) of
  duration ``blend`` (Sec. 5 Case 3).
- ``task-ellipse`` / ``task-printed``: Sec. 4 Case 3, Px = cx + ax sin(ωt), Py = cy + ay cos(ωt)
  (ellipse) or ay sin(ωt) (as printed: a straight segment), Pz = cz + k (Px + Py), in the base frame;
  joint references by IK (warm-started Newton), velocities by J⁻¹ ṗ, accelerations by J⁻¹(p̈ − J̇ q̇).
"""

from __future__ import annotations

import numpy as np

from hydroarm.errors import ReachabilityError, ScenarioError

__all__ = ["evaluate_reference"]


def _sine(ref, t):
    A = np.radians(ref.amplitude_deg)
    off = np.radians(ref.offset_deg)
    w = 2 * np.pi / ref.period
    ph = np.asarray(ref.phase_rad)
    arg = w * t[:, None] + ph
    return off + A * np.sin(arg), A * w * np.cos(arg), -A * w**2 * np.sin(arg)


def _sawtooth(ref, t):
    # velocity of a triangle wave is a square wave of amplitude 4A/period; smoothing the square wave
    # by a moving average of width b gives trapezoidal velocity (continuous), and a second moving
    # average gives continuous acceleration. q is the trapezoid-rule integral of the shaped
    # velocity on a grid of b/200.
    A = np.radians(ref.amplitude_deg)
    off = np.radians(ref.offset_deg)
    T, b = ref.period, min(ref.blend, ref.period / 4)
    h = b / 200.0
    tg = np.arange(-2 * b, t[-1] + 2 * b + h, h)
    square = np.where(np.mod(tg, T) < T / 2, 1.0, -1.0)
    n = max(1, int(round(b / h)))
    kernel = np.ones(n) / n
    vel = np.convolve(np.convolve(square, kernel, mode="same"), kernel, mode="same")
    acc = np.gradient(vel, h)
    pos = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * h)])
    # start at the trough: shift so pos(0) = -1 (the triangle's minimum) scaled below
    pos = pos - np.interp(0.0, tg, pos)
    scale = 4.0 / T  # triangle from -1 to 1 in half a period has slope 4/T
    p = np.interp(t, tg, pos) * scale - 1.0
    v = np.interp(t, tg, vel) * scale
    a = np.interp(t, tg, acc) * scale
    return off + A * p[:, None], A * v[:, None], A * a[:, None]


def _step(ref, t):
    targets = np.radians(np.asarray(ref.step_targets_deg, float))
    times = np.asarray(ref.step_times, float)
    q = np.empty((len(t), 3))
    qd = np.zeros((len(t), 3))
    qdd = np.zeros((len(t), 3))
    q[:] = targets[0]
    for k in range(1, len(times)):
        s = np.clip((t - times[k]) / ref.blend, 0.0, 1.0)
        inside = (t >= times[k]) & (t <= times[k] + ref.blend)
        d = targets[k] - targets[k - 1]
        q += np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, d)
        sd = np.where(inside, (30 * s**2 - 60 * s**3 + 30 * s**4) / ref.blend, 0.0)
        sdd = np.where(inside, (60 * s - 180 * s**2 + 120 * s**3) / ref.blend**2, 0.0)
        qd += np.outer(sd, d)
        qdd += np.outer(sdd, d)
    return q, qd, qdd


def task_path(ref, t):
    """Task-space path p(t), ṗ(t), p̈(t) [m] in the base frame."""
    cx, cy, cz = ref.center
    ax, ay = ref.semi_axes
    w = 2 * np.pi / ref.period
    k = ref.z_slope
    sx, cxw = np.sin(w * t), np.cos(w * t)
    px, vx, axx = cx + ax * sx, ax * w * cxw, -ax * w**2 * sx
    if ref.type == "task-ellipse":
        py, vy, ayy = cy + ay * cxw, -ay * w * sx, -ay * w**2 * cxw
    else:  # printed: in phase, a straight segment
        py, vy, ayy = cy + ay * sx, ay * w * cxw, -ay * w**2 * sx
    p = np.column_stack([px, py, cz + k * (px + py)])
    v = np.column_stack([vx, vy, k * (vx + vy)])
    a = np.column_stack([axx, ayy, k * (axx + ayy)])
    return p, v, a


def _task(ref, t, arm, q_start):
    p, pv, pa = task_path(ref, t)
    q = np.empty_like(p)
    qd = np.empty_like(p)
    qdd = np.empty_like(p)
    try:
        qk = arm.ik(p[0], q0=q_start)
    except ReachabilityError as exc:
        raise ScenarioError(f"reference ({ref.type}): start point unreachable: {exc}") from None
    lo, hi = arm.lower_limits, arm.upper_limits
    h = 1e-6
    for i in range(len(t)):
        for _ in range(20):  # Newton, warm-started from the previous sample
            r = arm.ee_position(qk) - p[i]
            if np.linalg.norm(r) < 1e-12:
                break
            qk = qk - np.linalg.solve(arm.ee_jacobian(qk), r)
        if np.linalg.norm(arm.ee_position(qk) - p[i]) > 1e-9 or np.any(qk < lo) or np.any(qk > hi):
            try:
                qk = arm.ik(p[i], q0=qk)
            except ReachabilityError as exc:
                raise ScenarioError(f"reference ({ref.type}): point at t = {t[i]:.3f} [s] unreachable: {exc}") from None
        J = arm.ee_jacobian(qk)
        q[i] = qk
        qd[i] = np.linalg.solve(J, pv[i])
        Jdot_qd = (arm.ee_jacobian(qk + h * qd[i]) - arm.ee_jacobian(qk - h * qd[i])) @ qd[i] / (2 * h)
        qdd[i] = np.linalg.solve(J, pa[i] - Jdot_qd)
    return q, qd, qdd


def evaluate_reference(ref, t, arm=None, q_start=None):
    """q_d, q̇_d, q̈_d at times ``t`` (array), each of shape (len(t), 3), in rad, rad/s, rad/s²."""
    t = np.asarray(t, float)
    if ref.type == "joint-sine":
        return _sine(ref, t)
    if ref.type == "joint-sawtooth":
        return _sawtooth(ref, t)
    if ref.type == "joint-step":
        return _step(ref, t)
    if arm is None:
        raise ScenarioError(f"reference type {ref.type!r} needs the arm for IK")
    return _task(ref, t, arm, q_start)
