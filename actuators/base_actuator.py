"""Abstract double-acting hydraulic actuator: two chambers, one valve (Eq. 7–12).

:class:`HydraulicActuator` is the common base of :class:`~hydroarm.actuators.RotaryActuator`
and :class:`~hydroarm.actuators.Cylinder`. It is written in the actuator's own coordinate ``y``
(angle [rad] or stroke [m]) and effective areas ``A1``, ``A2`` (displacement D for a rotary):

    V1 = V01 + A1 (y − y_min),   V2 = V02 + A2 (y_max − y)               (Eq. 9–10 volumes)
    F  = A1 P1 − A2 P2                                                     (Eq. 8, x3 of Eq. 15)
    q1 = Q1 − A1 ẏ − C_in (P1 − P2) − C_ex1 (P1 − Pr) − Q_relief(P1)      (Eq. 9 bracket)
    q2 = −Q2 + A2 ẏ + C_in (P1 − P2) − C_ex2 (P2 − Pr) − Q_relief(P2)     (Eq. 10 bracket)
    dP_i/dt = β / V_i · [max(q_i, 0) + w(P_i) min(q_i, 0)]

The paper's ``V2 = V02 − A2 y`` is the same law with its V02 = our V02 + A2 y_max. Both dead
volumes are the volumes at the stops, hose included; travel outside [y_min, y_max] is clipped
in the volumes (the end stops are the simulator's business). These numpy methods are the readable
reference; :mod:`hydroarm.actuators.kernel` is the compiled copy the simulator calls.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from hydroarm.actuators.chamber import Chamber
from hydroarm.actuators.fluid import Fluid
from hydroarm.actuators.friction import Friction
from hydroarm.actuators.relief_valve import ReliefValve
from hydroarm.actuators.servo_valve import ServoValve
from hydroarm.actuators.supply import Supply


def _ret(a: np.ndarray):
    return a if a.ndim else float(a)


class HydraulicActuator(ABC):
    """Two chambers, internal leakage and friction, in the actuator's coordinate y."""

    # Fields every subclass defines (frozen dataclass fields):
    dead_volume_1: float  # [m³] V01
    dead_volume_2: float  # [m³] V02
    internal_leakage: float  # [m³/(s·Pa)] C_in
    external_leakage_1: float  # [m³/(s·Pa)] C_ex1
    external_leakage_2: float  # [m³/(s·Pa)] C_ex2
    viscous_friction: float
    coulomb_friction: float
    coulomb_velocity: float

    @property
    @abstractmethod
    def area_1(self) -> float:
        """A1: chamber-1 area [m²] or displacement [m³/rad]."""

    @property
    @abstractmethod
    def area_2(self) -> float:
        """A2: chamber-2 area [m²] or displacement [m³/rad]."""

    @property
    @abstractmethod
    def position_min(self) -> float:
        """y_min, the stop where chamber 1 is at its dead volume."""

    @property
    @abstractmethod
    def position_max(self) -> float:
        """y_max, the stop where chamber 2 is at its dead volume."""

    @property
    def chambers(self) -> tuple[Chamber, Chamber]:
        """The two chambers (dead volume, external leakage)."""
        return (
            Chamber(self.dead_volume_1, self.external_leakage_1),
            Chamber(self.dead_volume_2, self.external_leakage_2),
        )

    @property
    def friction(self) -> Friction:
        """Viscous + smooth Coulomb friction in the actuator coordinate."""
        return Friction(self.viscous_friction, self.coulomb_friction, self.coulomb_velocity)

    def volumes(self, y):
        """(V1, V2) [m³] at position y."""
        y = np.asarray(y, dtype=float)
        c1, c2 = self.chambers
        return (
            c1.volume(self.area_1 * (y - self.position_min)),
            c2.volume(self.area_2 * (self.position_max - y)),
        )

    def force(self, p1, p2):
        """Hydraulic force/torque A1 P1 − A2 P2 (Eq. 8), without friction."""
        return _ret(self.area_1 * np.asarray(p1, float) - self.area_2 * np.asarray(p2, float))

    def internal_leakage_flow(self, p1, p2):
        """Cross-port leakage from chamber 1 to chamber 2 [m³/s]: C_in (P1 − P2)."""
        return _ret(self.internal_leakage * (np.asarray(p1, float) - np.asarray(p2, float)))

    def net_inflows(self, y, ydot, p1, p2, q1_valve, q2_valve, supply: Supply, relief: ReliefValve):
        """(q1, q2): net inflows of both chambers [m³/s] (Eq. 9–10 brackets)."""
        ydot = np.asarray(ydot, dtype=float)
        c1, c2 = self.chambers
        pr = supply.return_pressure
        leak = self.internal_leakage_flow(p1, p2)
        q1 = q1_valve - self.area_1 * ydot - leak - c1.leakage_flow(p1, pr) - relief.flow(p1)
        q2 = -q2_valve + self.area_2 * ydot + leak - c2.leakage_flow(p2, pr) - relief.flow(p2)
        return _ret(np.asarray(q1)), _ret(np.asarray(q2))

    def pressure_rates(
        self,
        y,
        ydot,
        p1,
        p2,
        x_v,
        valve: ServoValve,
        supply: Supply,
        fluid: Fluid,
        relief: ReliefValve,
    ):
        """(dP1/dt, dP2/dt) [Pa/s] for opening x_v [V] (Eq. 9–12, floored and relieved)."""
        q1v, q2v = valve.flows(x_v, p1, p2, supply)
        q1, q2 = self.net_inflows(y, ydot, p1, p2, q1v, q2v, supply, relief)
        v1, v2 = self.volumes(y)
        return Chamber.pressure_rate(p1, v1, q1, fluid), Chamber.pressure_rate(p2, v2, q2, fluid)

    def output_force(self, ydot, p1, p2):
        """A1 P1 − A2 P2 − F_f(ẏ): the force/torque delivered to the load."""
        return _ret(np.asarray(self.force(p1, p2)) - np.asarray(self.friction.force(ydot)))

    def _validate_common(self) -> None:
        from hydroarm.actuators import _validate as v

        v.positive(self, "dead_volume_1", "m³")
        v.positive(self, "dead_volume_2", "m³")
        v.nonnegative(self, "internal_leakage", "m³/(s·Pa)")
        v.nonnegative(self, "external_leakage_1", "m³/(s·Pa)")
        v.nonnegative(self, "external_leakage_2", "m³/(s·Pa)")
        v.nonnegative(self, "viscous_friction", "N·s/m or N·m·s/rad")
        v.nonnegative(self, "coulomb_friction", "N or N·m")
        v.positive(self, "coulomb_velocity", "m/s or rad/s")
