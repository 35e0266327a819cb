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

References for studies beyond the paper (docs/references.md), each per joint:

- ``joint-chirp``: q_d = offset + A sin(φ(t) + phase), the instantaneous frequency φ̇/2π sweeping
  from ``chirp_f0_hz`` to ``chirp_f1_hz`` over ``chirp_time`` (linearly, or exponentially:
  f = f0 (f1/f0)^(t/T)), then held at f1 with φ continuous. q̇_d = A cos(·) φ̇,
  q̈_d = A (cos(·) φ̈ − sin(·) φ̇²); φ̈ jumps to 0 at the end of the sweep (q̈_d stays bounded).
- ``joint-multisine``: q_d = offset + Σ_k A_k sin(2π f_k t + φ_k), each joint its own components;
  with no phases given, Schroeder's φ_k = −π k (k − 1)/K (a low crest factor).
- ``table``: a CSV of ``t, q1, q2, q3`` [rad] (or ``q1_deg, q2_deg, q3_deg``), or of ``t, x, y, z``
  [m] in the base frame (joints then by IK as for ``task-*``), through a cubic spline
  (``scipy.interpolate.CubicSpline``, C²): q̇_d and q̈_d are the spline's own derivatives.
- ``user``: a Python callable handed to ``simulate(…, reference=f)`` (:func:`evaluate_callable`).

:func:`check_within_limits` rejects a reference that leaves the joint limits: it tests every
sample it is given, i.e. the control grid the simulator evaluates the reference on (every
``dt_control``, the only instants the controller sees q_d). Between two samples a reference can
overshoot the limit by at most max|q̈_d| dt²/8 (1.3e-7 rad for 1 rad/s² at 1 kHz).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hydroarm.errors import ReachabilityError, ScenarioError

__all__ = ["check_within_limits", "evaluate_callable", "evaluate_reference", "read_table", "task_points"]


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


def _chirp(ref, t):
    A = np.radians(ref.amplitude_deg)
    off = np.radians(ref.offset_deg)
    f0, f1 = np.asarray(ref.chirp_f0_hz, float), np.asarray(ref.chirp_f1_hz, float)
    T = ref.chirp_time
    s = np.minimum(t, T)[:, None]  # time into the sweep
    after = np.maximum(t - T, 0.0)[:, None]  # time at f1 after the sweep
    sweeping = (t < T)[:, None]
    if ref.chirp_sweep == "linear":
        k = (f1 - f0) / T  # [Hz/s]
        f = f0 + k * s
        phi = 2 * np.pi * (f0 * s + 0.5 * k * s**2)
        dphi_s = 2 * np.pi * k
    else:  # exponential: f = f0 r^(s/T), r = f1/f0 (f0, f1 > 0); φ = 2π f0 T (r^(s/T) − 1) / ln r
        lr = np.log(f1 / f0)
        f = f0 * np.exp(lr * s / T)
        # expm1(x)/x → 1 as ln r → 0 (f0 = f1: a plain sine)
        x = lr * s / T
        ratio = np.where(np.abs(x) > 1e-12, np.expm1(x) / np.where(x == 0.0, 1.0, x), 1.0)
        phi = 2 * np.pi * f0 * s * ratio
        dphi_s = 2 * np.pi * f * lr / T
    phi = phi + 2 * np.pi * f1 * after
    w = 2 * np.pi * f  # φ̇ (f is f1 after the sweep)
    dw = np.where(sweeping, dphi_s, 0.0)  # φ̈
    arg = phi + np.asarray(ref.phase_rad)
    sn, cs = np.sin(arg), np.cos(arg)
    return off + A * sn, A * cs * w, A * (cs * dw - sn * w**2)


def schroeder_phases(n: int) -> np.ndarray:
    """Schroeder's phases φ_k = −π k (k − 1)/n, k = 1..n, for n equal-amplitude components."""
    k = np.arange(1, n + 1)
    return -np.pi * k * (k - 1) / n


