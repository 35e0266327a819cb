"""One actuator chamber: compressibility, volume and external leakage (Eq. 9–10).

The pressure of a chamber of volume V receiving the net volumetric inflow q obeys

    dP/dt = β / V · q                                                    (Eq. 9–10)

with V = V0 + A·(swept stroke) and V0 the dead volume at the stop, hose included. q collects the
valve flow, the piston's displacement flow, the internal (cross-port) leakage C_in (P1 − P2), the
external leakage C_ex (P − Pr) to the drain (which joins the return line) and the relief flow.
Near the cavitation floor the outflow part of q is scaled by the fluid's decompression factor
(see :mod:`hydroarm.actuators.fluid`).

The chamber's laws are written once, as the compiled scalars :func:`volume`, :func:`leakage_flow`
and :func:`pressure_rate`; the actuator kernel and the controllers' kernels call them, and
:class:`Chamber` wraps them for numpy arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hydroarm.actuators import _validate as v
from hydroarm.actuators._ufunc import ufunc
from hydroarm.actuators.fluid import Fluid, decompression_factor
from numba import njit


@njit(cache=True, inline="always")
def volume(v0, swept):
    """V = V0 + swept [m³] (Eq. 9–10): dead volume v0 plus the swept volume, clipped at 0."""
    return v0 + (swept if swept > 0.0 else 0.0)


@njit(cache=True, inline="always")
def leakage_flow(c, p_from, p_to):
    """Laminar leakage C (P_from − P_to) [m³/s] through the conductance c [m³/(s·Pa)]."""
    return c * (p_from - p_to)


@njit(cache=True, inline="always")
def pressure_rate(p, vol, q, beta, p_cav, band):
    """dP/dt [Pa/s] = β/V [max(q,0) + w(P) min(q,0)] (Eq. 9–10 with the cavitation floor)."""
    if q < 0.0:
        q = q * decompression_factor(p, p_cav, band)
    return beta / vol * q


@ufunc
def _volume_ufunc(v0, swept):
    return volume(v0, swept)


@ufunc
def _leakage_ufunc(c, p_from, p_to):
    return leakage_flow(c, p_from, p_to)


@ufunc
def _pressure_rate_ufunc(p, vol, q, beta, p_cav, band):
    return pressure_rate(p, vol, q, beta, p_cav, band)


@dataclass(frozen=True)
class Chamber(v.Replaceable):
    """A chamber's dead volume and external leakage."""

    dead_volume: float  # [m³] V0 at the stop, hose and valve port included
    external_leakage: float = 0.0  # [m³/(s·Pa)] C_ex, to the drain at Pr

    def __post_init__(self) -> None:
        v.positive(self, "dead_volume", "m³")
        v.nonnegative(self, "external_leakage", "m³/(s·Pa)")

    def volume(self, swept):
        """V = V0 + swept [m³]; ``swept`` (area × travel from the stop) is clipped at 0."""
        vol = _volume_ufunc(self.dead_volume, np.asarray(swept, dtype=float))
        return vol if vol.ndim else float(vol)

    def leakage_flow(self, pressure, drain_pressure: float):
        """External leakage out of the chamber [m³/s]: C_ex (P − P_drain)."""
        q = _leakage_ufunc(self.external_leakage, np.asarray(pressure, dtype=float), drain_pressure)
        return q if q.ndim else float(q)

    @staticmethod
    def pressure_rate(pressure, volume, net_inflow, fluid: Fluid):
        """dP/dt [Pa/s] = β/V [max(q,0) + w(P) min(q,0)] (Eq. 9–10 with the cavitation floor)."""
        r = _pressure_rate_ufunc(np.asarray(pressure, dtype=float), np.asarray(volume, dtype=float),
                                 np.asarray(net_inflow, dtype=float), fluid.bulk_modulus,
                                 fluid.cavitation_pressure, fluid.cavitation_band)
        return r if r.ndim else float(r)
