"""Hydraulic fluid: density, bulk modulus and the cavitation floor (paper Table 4).

The bulk modulus is the effective β of the chamber equations (Eq. 9–10), constant as in the paper.
Cavitation is not in the paper; hydroarm adds a smooth floor so that pressures stay physical when
a load pulls an actuator faster than its valve can refill it:

    dP/dt = β/V · [ max(q, 0) + w(P) · min(q, 0) ]                       (Eq. 9–10, floored)

where ``q`` is the net volumetric inflow of the chamber and ``w`` the *decompression factor*,

    s = (P − P_cav) / Δ_cav,
    w = 1 for s ≥ 1,   w = s + s² − s³ for 0 ≤ s < 1,   w = s for s < 0.

Physically: as the pressure falls towards the vapour/air-release pressure the fluid releases gas,
its effective stiffness for further decompression collapses, and the pressure stops falling.
``w`` is C¹ (w(1) = 1, w'(1) = 0, w'(0) = 1) and monotone, so a fixed-step integrator sees no
corner; below the floor it continues linearly (w < 0 turns the outflow into an inflow), which
pushes a step that overshot back up instead of leaving it there. Net inflows are unaffected, so
a chamber at the floor recovers as soon as fluid arrives. With ``w`` linear near the floor the
local dynamics are ``d(P − P_cav)/dt = −a (P − P_cav)``; RK4's amplification for that is
1 − z + z²/2 − z³/6 + z⁴/24 > 0 for every z = a·dt, so RK4 does not step below the floor while
z < 2.785 (its stability limit).

w is written once, as the compiled scalar :func:`decompression_factor`; the chamber law
(:func:`hydroarm.actuators.chamber.pressure_rate`) and :meth:`Fluid.decompression_factor` call it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hydroarm.actuators import _validate as v
from hydroarm.actuators._ufunc import ufunc
from numba import njit


@njit(cache=True, inline="always")
def decompression_factor(p, p_cav, band):
    """w(P) [-] of the module docstring for the floor ``p_cav`` and band ``band`` [Pa]."""
    s = (p - p_cav) / band
    if s >= 1.0:
        return 1.0
    if s >= 0.0:
        return s + s * s - s * s * s
    return s


@ufunc
def _decompression_ufunc(p, p_cav, band):
    return decompression_factor(p, p_cav, band)


@dataclass(frozen=True)
class Fluid(v.Replaceable):
    """Mineral oil as used in the paper's simulation (Table 4), plus a cavitation floor."""

    density: float = 870.0  # [kg/m³] ρ, Table 4
    bulk_modulus: float = 1.25e9  # [Pa] effective β, Table 4
    cavitation_pressure: float = 0.0  # [Pa] absolute floor P_cav (vapour pressure of oil ≈ 0)
    cavitation_band: float = 2.0e5  # [Pa] Δ_cav, width above the floor where w(P) < 1

    def __post_init__(self) -> None:
        v.positive(self, "density", "kg/m³")
        v.positive(self, "bulk_modulus", "Pa")
        v.nonnegative(self, "cavitation_pressure", "Pa")
        v.positive(self, "cavitation_band", "Pa")

    def decompression_factor(self, pressure):
        """w(P) of the module docstring: 1 well above the floor, 0 at it, linear below."""
        w = _decompression_ufunc(np.asarray(pressure, dtype=float), self.cavitation_pressure, self.cavitation_band)
        return w if w.ndim else float(w)
