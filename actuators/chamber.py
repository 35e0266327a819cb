"""One actuator chamber: compressibility, volume and external leakage (Eq. 9–10).

The pressure of a chamber of volume V receiving the net volumetric inflow q obeys

    dP/dt = β / V · q                                                    (Eq. 9–10)

with V = V0 + A·(swept stroke) and V0 the dead volume at the stop, hose included. q collects the
valve flow, the piston's displacement flow, the internal (cross-port) leakage C_in (P1 − P2), the
external leakage C_ex (P − Pr) to the drain (which joins the return line) and the relief flow.
Near the cavitation floor the outflow part of q is scaled by the fluid's decompression factor
(see :mod:`hydroarm.actuators.fluid`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hydroarm.actuators import _validate as v
from hydroarm.actuators.fluid import Fluid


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
        vol = self.dead_volume + np.maximum(np.asarray(swept, dtype=float), 0.0)
        return vol if vol.ndim else float(vol)

    def leakage_flow(self, pressure, drain_pressure: float):
        """External leakage out of the chamber [m³/s]: C_ex (P − P_drain)."""
        q = self.external_leakage * (np.asarray(pressure, dtype=float) - drain_pressure)
        return q if q.ndim else float(q)

    @staticmethod
    def pressure_rate(pressure, volume, net_inflow, fluid: Fluid):
        """dP/dt [Pa/s] = β/V [max(q,0) + w(P) min(q,0)] (Eq. 9–10 with the cavitation floor)."""
        q = np.asarray(net_inflow, dtype=float)
        w = fluid.decompression_factor(pressure)
        n = np.where(q < 0.0, w * q, q)
        r = fluid.bulk_modulus / np.asarray(volume, dtype=float) * n
        return r if r.ndim else float(r)