def _multisine(ref, t):
    q = np.tile(np.radians(ref.offset_deg), (len(t), 1))
    qd = np.zeros((len(t), 3))
    qdd = np.zeros((len(t), 3))
    for j in range(3):
        f = np.asarray(ref.multisine_hz[j], float)
        a = np.radians(np.asarray(ref.multisine_deg[j], float))
        ph = np.asarray(ref.multisine_phase_rad[j], float) if ref.multisine_phase_rad else schroeder_phases(len(f))
        w = 2 * np.pi * f
        arg = w * t[:, None] + ph
        q[:, j] += np.sin(arg) @ a
        qd[:, j] = np.cos(arg) @ (a * w)
        qdd[:, j] = -np.sin(arg) @ (a * w**2)
    return q, qd, qdd


_TABLE_COLUMNS = {("q1", "q2", "q3"): ("joint", 1.0), ("q1_deg", "q2_deg", "q3_deg"): ("joint", math.pi / 180),
                  ("x", "y", "z"): ("task", 1.0)}


def read_table(path) -> tuple[str, np.ndarray, np.ndarray]:
    """A reference table: ``(kind, t, values)`` with kind ``"joint"`` (values q [rad]) or
    ``"task"`` (values p [m]). The CSV has a header line naming ``t`` and one of ``q1, q2, q3``
    [rad], ``q1_deg, q2_deg, q3_deg`` or ``x, y, z`` [m]; lines starting with ``#`` are comments;
    times strictly increase."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ScenarioError(f"reference.table_file: cannot read {str(path)!r}: {exc.strerror or exc}") from None
    rows = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise ScenarioError(f"reference.table_file {str(path)!r}: empty table")
    header = tuple(c.strip() for c in rows[0][1].split(","))
    names = header[1:]
    if header[:1] != ("t",) or names not in _TABLE_COLUMNS:
        raise ScenarioError(f"reference.table_file {str(path)!r}: header {','.join(header)!r} must be t,q1,q2,q3 "
                            f"[rad], t,q1_deg,q2_deg,q3_deg or t,x,y,z [m]")
    kind, scale = _TABLE_COLUMNS[names]
    data = []
    for n, ln in rows[1:]:
        cells = ln.split(",")
        try:
            vals = [float(c) for c in cells]
        except ValueError:
            raise ScenarioError(f"{path}:{n}: expected 4 numbers, got {ln.strip()!r}") from None
        if len(vals) != 4 or not all(map(math.isfinite, vals)):
            raise ScenarioError(f"{path}:{n}: expected 4 finite numbers, got {ln.strip()!r}")
        data.append(vals)
    if len(data) < 4:
        raise ScenarioError(f"reference.table_file {str(path)!r}: need at least 4 rows for a cubic spline, "
                            f"got {len(data)}")
    a = np.asarray(data)
    bad = np.nonzero(np.diff(a[:, 0]) <= 0.0)[0]
    if len(bad):
        raise ScenarioError(f"reference.table_file {str(path)!r}: times must increase, t = {a[bad[0] + 1, 0]:g} [s] "
                            f"follows t = {a[bad[0], 0]:g} [s]")
    return kind, a[:, 0], a[:, 1:] * scale


def _table_spline(ref, t):
    from scipy.interpolate import CubicSpline

    kind, tt, vals = read_table(ref.table_file)
    if len(t) and (t.min() < tt[0] - 1e-12 or t.max() > tt[-1] + 1e-12):
        raise ScenarioError(f"reference.table_file {ref.table_file!r} covers t = {tt[0]:g} .. {tt[-1]:g} [s], "
                            f"the run needs {t.min():g} .. {t.max():g} [s]")
    cs = CubicSpline(tt, vals, axis=0, bc_type=ref.table_spline)
    return kind, cs(t), cs(t, 1), cs(t, 2)


def task_points(ref, t):
    """The task-space path p, ṗ, p̈ [m] of a ``task-*`` reference or of a table of x, y, z; None
    for a joint-space reference."""
    if ref.type.startswith("task-"):
        return task_path(ref, t)
    if ref.type == "table":
        kind, p, pv, pa = _table_spline(ref, np.asarray(t, float))
        if kind == "task":
            return p, pv, pa
    return None


def _task(ref, t, arm, q_start, path=None):
    p, pv, pa = task_path(ref, t) if path is None else path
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
    if ref.type == "joint-chirp":
        return _chirp(ref, t)
    if ref.type == "joint-multisine":
        return _multisine(ref, t)
    if ref.type == "user":
        raise ScenarioError(f"reference.type = 'user' ({ref.source or 'a Python callable'}): the reference was "
                            f"Python code; pass it again as simulate(..., reference=f)")
    path = None
    if ref.type == "table":
        kind, q, qd, qdd = _table_spline(ref, t)
        if kind == "joint":
            return q, qd, qdd
        path = (q, qd, qdd)
    if arm is None:
        raise ScenarioError(f"reference type {ref.type!r} needs the arm for IK")
    return _task(ref, t, arm, q_start, path)


def evaluate_callable(f, t):
    """Sample a user reference ``f(t) -> (q_d, q̇_d, q̈_d)`` (t a float [s], each return value
    three numbers in rad, rad/s, rad/s²) at the times ``t``; arrays of shape (len(t), 3)."""
    out = np.empty((3, len(t), 3))
    name = callable_name(f)
    for i, ti in enumerate(np.asarray(t, float)):
        try:
            val = np.asarray(f(float(ti)), dtype=float)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"reference {name} at t = {ti:g} [s]: {exc}") from None
        if val.shape != (3, 3):
            raise ScenarioError(f"reference {name} at t = {ti:g} [s]: expected (q_d, qd_d, qdd_d), three values "
                                f"each, got an array of shape {val.shape}")
        if not np.isfinite(val).all():
            raise ScenarioError(f"reference {name} at t = {ti:g} [s]: not finite: {val.tolist()}")
        out[:, i] = val
    return out[0], out[1], out[2]


def callable_name(f) -> str:
    """``module.qualname`` of a callable, as recorded in a saved scenario."""
    mod = getattr(f, "__module__", None) or "?"
    name = getattr(f, "__qualname__", None) or type(f).__qualname__
    return f"{mod}.{name}"


def _excess(q, lo, hi):
    """Signed distance past the limits per sample and joint: > 0 above hi, < 0 below lo, 0 inside."""
    return np.where(q > hi, q - hi, np.where(q < lo, q - lo, 0.0))


def check_within_limits(q, t, lower, upper, what: str = "reference", tol: float = 1e-9) -> None:
    """Raise :class:`ScenarioError` if any sample of ``q`` (shape (len(t), 3) [rad]) is outside
    ``[lower, upper]`` by more than ``tol`` [rad]. The message names the joint, the first time it
    is outside, and its largest excursion past the limit (and when)."""
    q = np.atleast_2d(np.asarray(q, float))
    t = np.atleast_1d(np.asarray(t, float))
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    ex = _excess(q, lo, hi)
    out = np.abs(ex) > tol
    if not out.any():
        return
    j = int(np.argmax(out.any(axis=0) * np.abs(ex).max(axis=0)))  # the joint furthest out
    first = int(np.argmax(out[:, j]))
    worst = int(np.argmax(np.abs(ex[:, j])))
    side = "above the upper" if ex[worst, j] > 0 else "below the lower"
    limit = hi[j] if ex[worst, j] > 0 else lo[j]
    d = abs(ex[worst, j])
    by = f"{np.degrees(d):.3g} [deg] ({d:.3g} [rad]) {side} limit {np.degrees(limit):.4g} [deg]"
    limits = f"[{np.degrees(lo[j]):.4g}, {np.degrees(hi[j]):.4g}] [deg]"
    if len(t) == 1:
        raise ScenarioError(f"{what}: joint {j + 1} at {q[0, j]:.4g} [rad] ({np.degrees(q[0, j]):.4g} [deg]) is {by} "
                            f"(limits {limits})")
    raise ScenarioError(f"{what}: joint {j + 1} is outside its limits {limits} from t = {t[first]:.4g} [s]; furthest "
                        f"out at t = {t[worst]:.4g} [s], q{j + 1} = {np.degrees(q[worst, j]):.4g} [deg]: {by}")
