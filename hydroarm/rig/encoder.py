"""Incremental encoders: counts ↔ joint angle for the three joints (E40H6-5000, X4 decoding).

A quadrature encoder with ``pulses_per_rev`` lines read with X4 decoding gives
``4 · pulses_per_rev`` counts per revolution (E40H6-5000: 20,000 counts/rev, 0.314 [mrad] a
count). The counter is zeroed with the arm at a known pose: the paper's initialisation (Sec. 5)
puts each actuator at its mechanical limit (cylinder fully extended, rotaries at their maximum
angle), so count 0 is the joint angle ``zero_rad`` of that limit and

    q = zero_rad + direction · counts · 2π / counts_per_rev

``direction`` (+1 or −1) is the sign of a count in joint angle, fixed by the wiring (A/B order)
and checked at bring-up (docs/rig.md). Angles are quantised toward −∞ in count space, as an
up/down counter does (:func:`hydroarm.sensors.encoder_count`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydroarm.errors import ParameterError
from hydroarm.sensors import encoder_count

__all__ = ["EncoderScale"]


@dataclass(frozen=True)
class EncoderScale:
    """Counts → joint angle for three encoders (one entry per joint)."""

    counts_per_rev: tuple[int, int, int] = (20000, 20000, 20000)  # [counts/rev] pulses/rev × decoding
    direction: tuple[int, int, int] = (1, 1, 1)  # [-] +1 or −1: joint-angle sign of a count
    zero_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [rad] joint angle at count 0

    def __post_init__(self) -> None:
        for name in ("counts_per_rev", "direction", "zero_rad"):
            value = tuple(getattr(self, name))
            if len(value) != 3:
                raise ParameterError(f"EncoderScale.{name} needs 3 values (one per joint), got {value!r}")
            object.__setattr__(self, name, value)
        for i, c in enumerate(self.counts_per_rev):
            if isinstance(c, bool) or int(c) != c or c <= 0:
                raise ParameterError(f"EncoderScale.counts_per_rev[{i}] must be a positive integer, got {c!r}")
        for i, d in enumerate(self.direction):
            if d not in (1, -1):
                raise ParameterError(f"EncoderScale.direction[{i}] must be +1 or -1, got {d!r}")
        for i, z in enumerate(self.zero_rad):
            if not math.isfinite(z):
                raise ParameterError(f"EncoderScale.zero_rad[{i}] must be finite [rad], got {z!r}")
        object.__setattr__(self, "_res", np.array([2 * math.pi / c for c in self.counts_per_rev]))
        object.__setattr__(self, "_sign", np.array(self.direction, dtype=np.float64))
        object.__setattr__(self, "_zero", np.array(self.zero_rad, dtype=np.float64))

    @property
    def resolution_rad(self) -> np.ndarray:
        """Angle of one count per joint [rad]."""
        return self._res.copy()

    def angle(self, counts) -> np.ndarray:
        """Joint angles [rad] for encoder counts (shape (3,))."""
        return self._zero + self._sign * np.asarray(counts, dtype=np.float64) * self._res

    def counts(self, q) -> np.ndarray:
        """Encoder counts (int64) a counter zeroed at ``zero_rad`` shows at joint angles ``q`` [rad]."""
        q = np.asarray(q, dtype=np.float64)
        return np.array([encoder_count(q[i], self._zero[i], self._sign[i], self._res[i]) for i in range(3)],
                        dtype=np.int64)
