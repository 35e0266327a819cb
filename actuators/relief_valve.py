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
The law is the compiled scalar :func:`relief_flow`, which the actuator kernel calls and
:meth:`ReliefValve.flow` wraps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hydroarm.actuators import _validate as v
from hydroarm.actuators._ufunc import ufunc
from numba import njit


@njit(cache=True, inline="always")
def relief_flow(p, crack, band, gain):
    """Relief flow out of a chamber at pressure ``p`` [m³/s] (≥ 0), cracking pressure ``crack``
    [Pa], smoothing band ``band`` [Pa] and gain ``gain`` [m³/(s·Pa)] (module docstring)."""
    x = p - crack
    if x <= 0.0:
        return 0.0
    if x < band:
        return gain * x * x / (2.0 * band)
    return gain * (x - 0.5 * band)


@ufunc
def _relief_ufunc(p, crack, band, gain):
    return relief_flow(p, crack, band, gain)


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
        q = _relief_ufunc(np.asarray(pressure, dtype=float), self.cracking_pressure, self.smoothing_band,
                          self.gain)
        return q if q.ndim else float(q)
