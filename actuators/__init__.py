"""hydroarm.actuators: the arm's electro-hydraulic actuators (paper Sec. 2, Eq. 3–16, Table 4).

One module per component: :mod:`.supply` (Ps, Pr), :mod:`.fluid` (ρ, β, cavitation floor),
:mod:`.orifice` (regularised square-root law), :mod:`.servo_valve` (Eq. 11–14),
:mod:`.relief_valve`, :mod:`.chamber` (Eq. 9–10), :mod:`.friction`, :mod:`.base_actuator`,
:mod:`.rotary` (joints 1–2), :mod:`.cylinder` (joint 3), :mod:`.linkage` (hinge, Eq. 3–6),
:mod:`.arm_actuators` (the three together and the controller's Eq. 15–16 terms) and
:mod:`.kernel` (the numba-compiled hot path the simulator calls).
"""

from hydroarm.actuators.arm_actuators import ArmActuators, ControlTerms
from hydroarm.actuators.base_actuator import HydraulicActuator
from hydroarm.actuators.chamber import Chamber
from hydroarm.actuators.cylinder import Cylinder
from hydroarm.actuators.fluid import Fluid
from hydroarm.actuators.friction import Friction
from hydroarm.actuators.linkage import HingeLinkage
from hydroarm.actuators.orifice import Orifice
from hydroarm.actuators.relief_valve import ReliefValve
from hydroarm.actuators.rotary import RotaryActuator
from hydroarm.actuators.servo_valve import ServoValve, flow_gain_as_printed
from hydroarm.actuators.supply import BAR, Supply

__all__ = [
    "ArmActuators",
    "BAR",
    "Chamber",
    "ControlTerms",
    "Cylinder",
    "Fluid",
    "Friction",
    "HingeLinkage",
    "HydraulicActuator",
    "Orifice",
    "ReliefValve",
    "RotaryActuator",
    "ServoValve",
    "Supply",
    "flow_gain_as_printed",
]
