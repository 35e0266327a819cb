"""Hydraulic power supply: the valve's supply and return pressures (paper Table 4).

These are the pressure boundary conditions of the valve flow law (Eq. 11–12): each servo valve's
P port sits at the supply pressure ``Ps`` and its T port at the return pressure ``Pr``; the
supply is ideal (constant pressure whatever the flow). All pressures in hydroarm are absolute
[Pa]. The paper does not say whether its 100 bar / 2 bar are gauge or absolute; they are used as
printed (reading them as gauge would move ``Ps − P`` by about 1 %).
"""

from __future__ import annotations

from dataclasses import dataclass

from hydroarm.actuators import _validate as v

BAR = 1.0e5  # [Pa] one bar


@dataclass(frozen=True)
class Supply(v.Replaceable):
    """Constant-pressure supply and return lines (Table 4)."""

    supply_pressure: float = 100.0 * BAR  # [Pa] Ps, Table 4 (100 bar)
    return_pressure: float = 2.0 * BAR  # [Pa] Pr, Table 4 (2 bar)

    def __post_init__(self) -> None:
        ps = v.positive(self, "supply_pressure", "Pa")
        pr = v.nonnegative(self, "return_pressure", "Pa")
        if not pr < ps:
            v.fail(self, f"need return_pressure < supply_pressure, got {pr=!r} [Pa], {ps=!r} [Pa]")

    @classmethod
    def from_bar(cls, supply_bar: float, return_bar: float) -> Supply:
        """Build from pressures given in bar (the paper's unit)."""
        return cls(supply_pressure=supply_bar * BAR, return_pressure=return_bar * BAR)

    @property
    def span(self) -> float:
        """``Ps − Pr`` [Pa], the pressure drop available to the two metering edges together."""
        return self.supply_pressure - self.return_pressure
