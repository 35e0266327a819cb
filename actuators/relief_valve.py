"""Port relief valve: the pressure ceiling of every chamber (not in the paper).

A load that drives an actuator against a closed (or under-sized) valve compresses a chamber; the
chamber equations alone (Eq. 9–10) would then let its pressure rise without bound. Every chamber
has a relief valve to the return line with a smooth (C¹) opening:

    x = P − P_crack
    Q_relief = 0                          for x ≤ 0
    Q_relief = K_r x² / (2 δ)             for 0 < x < δ
    Q_relief = K_r (x − δ/2)              for x ≥ δ

K_r is the relief's pressure gain (the flow per Pa once open) and δ the smoothing band. The slope
never exceeds K_r, so the relief adds at most β K_r / V to the chamber's stiffness; K_r is chosen
so that this stays inside RK4's stability limit at the dead volume (docs/parameters.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hydroarm.actuators import _validate as v


@dataclass(frozen=True)
class ReliefValve(v.Replaceable):
    """Direct-acting relief valve from a chamber to the return line."""

    cracking_pressure: float = 110.0e5  # [Pa] P_crack, 10 % above Ps
    smoothing_band: float = 1.0e5  # [Pa] δ, pressure over which the opening blends in
    gain: float = 8.0e-10  # [m³/(s·Pa)] K_r, flow per Pa above the band

    def __post_init__(self) -> None:
        v.positive(self, "cracking_pressure", "Pa")
        v.positive(self, "smoothing_band", "Pa")
        v.positive(self, "gain", "m³/(s·Pa)")

    def flow(self, pressure):
        """Relief flow out of a chamber at ``pressure`` [m³/s] (≥ 0)."""
        x = np.asarray(pressure, dtype=float) - self.cracking_pressure
        d = self.smoothing_band
        xp = np.maximum(x, 0.0)
        q = self.gain * np.where(x >= d, x - 0.5 * d, xp * xp / (2.0 * d))
        return q if q.ndim else float(q)
