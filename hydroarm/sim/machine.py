"""A machine is an arm (URDF) and its hydraulics (a TOML file): resolved, overridden, checked.

A scenario has two machines: the plant's (``[plant]``, with ``[arm]`` as the older spelling of its
URDF and its mass error) and the controller's nominal model (``[controller]``). Each names a
URDF and optionally a hydraulics file, and may override any hydraulic value per joint::

    [plant]
    urdf = "my_arm.urdf"
    hydraulics = "my_arm.hydraulics.toml"   # default: beside the URDF, else the paper's
    joint3 = { flow_gain_scale = 1.3 }       # any field of the file; <field>_scale multiplies
    fluid = { bulk_modulus = 0.9e9 }

The hydraulics of a URDF are, in order: the file named; ``<urdf stem>.hydraulics.toml`` beside
the URDF; the shipped variant's (:data:`hydroarm.urdf.HYDRAULICS`); the paper's, with a notice
on stderr (once per URDF). Loading a machine runs the machine check
(:func:`hydroarm.actuators.hydraulics.check_covers`): an actuator that cannot reach its joint's
URDF limits is a :class:`~hydroarm.errors.MachineError` naming the joint and the uncovered range.

The plant's older keys act on top of the per-joint values, as before: ``plant.flow_gain_scale``
(every valve), ``plant.bulk_modulus_scale``, ``plant.supply_bar`` (the relief keeps the file's
ratio to the supply pressure) and ``plant.valve_dynamics``. :func:`resolved_scenario` folds all
of it into absolute values, the record a result saves.
"""

from __future__ import annotations

import dataclasses
import functools
import sys
from dataclasses import dataclass
from pathlib import Path

from hydroarm.actuators.hydraulics import (
    SECTIONS,
    Hydraulics,
    check_covers,
    hydraulics_dict,
    load_hydraulics,
    to_actuators,
)
from hydroarm.errors import ScenarioError

__all__ = ["Machine", "controller_machine", "hydraulics_for", "load_machine", "plant_machine",
           "resolve_urdf", "resolved_scenario"]

_NOTIFIED: set[str] = set()


def resolve_urdf(name: str) -> Path:
    """A shipped URDF name (``hydroarm.urdf``) or a path."""
    from hydroarm import urdf

    if name in urdf.VARIANTS:
        return urdf.path(name)
    p = Path(name).expanduser()
    if not p.is_file():
        raise ScenarioError(f"URDF {name!r} is neither a shipped variant ({', '.join(urdf.VARIANTS)}) nor a file")
    return p


def hydraulics_for(urdf_name: str, hydraulics: str = "", notify: bool = True) -> tuple[Path, str]:
    """(path, name to record) of the hydraulics file of a URDF (order in the module docstring)."""
    from hydroarm import urdf

    if hydraulics:
        if hydraulics in set(urdf.HYDRAULICS.values()):
            return urdf.hydraulics_path(hydraulics), hydraulics
        p = Path(hydraulics).expanduser()
        if not p.is_file():
            raise ScenarioError(f"hydraulics file {hydraulics!r} is neither shipped "
                                f"({', '.join(sorted(set(urdf.HYDRAULICS.values())))}) nor a file")
        return p, str(p.resolve())
    if urdf_name in urdf.VARIANTS:
        name = urdf.HYDRAULICS[urdf_name]
        return urdf.hydraulics_path(name), name
    u = resolve_urdf(urdf_name)
    beside = u.with_name(u.stem + ".hydraulics.toml")
    if beside.is_file():
        return beside, str(beside.resolve())
    if u.name in urdf.VARIANTS and u.resolve() == urdf.path(u.name):  # a shipped variant by its path
        name = urdf.HYDRAULICS[u.name]
        return urdf.hydraulics_path(name), name
    key = str(u.resolve())
    if notify and key not in _NOTIFIED:
        _NOTIFIED.add(key)
        print(f"hydroarm: {u} has no hydraulics file ({beside.name} beside it); using the paper's "
              f"({urdf.PAPER_HYDRAULICS})", file=sys.stderr)
    return urdf.hydraulics_path(urdf.PAPER_HYDRAULICS), urdf.PAPER_HYDRAULICS


@dataclass(frozen=True)
class Machine:
    """An arm with its actuators, and where both came from."""

    arm: object  # hydroarm.arm.Arm (None when loaded with_arm=False)
    actuators: object  # hydroarm.actuators.ArmActuators
    hydraulics: Hydraulics  # the resolved values
    urdf_name: str
    hydraulics_name: str


