"""The measurement model: what a controller sees of the plant (seeded, reproducible).

White noise (std from the scenario) on joint angles, velocities and chamber pressures; optional
incremental-encoder quantisation (pulses/rev × decoding counts per revolution, E40H6-5000 with X4
decoding: 20,000 counts/rev, 0.314 mrad); and, when the scenario says velocity is not measured, a
velocity estimate from the measured angles by a backward difference through a first-order
low-pass filter (cutoff ``velocity_cutoff_hz``). Same seed → bit-identical measurements.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["SensorModel"]


class SensorModel:
    """Turns the true plant state into measured (q, q̇, p) at each control sample."""

    def __init__(self, section, dt_control: float, seed: int) -> None:
        self.section = section
        self.dt = float(dt_control)
        self.seed = int(seed)
        counts = section.encoder_ppr * section.encoder_decoding
        self.resolution_rad = 2 * math.pi / counts if counts else 0.0
        self.alpha = 1.0 - math.exp(-2 * math.pi * section.velocity_cutoff_hz * self.dt)
        self.measures_velocity = section.velocity == "measured"
        self.reset()

    def reset(self, q0=None) -> None:
        self.rng = np.random.default_rng(self.seed)
        self._q_prev = None if q0 is None else self.quantise(np.asarray(q0, float))
        self._v_filt = np.zeros(3)

    def quantise(self, q: np.ndarray) -> np.ndarray:
        """Encoder angle [rad]: whole counts, truncated toward −∞ like an up/down counter."""
        if not self.resolution_rad:
            return q
        return np.floor(q / self.resolution_rad) * self.resolution_rad

    def counts(self, q: np.ndarray) -> np.ndarray:
        """Encoder counts for angles q [rad] (int64)."""
        if not self.resolution_rad:
            raise ValueError("no encoder configured (sensors.encoder_ppr = 0)")
        return np.floor(np.asarray(q) / self.resolution_rad).astype(np.int64)

    def measure(self, q, qd, p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measured angles [rad], velocities [rad/s] and pressures [Pa] from the true state."""
        s = self.section
        rng = self.rng
        noise = rng.standard_normal(12)  # one draw per sample keeps the stream layout fixed
        q_m = np.asarray(q, float) + s.angle_noise_rad * noise[:3]
        q_m = self.quantise(q_m)
        p_m = np.asarray(p, float) + s.pressure_noise_Pa * noise[6:12]
        if self.measures_velocity:
            v_m = np.asarray(qd, float) + s.velocity_noise_rad_s * noise[3:6]
        else:
            if self._q_prev is None:
                self._q_prev = q_m
            raw = (q_m - self._q_prev) / self.dt
            self._v_filt = self._v_filt + self.alpha * (raw - self._v_filt)
            self._q_prev = q_m
            v_m = self._v_filt.copy()
        return q_m, v_m, p_m
