"""The controllers by name, the gain presets, and :func:`make_controller` (the one factory).

``make_controller("afbsmc", arm=nominal_arm, actuators=ArmActuators.paper(), dt=1e-3,
preset="hydroarm", gains={"K2": 250})`` builds a controller with its own nominal model; the
simulator (:mod:`hydroarm.sim.simulate`) and the rig loop call it with a scenario's
``[controller]`` section. Built-in names (:data:`CONTROLLERS`):

- ``"pid"``: :class:`~hydroarm.control.pid.JointPID`, joint PID on valve voltage (baseline);
- ``"bsmc"``: :class:`~hydroarm.control.bsmc.BSMC`, fixed gains (the paper's "SMC");
- ``"fbsmc"``: :class:`~hydroarm.control.fbsmc.FBSMC`, K1 from FLS 1 ("FSMC");
- ``"afbsmc"``: :class:`~hydroarm.control.afbsmc.AFBSMC`, + observer and FLS 2 ("AFSMC").

A user's controller is named the same way wherever a controller name is taken (a scenario's
``controller.name``, ``--controller``, ``compare --controllers``, ``rig run``): a name given to
:func:`register`, or ``"module:Class"`` (``"module:function"``), imported on first use. The
factory is called with the keyword arguments it accepts among ``arm`` (the nominal
:class:`~hydroarm.arm.Arm`, no payload), ``actuators`` (the nominal
:class:`~hydroarm.actuators.ArmActuators`), ``dt`` [s], ``gains`` (the scenario's
``controller.gains`` table, a dict, not validated), ``preset`` and ``voltage_limit`` [V]
(docs/controllers.md).
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Mapping
from typing import Any

from hydroarm.control.afbsmc import AFBSMC
from hydroarm.control.bsmc import BSMC
from hydroarm.control.fbsmc import FBSMC
from hydroarm.control.gains import GAIN_PRESETS as _GAIN_PRESETS
from hydroarm.control.gains import Gains, is_preset_file
from hydroarm.control.interface import Controller
from hydroarm.control.pid import JointPID

from hydroarm.errors import ScenarioError

__all__ = ["CONTROLLERS", "PRESETS", "check_controller_name", "controller_names", "make_controller", "register",
           "resolve_controller"]

CONTROLLERS: dict[str, type[Controller]] = {
    "pid": JointPID,
    "bsmc": BSMC,
    "fbsmc": FBSMC,
    "afbsmc": AFBSMC,
}
"""Controller classes by name (``Controller.name`` of each)."""

PRESETS: tuple[str, ...] = tuple(_GAIN_PRESETS)
"""Names of the gain presets (:data:`hydroarm.control.gains.GAIN_PRESETS`)."""


_REGISTERED: dict[str, Callable[..., Any]] = {}
_FACTORY_ARGS = ("arm", "actuators", "dt", "gains", "preset", "voltage_limit")


def register(name: str, factory: Callable[..., Any], *, replace: bool = False) -> None:
    """Name a user's controller: ``factory`` (a :class:`~hydroarm.control.Controller` subclass
    or a function returning a controller) is then built by :func:`make_controller` under
    ``name``, in scenarios and on the command line (of this process and its workers). A
    built-in name, or a name already registered (unless ``replace``), raises ParameterError."""
    from hydroarm.errors import ParameterError

    if not isinstance(name, str) or not name or ":" in name or name.strip() != name:
        raise ParameterError(f"controller name must be a non-empty string without ':' or spaces, got {name!r}")
    if not callable(factory):
        raise ParameterError(f"register({name!r}, ...): the factory must be callable, got {type(factory).__name__}")
    if name in CONTROLLERS:
        raise ParameterError(f"register({name!r}, ...): {name!r} is a built-in controller")
    if name in _REGISTERED and not replace and _REGISTERED[name] is not factory:
        raise ParameterError(f"register({name!r}, ...): already registered (pass replace=True)")
    _REGISTERED[name] = factory


def controller_names() -> tuple[str, ...]:
    """The built-in names, then the registered ones (``module:Class`` names are not listed)."""
    return (*CONTROLLERS, *_REGISTERED)


def _valid() -> str:
    return ", ".join(controller_names()) + ", or module:Class"


def resolve_controller(name: str) -> Callable[..., Any]:
    """The class or factory behind a controller name (built-in, registered or ``module:Class``);
    ScenarioError naming the problem otherwise (an unknown name, a module that does not import,
    a missing attribute)."""
    if not isinstance(name, str):
        raise ScenarioError(f"controller name must be a string, got {name!r}")
    if name in CONTROLLERS:
        return CONTROLLERS[name]
    if name in _REGISTERED:
        return _REGISTERED[name]
    module, sep, attr = name.partition(":")
    if not sep:
        raise ScenarioError(f"unknown controller {name!r}; valid: {_valid()}")
    if not module or not attr:
        raise ScenarioError(f"controller {name!r}: expected module:Class, e.g. examples.custom_pd:JointPD")
    try:
        obj = importlib.import_module(module)
    except ImportError as exc:
        raise ScenarioError(f"controller {name!r}: cannot import module {module!r} ({exc}); run from the folder "
                            f"that holds it or put it on PYTHONPATH") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ScenarioError(f"controller {name!r}: module {module!r} has no {attr!r}") from None
    if not callable(obj):
        raise ScenarioError(f"controller {name!r}: {attr!r} is not a class or a function")
    return obj


def check_controller_name(name: str) -> None:
    """Raise ScenarioError unless ``name`` names a controller (see :func:`resolve_controller`)."""
    resolve_controller(name)


def _call_factory(name: str, factory: Callable[..., Any], offered: dict[str, Any]):
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):
        return factory(**offered)
    params = sig.parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return factory(**offered)
    kwargs = {k: v for k, v in offered.items() if k in params}
    missing = [p.name for p in params.values() if p.default is inspect.Parameter.empty
               and p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
               and p.name not in kwargs]
    if missing:
        raise ScenarioError(f"controller {name!r}: its factory needs {', '.join(missing)}, which the loop does not "
                            f"give (it gives {', '.join(_FACTORY_ARGS)})")
    return factory(**kwargs)


def make_controller(name: str, *, arm, actuators, dt: float, preset: str = "paper-sim",
                    gains: Mapping[str, Any] | None = None, voltage_limit: float = 15.0) -> Controller:
    """The controller ``name`` with the gains of ``preset`` overridden by ``gains``.

    ``arm`` is the controller's nominal :class:`~hydroarm.arm.Arm` (no payload; a separate
    object from the plant's), ``actuators`` its nominal
    :class:`~hydroarm.actuators.ArmActuators`, ``dt`` the control period [s], ``voltage_limit``
    the valve saturation [V]. Raises :class:`~hydroarm.errors.ScenarioError` for an unknown name
    or preset (listing the valid ones) and :class:`~hydroarm.errors.ParameterError` for a bad
    gain (naming it and its value). A registered or ``module:Class`` name is built by its own
    factory (module docstring); the result must have ``dt``, ``reset`` and ``update``.
    """
    factory = resolve_controller(name)
    if preset not in _GAIN_PRESETS and not is_preset_file(preset):
        raise ScenarioError(f"unknown gain preset {preset!r}; valid presets: {', '.join(PRESETS)}")
    if name in CONTROLLERS:
        g = Gains.preset(preset, gains)
        return factory(arm, actuators, dt, g, voltage_limit=voltage_limit)
    offered = {"arm": arm, "actuators": actuators, "dt": dt, "gains": dict(gains or {}), "preset": preset,
               "voltage_limit": voltage_limit}
    ctrl = _call_factory(name, factory, offered)
    missing = [a for a in ("dt", "reset", "update") if not hasattr(ctrl, a)]
    if missing:
        raise ScenarioError(f"controller {name!r} built a {type(ctrl).__name__} without {', '.join(missing)} "
                            f"(see hydroarm.control.Controller)")
    return ctrl
