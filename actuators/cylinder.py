"""Double-acting single-rod cylinder of joint 3 (Sec. 2.2, Eq. 8–10, Table 4).

The actuator's coordinate is the stroke y ∈ [0, stroke], positive when extending (Sec. 2.1:
"the positive direction in the actuator space is chosen for extracting the piston"). Chamber 1 is
the bore (cap) side, chamber 2 the annulus (rod) side:

    F  = A1 P1 − A2 P2                                                    (Eq. 8)
    V1 = V01 + A1 y,   V2 = V02 + A2 (stroke − y)                         (Eq. 9–10)

with A1 = π d_bore²/4 and A2 = π (d_bore² − d_rod²)/4 (Table 4: d_bore = 44.2 mm,
d_rod = 25 mm). The hinge that turns y into the joint angle is
:class:`~hydroarm.actuators.HingeLinkage`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hydroarm.actuators import _validate as v
from hydroarm.actuators.base_actuator import HydraulicActuator

#: Table 4 bore diameter [m] (A31 = π · 0.0442² / 4).
PAPER_BORE_DIAMETER = 0.0442
#: Table 4 rod diameter [m] (A32 = π (0.0442² − 0.025²) / 4).
PAPER_ROD_DIAMETER = 0.025


@dataclass(frozen=True, kw_only=True)
class Cylinder(v.Replaceable, HydraulicActuator):
    """Single-rod cylinder: areas, stroke, chambers, leakage and friction."""

    bore_area: float = math.pi * PAPER_BORE_DIAMETER**2 / 4.0  # [m²] A1, Table 4
    annulus_area: float = (
        math.pi * (PAPER_BORE_DIAMETER**2 - PAPER_ROD_DIAMETER**2) / 4.0
    )  # [m²] A2, Table 4
    stroke: float  # [m] full stroke; y ∈ [0, stroke]
    dead_volume_1: float = 1.2e-4  # [m³] V01 (bore side at y = 0), hose included
    dead_volume_2: float = 1.2e-4  # [m³] V02 (rod side at y = stroke), hose included
    internal_leakage: float = 1.0e-13  # [m³/(s·Pa)] C_in across the piston seal
    external_leakage_1: float = 0.0  # [m³/(s·Pa)] C_ex of the bore side to the drain
    external_leakage_2: float = 0.0  # [m³/(s·Pa)] C_ex of the rod side (rod seal) to the drain
    viscous_friction: float = 1000.0  # [N·s/m] b
    coulomb_friction: float = 150.0  # [N] F_c
    coulomb_velocity: float = 5.0e-3  # [m/s] v_c of tanh(ẏ / v_c)

    def __post_init__(self) -> None:
        a1 = v.positive(self, "bore_area", "m²")
        a2 = v.positive(self, "annulus_area", "m²")
        if not a2 < a1:
            v.fail(self, f"need annulus_area < bore_area, got {a2=!r} [m²], {a1=!r} [m²]")
        v.positive(self, "stroke", "m")
        self._validate_common()

    @classmethod
    def from_diameters(cls, bore_diameter: float, rod_diameter: float, **fields) -> Cylinder:
        """Build from bore and rod diameters [m] (the way Table 4 gives the areas)."""
        if not 0.0 < rod_diameter < bore_diameter:
            from hydroarm.errors import ParameterError

            raise ParameterError(
                f"Cylinder: need 0 < rod_diameter < bore_diameter, got "
                f"{rod_diameter=!r} [m], {bore_diameter=!r} [m]"
            )
        return cls(
            bore_area=math.pi * bore_diameter**2 / 4.0,
            annulus_area=math.pi * (bore_diameter**2 - rod_diameter**2) / 4.0,
            **fields,
        )

    @property
    def area_1(self) -> float:
        return self.bore_area

    @property
    def area_2(self) -> float:
        return self.annulus_area

    @property
    def position_min(self) -> float:
        return 0.0

    @property
    def position_max(self) -> float:
        return self.stroke

    @property
    def area_ratio(self) -> float:
        """A1 / A2 [-]."""
        return self.bore_area / self.annulus_area