@functools.lru_cache(maxsize=32)
def _limits(path: str, mtime_ns: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    from hydroarm.arm import load_arm

    arm = load_arm(path)
    return tuple(arm.lower_limits), tuple(arm.upper_limits)


def load_machine(urdf_name: str, hydraulics: str = "", overrides: dict | None = None, where: str = "plant",
                 payload_kg: float = 0.0, adjust=None, with_arm: bool = True) -> Machine:
    """Load a URDF and its hydraulics with overrides (tables of the file), check they fit.

    ``adjust(h) -> h`` may change the validated :class:`Hydraulics` before the actuators are
    built (the plant's older scale keys). Errors name ``where`` (``plant``, ``controller``).
    ``with_arm=False`` checks against the URDF's limits without building the arm (``arm`` None).
    """
    from hydroarm.arm import load_arm

    path, name = hydraulics_for(urdf_name, hydraulics)
    h = load_hydraulics(path, overrides, where if overrides else None)
    if adjust is not None:
        h = adjust(h)
    acts = to_actuators(h, f"{where}: hydraulics {name}")
    u = resolve_urdf(urdf_name)
    if with_arm:
        arm = load_arm(u, payload_kg=payload_kg)
        lower, upper = arm.lower_limits, arm.upper_limits
    else:
        arm = None
        lower, upper = _limits(str(u.resolve()), u.stat().st_mtime_ns)
    check_covers(acts, lower, upper, f"{where}: URDF {urdf_name}, hydraulics {name}")
    from hydroarm import urdf

    recorded = urdf_name if urdf_name in urdf.VARIANTS else str(u.resolve())  # a record that reloads anywhere
    return Machine(arm, acts, h, recorded, name)


def _overrides(section) -> dict:
    out = {s: dict(getattr(section, s)) for s in SECTIONS if getattr(section, s)}
    return out


def _plant_adjust(pl):
    def adjust(h: Hydraulics) -> Hydraulics:
        rep = dataclasses.replace
        if pl.valve_dynamics is not None:
            h = rep(h, valve_dynamics=pl.valve_dynamics)
        if pl.bulk_modulus_scale != 1.0:
            h = rep(h, fluid=rep(h.fluid, bulk_modulus=h.fluid.bulk_modulus * pl.bulk_modulus_scale))
        if pl.flow_gain_scale != 1.0:
            h = rep(h, **{j: rep(getattr(h, j), flow_gain=getattr(h, j).flow_gain * pl.flow_gain_scale)
                          for j in ("joint1", "joint2", "joint3")})
        if pl.supply_bar is not None:
            ps = pl.supply_bar * 1e5
            ratio = ps / h.supply.supply_pressure
            h = rep(h, supply=rep(h.supply, supply_pressure=ps),
                    relief=rep(h.relief, cracking_pressure=h.relief.cracking_pressure * ratio))
        return h
    return adjust


def plant_urdf(sc) -> str:
    """The plant's URDF name: ``plant.urdf``, else the older ``arm.urdf``."""
    return sc.plant.urdf or sc.arm.urdf


def plant_machine(sc, payload_kg: float | None = None, with_arm: bool = True) -> Machine:
    """The plant's machine of a scenario (before the arm's mass error, which the plant applies)."""
    pl = sc.plant
    kg = sc.payload.masses[0] if payload_kg is None else payload_kg
    return load_machine(plant_urdf(sc), pl.hydraulics, _overrides(pl), "plant", kg, _plant_adjust(pl), with_arm)


def controller_machine(sc, with_arm: bool = True) -> Machine:
    """The controller's nominal machine of a scenario (no payload)."""
    c = sc.controller
    ov = _overrides(c)
    if c.xi_floor_pressure is not None:
        ov["xi_floor_pressure"] = c.xi_floor_pressure
    return load_machine(c.urdf, c.hydraulics, ov, "controller", with_arm=with_arm)


def _tables(h: Hydraulics) -> dict:
    d = hydraulics_dict(h)
    return {s: d[s] for s in SECTIONS}


def resolved_scenario(sc, plant: Machine | None = None, controller: Machine | None = None):
    """The scenario with both machines written out in full: URDF and hydraulics names, every
    hydraulic value as an absolute override, the older scale keys folded in. Loading it builds
    the same plant and controller model even if the hydraulics files change later."""
    pm = plant or plant_machine(sc, with_arm=False)
    cm = controller or controller_machine(sc, with_arm=False)
    rep = dataclasses.replace
    pl = rep(sc.plant, urdf=pm.urdf_name, hydraulics=pm.hydraulics_name, valve_dynamics=pm.hydraulics.valve_dynamics,
             supply_bar=None, flow_gain_scale=1.0, bulk_modulus_scale=1.0, **_tables(pm.hydraulics))
    ctrl = rep(sc.controller, urdf=cm.urdf_name, hydraulics=cm.hydraulics_name,
               xi_floor_pressure=cm.hydraulics.xi_floor_pressure, **_tables(cm.hydraulics))
    return rep(sc, arm=rep(sc.arm, urdf=pm.urdf_name), plant=pl, controller=ctrl)
