"""The controllers by name, the gain presets, and :func:`make_controller` (the one factory).

``make_controller("afbsmc", arm=nominal_arm, actuators=ArmActuators.paper(), dt=1e-3,
preset="hydroarm", gains={"K2": 250})`` builds a controller with its own nominal model; the
simulator (:mod:`hydroarm.sim.simulate`) and the rig loop call it with a scenario's
``[controller]`` section. Names (:data:`CONTROLLERS`):

- ``"pid"``: :class:`~hydroarm.control.pid.JointPID`, joint PID on valve voltage (baseline);
- ``"bsmc"``: :class:`~hydroarm.control.bsmc.BSMC`, fixed gains (the paper's "SMC");
- ``"fbsmc"``: :class:`~hydroarm.control.fbsmc.FBSMC`, K1 from FLS 1 ("FSMC");
- ``"afbsmc"``: :class:`~hydroarm.control.afbsmc.AFBSMC`, + observer and FLS 2 ("AFSMC").
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hydroarm.control.afbsmc import AFBSMC
from hydroarm.control.bsmc import BSMC
from hydroarm.control.fbsmc import FBSMC
from hydroarm.control.gains import GAIN_PRESETS as _GAIN_PRESETS
from hydroarm.control.gains import Gains, is_preset_file
from hydroarm.control.interface import Controller
from hydroarm.control.pid import JointPID

from hydroarm.errors import ScenarioError

__all__ = ["CONTROLLERS", "PRESETS", "make_controller"]

CONTROLLERS: dict[str, type[Controller]] = {
    "pid": JointPID,
    "bsmc": BSMC,
    "fbsmc": FBSMC,
    "afbsmc": AFBSMC,
}
"""Controller classes by name (``Controller.name`` of each)."""

PRESETS: tuple[str, ...] = tuple(_GAIN_PRESETS)
"""Names of the gain presets (:data:`hydroarm.control.gains.GAIN_PRESETS`)."""


def make_controller(name: str, *, arm, actuators, dt: float, preset: str = "paper-sim",
                    gains: Mapping[str, Any] | None = None, voltage_limit: float = 15.0) -> Controller:
    """The controller ``name`` with the gains of ``preset`` overridden by ``gains``.

    ``arm`` is the controller's nominal :class:`~hydroarm.arm.Arm` (no payload; a separate
    object from the plant's), ``actuators`` its nominal
    :class:`~hydroarm.actuators.ArmActuators`, ``dt`` the control period [s], ``voltage_limit``
    the valve saturation [V]. Raises :class:`~hydroarm.errors.ScenarioError` for an unknown name
    or preset (listing the valid ones) and :class:`~hydroarm.errors.ParameterError` for a bad
    gain (naming it and its value).
    """
    try:
        cls = CONTROLLERS[name]
    except (KeyError, TypeError):
        raise ScenarioError(f"unknown controller {name!r}; valid controllers: {', '.join(CONTROLLERS)}") from None
    if preset not in _GAIN_PRESETS and not is_preset_file(preset):
        raise ScenarioError(f"unknown gain preset {preset!r}; valid presets: {', '.join(PRESETS)}")
    g = Gains.preset(preset, gains)
    return cls(arm, actuators, dt, g, voltage_limit=voltage_limit)
