"""Hydraulic rotary actuator of joints 1 and 2 (Sec. 2.2, Eq. 8–10, Table 4).

The actuator's coordinate is the joint angle itself, y = q and J_a = 1 (Eq. 6), so its torque on
the joint is τ = D (P1 − P2) − F_f(q̇) (Eq. 8 with friction) and both chambers sweep D per radian.
The chamber volumes are measured from the mechanical stops, which equal the joint limits:

    V1 = V01 + D (q − q_min),   V2 = V02 + D (q_max − q)                  (Eq. 9–10)

so chamber 1 is at its dead volume at the lower stop, and a positive valve command (supply to
chamber 1) turns the joint towards +q.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hydroarm.actuators import _validate as v
from hydroarm.actuators.base_actuator import HydraulicActuator


@dataclass(frozen=True, kw_only=True)
class RotaryActuator(v.Replaceable, HydraulicActuator):
    """Vane-type rotary actuator: displacement, stops, chambers, leakage and friction."""

    displacement: float = 1.15e-4  # [m³/rad] D, Table 4 (A_ij)
    lower_limit: float  # [rad] q_min, mechanical stop = joint limit
    upper_limit: float  # [rad] q_max, mechanical stop = joint limit
    dead_volume_1: float = 1.2e-4  # [m³] V01 at the lower stop, hose included
    dead_volume_2: float = 1.2e-4  # [m³] V02 at the upper stop, hose included
    internal_leakage: float = 5.0e-13  # [m³/(s·Pa)] C_in across the vane seals
    external_leakage_1: float = 0.0  # [m³/(s·Pa)] C_ex of chamber 1 to the drain
    external_leakage_2: float = 0.0  # [m³/(s·Pa)] C_ex of chamber 2 to the drain
    viscous_friction: float = 5.0  # [N·m·s/rad] b
    coulomb_friction: float = 10.0  # [N·m] F_c
    coulomb_velocity: float = 0.05  # [rad/s] v_c of tanh(q̇ / v_c)

    def __post_init__(self) -> None:
        v.positive(self, "displacement", "m³/rad")
        lo = v.real(self, "lower_limit")
        hi = v.real(self, "upper_limit")
        if not lo < hi:
            v.fail(self, f"need lower_limit < upper_limit, got {lo=!r} [rad], {hi=!r} [rad]")
        if hi - lo > 2.0 * math.pi:
            v.fail(self, f"stroke upper_limit − lower_limit = {hi - lo!r} [rad] exceeds 2π")
        self._validate_common()

    @classmethod
    def paper_joint_1(cls) -> RotaryActuator:
        """Base yaw actuator: D from Table 4, stops at ±120° (docs/parameters.md)."""
        return cls(lower_limit=math.radians(-120.0), upper_limit=math.radians(120.0))

    @classmethod
    def paper_joint_2(cls) -> RotaryActuator:
        """Shoulder actuator: D from Table 4, stops at −30° … 120° (docs/parameters.md)."""
        return cls(lower_limit=math.radians(-30.0), upper_limit=math.radians(120.0))

    @property
    def area_1(self) -> float:
        return self.displacement

    @property
    def area_2(self) -> float:
        return self.displacement

    @property
    def position_min(self) -> float:
        return self.lower_limit

    @property
    def position_max(self) -> float:
        return self.upper_limit
