"""Joint velocity from encoder angles: backward difference through a first-order low-pass.

The bench has no velocity sensor (Sec. 5), so every rig estimates q̇ the way the simulator's
``filtered-difference`` sensor does (:mod:`hydroarm.sim.sensors`):

    v_raw = (q_k − q_{k−1}) / (t_k − t_{k−1}),   v_k = v_{k−1} + α (v_raw − v_{k−1}),
    α = 1 − exp(−2π f_c Δt)

using the samples' own time stamps, so a lost sample (Δt = 2 periods) does not double the
estimate. A repeated sample (same time stamp) leaves the estimate unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from hydroarm.errors import ParameterError

__all__ = ["VelocityEstimator"]


class VelocityEstimator:
    """Filtered backward difference of joint angles; cutoff ``cutoff_hz`` [Hz]."""

    def __init__(self, cutoff_hz: float = 40.0) -> None:
        cutoff_hz = float(cutoff_hz)
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
            raise ParameterError(f"velocity cutoff must be > 0 [Hz], got {cutoff_hz!r}")
        self.cutoff_hz = cutoff_hz
        self._w = 2 * math.pi * cutoff_hz
        self.reset()

    def reset(self) -> None:
        self._t = None
        self._q = None
        self._v = np.zeros(3)

    def update(self, t: float, q: np.ndarray) -> np.ndarray:
        """The velocity estimate [rad/s] after the sample (t [s], q [rad])."""
        if self._t is None:
            self._t, self._q = t, np.array(q, dtype=np.float64)
            return self._v.copy()
        dt = t - self._t
        if dt > 0.0:
            raw = (q - self._q) / dt
            self._v += (1.0 - math.exp(-self._w * dt)) * (raw - self._v)
            self._t = t
            self._q = np.array(q, dtype=np.float64)
        return self._v.copy()
