"""The reference a rig run follows: the scenario's trajectory on the loop's grid, after an
optional approach from wherever the arm is.

On the bench the arm starts at its mechanical limits (the encoders are zeroed there, Sec. 5), far
from q_d(0). :func:`reference_table` prepends an **approach** of ``approach_s`` seconds: a quintic
per joint from the measured start (at rest) to the trajectory's q_d(0), q̇_d(0), q̈_d(0), so
position, velocity and acceleration are continuous where the scenario's trajectory takes over.
The scenario's time runs from 0 at the end of the approach.
"""

from __future__ import annotations

import numpy as np

from hydroarm.errors import ParameterError
from hydroarm.sim.reference import evaluate_reference

__all__ = ["quintic_approach", "reference_table"]


def quintic_approach(q0, q1, v1, a1, T: float, t: np.ndarray):
    """Quintic from (q0, 0, 0) at t = 0 to (q1, v1, a1) at t = T, per joint; returns (q, q̇, q̈)
    at times ``t`` (shape (n,)), each (n, 3)."""
    if not T > 0.0:
        raise ParameterError(f"approach time must be > 0 [s], got {T!r}")
    q0, q1, v1, a1 = (np.asarray(x, dtype=np.float64) for x in (q0, q1, v1, a1))
    # q(s) = q0 + c3 s³ + c4 s⁴ + c5 s⁵ with s = t (q̇(0) = q̈(0) = 0); end conditions at T
    A = np.array([[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]])
    c = np.linalg.solve(A, np.vstack([q1 - q0, v1, a1]))  # (3 coefficients, 3 joints)
    s = np.asarray(t, dtype=np.float64)[:, None]
    q = q0 + c[0] * s**3 + c[1] * s**4 + c[2] * s**5
    qd = 3 * c[0] * s**2 + 4 * c[1] * s**3 + 5 * c[2] * s**4
    qdd = 6 * c[0] * s + 12 * c[1] * s**2 + 20 * c[2] * s**3
    return q, qd, qdd


def reference_table(section, rate_hz: float, duration: float, arm, q_start, approach_s: float = 0.0):
    """(q_d, q̇_d, q̈_d), each (N, 3), on t_k = k / rate_hz for N = (approach_s + duration) · rate_hz
    samples: the approach, then the scenario's ``[reference]`` ``section`` from its t = 0."""
    n_app = int(round(approach_s * rate_hz))
    n_run = int(round(duration * rate_hz))
    if n_run < 1:
        raise ParameterError(f"duration must cover at least one period, got {duration!r} [s]")
    T = 1.0 / rate_hz
    t_run = np.arange(n_run) * T  # the grid of the loop's t_k = k·T (and of the simulator's)
    q_start = np.asarray(q_start, dtype=np.float64)
    q_d, qd_d, qdd_d = evaluate_reference(section, t_run, arm=arm, q_start=q_start)
    if n_app == 0:
        return q_d, qd_d, qdd_d
    t_app = np.arange(n_app) * T
    qa, va, aa = quintic_approach(q_start, q_d[0], qd_d[0], qdd_d[0], n_app / rate_hz, t_app)
    return np.vstack([qa, q_d]), np.vstack([va, qd_d]), np.vstack([aa, qdd_d])
