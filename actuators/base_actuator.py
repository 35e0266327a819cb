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
in the volumes (the end stops are the simulator's business).

The controller's model of the same actuator (Eq. 15–16) differentiates x3 along these laws:

    κ_i = β A_i / V_i,   F1 = −(κ1 A1 + κ2 A2) J_a,   F2 = κ1 ξ1 + κ2 ξ2   (Eq. 15–16)

so that ẋ3 = F1 q̇ + F2 U away from the leakages, the relief and the cavitation floor.

Eq. 8, the volume pair of Eq. 9–10, the brackets of Eq. 9–10 and the terms of Eq. 15–16 are
written once, as the compiled scalars :func:`actuator_force`, :func:`chamber_volumes`,
:func:`net_inflows` (on :mod:`hydroarm.actuators.chamber`'s laws), :func:`oil_stiffnesses`,
:func:`velocity_coefficient` and :func:`command_coefficient`; the actuator kernel
(:mod:`hydroarm.actuators.kernel`) composes them (its ``control_terms`` for the controllers'
kernels and ``ArmActuators.control_terms``), and :class:`HydraulicActuator`'s methods are their
numpy ufuncs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from hydroarm.actuators._ufunc import ufunc
from hydroarm.actuators.chamber import Chamber, _leakage_ufunc, leakage_flow, volume
from hydroarm.actuators.fluid import Fluid
from hydroarm.actuators.friction import Friction
from hydroarm.actuators.relief_valve import ReliefValve
from hydroarm.actuators.servo_valve import ServoValve
from hydroarm.actuators.supply import Supply
from numba import njit


@njit(cache=True, inline="always")
def actuator_force(a1, p1, a2, p2):
    """x3 = A1 P1 − A2 P2 [N or N·m] (Eq. 8), without friction."""
    return a1 * p1 - a2 * p2  # Eq. 8


@njit(cache=True, inline="always")
def chamber_volumes(y, a1, a2, y_min, y_max, v01, v02):
    """(V1, V2) [m³] at position y: V01 + A1 (y − y_min), V02 + A2 (y_max − y), each swept part
    clipped at 0 (Eq. 9–10 volumes)."""
    return volume(v01, a1 * (y - y_min)), volume(v02, a2 * (y_max - y))


@njit(cache=True, inline="always")
def net_inflows(yd, p1, p2, q1v, q2v, a1, a2, c_in, c_ex1, c_ex2, pr, q1r, q2r):
    """(q1, q2) net inflows of both chambers [m³/s] (Eq. 9–10 brackets) at the actuator velocity
    yd for the valve flows Q1 = q1v (into 1), Q2 = q2v (out of 2) and relief flows q1r, q2r."""
    leak = leakage_flow(c_in, p1, p2)
    q1 = q1v - a1 * yd - leak - leakage_flow(c_ex1, p1, pr) - q1r
    q2 = -q2v + a2 * yd + leak - leakage_flow(c_ex2, p2, pr) - q2r
    return q1, q2


@njit(cache=True, inline="always")
def oil_stiffnesses(a1, a2, v1, v2, beta):
    """(κ1, κ2) = (β A1 / V1, β A2 / V2) [N/m³ or N·m/m³] (Eq. 15): the rate of x3 per unit net
    inflow into each chamber, ẋ3 = κ1 q1 − κ2 q2 (A_i dP_i/dt with dP_i/dt = β q_i / V_i)."""
    return beta * a1 / v1, beta * a2 / v2


@njit(cache=True, inline="always")
def velocity_coefficient(k1, k2, a1, a2, ja):
    """F1 = −(κ1 A1 + κ2 A2) J_a (Eq. 16): the coefficient of q̇ in ẋ3 (the piston's
    displacement flows A_i J_a q̇ through κ_i)."""
    return -(k1 * a1 + k2 * a2) * ja  # Eq. 16


@njit(cache=True, inline="always")
def command_coefficient(k1, k2, xi1, xi2):
    """F2 = κ1 ξ1 + κ2 ξ2 (Eq. 16): the coefficient of U in ẋ3 for the valve factors ξ_i
    (ξ1 U = Q1 into chamber 1, ξ2 U = Q2 out of chamber 2; :func:`~hydroarm.actuators.
    servo_valve.xi_1`, :func:`~hydroarm.actuators.servo_valve.xi_2`)."""
    return k1 * xi1 + k2 * xi2  # Eq. 16


@ufunc
def _force_ufunc(a1, p1, a2, p2):
    return actuator_force(a1, p1, a2, p2)


@ufunc
def _volume_1_ufunc(y, a1, a2, y_min, y_max, v01, v02):
    return chamber_volumes(y, a1, a2, y_min, y_max, v01, v02)[0]


@ufunc
def _volume_2_ufunc(y, a1, a2, y_min, y_max, v01, v02):
    return chamber_volumes(y, a1, a2, y_min, y_max, v01, v02)[1]


@ufunc
def _inflow_1_ufunc(yd, p1, p2, q1v, q2v, a1, a2, c_in, c_ex1, c_ex2, pr, q1r, q2r):
    return net_inflows(yd, p1, p2, q1v, q2v, a1, a2, c_in, c_ex1, c_ex2, pr, q1r, q2r)[0]


@ufunc
def _inflow_2_ufunc(yd, p1, p2, q1v, q2v, a1, a2, c_in, c_ex1, c_ex2, pr, q1r, q2r):
    return net_inflows(yd, p1, p2, q1v, q2v, a1, a2, c_in, c_ex1, c_ex2, pr, q1r, q2r)[1]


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
        args = (np.asarray(y, dtype=float), self.area_1, self.area_2, self.position_min, self.position_max,
                self.dead_volume_1, self.dead_volume_2)
        return _ret(_volume_1_ufunc(*args)), _ret(_volume_2_ufunc(*args))

    def force(self, p1, p2):
        """Hydraulic force/torque A1 P1 − A2 P2 (Eq. 8), without friction."""
        return _ret(_force_ufunc(self.area_1, np.asarray(p1, float), self.area_2, np.asarray(p2, float)))

    def internal_leakage_flow(self, p1, p2):
        """Cross-port leakage from chamber 1 to chamber 2 [m³/s]: C_in (P1 − P2)."""
        return _ret(_leakage_ufunc(self.internal_leakage, np.asarray(p1, float), np.asarray(p2, float)))

    def net_inflows(self, y, ydot, p1, p2, q1_valve, q2_valve, supply: Supply, relief: ReliefValve):
        """(q1, q2): net inflows of both chambers [m³/s] (Eq. 9–10 brackets)."""
        args = (np.asarray(ydot, dtype=float), np.asarray(p1, float), np.asarray(p2, float),
                np.asarray(q1_valve, float), np.asarray(q2_valve, float), self.area_1, self.area_2,
                self.internal_leakage, self.external_leakage_1, self.external_leakage_2, supply.return_pressure,
                np.asarray(relief.flow(p1)), np.asarray(relief.flow(p2)))
        return _ret(_inflow_1_ufunc(*args)), _ret(_inflow_2_ufunc(*args))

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
