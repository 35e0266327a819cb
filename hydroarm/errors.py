"""The project's exception tree.

Every error a user can cause derives from :class:`HydroarmError` and from the builtin that fits,
so callers may catch either. The CLI turns a ``HydroarmError`` into one line on stderr and exit
code 2; anything else is a programming error and keeps its traceback.
"""

from __future__ import annotations


class HydroarmError(Exception):
    """Base of all errors hydroarm raises on bad input or a failed run."""


class ParameterError(HydroarmError, ValueError):
    """A physical or controller parameter is out of its valid range."""


class UrdfError(HydroarmError, ValueError):
    """A URDF file is missing, malformed or does not describe a supported arm."""


class ReachabilityError(HydroarmError, ValueError):
    """A task-space point cannot be reached within the joint limits."""


class ScenarioError(HydroarmError, ValueError):
    """A scenario or rig configuration names a bad field or value."""


class MachineError(HydroarmError, ValueError):
    """An arm and its hydraulics do not fit together (an actuator cannot reach a joint limit)."""


class MeasurementError(HydroarmError, ValueError):
    """A measurement given to a controller is not finite or has the wrong shape."""


class SimulationDiverged(HydroarmError, RuntimeError):
    """A simulation left the physical envelope (NaN, infinite, or past a bound)."""


class RigError(HydroarmError, RuntimeError):
    """The rig (real or virtual) failed: lost connection, driver missing, safety stop."""
