"""An arm's hydraulics as a TOML file: schema, loading, per-joint overrides, and the machine check.

Every value of the actuator layer lives in one file per arm (the paper's arm:
``urdf/hydroarm.hydraulics.toml``; values and sources in docs/parameters.md)::

    valve_dynamics = false          # static valves x_v = u (Eq. 14); true: Eq. 13 spools
    xi_floor_pressure = 1.0e4       # [Pa] Remark 2
    [supply]  supply_pressure, return_pressure                      [Pa]
    [fluid]   density, bulk_modulus, cavitation_pressure, cavitation_band
    [relief]  cracking_pressure, smoothing_band, gain
    [joint1], [joint2]   rotary vane actuators (y = q): displacement, lower_stop_deg, upper_stop_deg
    [joint3]             cylinder through the hinge of Eq. 3–4: bore_diameter, rod_diameter,
                         stroke, d0, d1, d2
    every joint: flow_gain, max_command, transition_pressure, spool_frequency_hz, spool_damping,
                 dead_volume_1, dead_volume_2, leakage (cross-port C_in), external_leakage_1,
                 external_leakage_2, viscous_friction, coulomb_friction, coulomb_velocity

The structure is the paper's: two rotary actuators and an elbow cylinder. Each field is
validated by :mod:`hydroarm.schema` (errors name the field, the value and the unit); a joint's
geometry and its valve's flow gain have no default, every other field defaults to the paper's
value. :func:`load_hydraulics` reads a file and applies overrides given as the same tables
(``{"joint3": {"flow_gain_scale": 1.3}}``: a key ``<field>_scale`` multiplies that field).

:func:`check_covers` is the machine check: each actuator's stroke must cover its joint's limits
(for the cylinder, the hinge law y(q3) of Eq. 3–4 monotone and y inside [0, stroke] over the
whole range). :func:`joint_figures` gives, per joint, the covered range, the largest unloaded
joint speed the valve gives at supply pressure, the largest torque and J_a over the range.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from hydroarm.actuators.base_actuator import actuator_force
from hydroarm.actuators.servo_valve import flow_1, flow_2

from hydroarm.errors import MachineError, ParameterError, ScenarioError
from hydroarm.schema import build, field, to_dict

__all__ = ["CylinderJoint", "Hydraulics", "JointFigures", "RotaryJoint", "check_covers", "hydraulics_dict",
           "joint_figures", "load_hydraulics", "read_hydraulics", "to_actuators"]

_CHAMBER_UNIT = "m³"
_LEAK_UNIT = "m³/(s·Pa)"


@dataclass(frozen=True)
class SupplySection:
    supply_pressure: float = field(100.0e5, gt=0.0, unit="Pa", doc="Ps, Table 4 (100 bar)")
    return_pressure: float = field(2.0e5, ge=0.0, unit="Pa", doc="Pr, Table 4 (2 bar)")


@dataclass(frozen=True)
class FluidSection:
    density: float = field(870.0, gt=0.0, unit="kg/m³", doc="ρ, Table 4")
    bulk_modulus: float = field(1.25e9, gt=0.0, unit="Pa", doc="effective β, Table 4")
    cavitation_pressure: float = field(0.0, ge=0.0, unit="Pa", doc="absolute cavitation floor")
    cavitation_band: float = field(2.0e5, gt=0.0, unit="Pa", doc="width above the floor")


@dataclass(frozen=True)
class ReliefSection:
    cracking_pressure: float = field(110.0e5, gt=0.0, unit="Pa", doc="10 % above Ps")
    smoothing_band: float = field(1.0e5, gt=0.0, unit="Pa", doc="C¹ opening band")
    gain: float = field(8.0e-10, gt=0.0, unit=_LEAK_UNIT, doc="flow per Pa once open")


@dataclass(frozen=True, kw_only=True)
class _Joint:
    """Fields every joint has: its servo valve, chambers, leakage and friction."""

    flow_gain: float = field(gt=0.0, unit="m³/(s·V·√Pa)", doc="lumped valve flow gain k_q (Sec. 4)")
    max_command: float = field(15.0, gt=0.0, unit="V", doc="command saturation (Sec. 4)")
    transition_pressure: float = field(5.0e5, gt=0.0, unit="Pa", doc="orifice laminar transition p_t")
    spool_frequency_hz: float = field(80.0, gt=0.0, unit="Hz", doc="spool natural frequency (Eq. 13)")
    spool_damping: float = field(0.7, gt=0.0, doc="spool damping ratio (Eq. 13)")
    dead_volume_1: float = field(1.2e-4, gt=0.0, unit=_CHAMBER_UNIT, doc="chamber 1 at its stop, hose included")
    dead_volume_2: float = field(1.2e-4, gt=0.0, unit=_CHAMBER_UNIT, doc="chamber 2 at its stop, hose included")
    external_leakage_1: float = field(0.0, ge=0.0, unit=_LEAK_UNIT, doc="chamber 1 to drain")
    external_leakage_2: float = field(0.0, ge=0.0, unit=_LEAK_UNIT, doc="chamber 2 to drain")


@dataclass(frozen=True, kw_only=True)
class RotaryJoint(_Joint):
    """A vane-type rotary actuator, y = q (J_a = 1)."""

    displacement: float = field(gt=0.0, unit="m³/rad", doc="D (Table 4: A_ij)")
    lower_stop_deg: float = field(unit="deg", doc="actuator stop where chamber 1 is at its dead volume")
    upper_stop_deg: float = field(unit="deg", doc="actuator stop where chamber 2 is at its dead volume")
    leakage: float = field(5.0e-13, ge=0.0, unit=_LEAK_UNIT, doc="cross-port leakage C_in")
    viscous_friction: float = field(5.0, ge=0.0, unit="N·m·s/rad", doc="b")
    coulomb_friction: float = field(10.0, ge=0.0, unit="N·m", doc="F_c")
    coulomb_velocity: float = field(0.05, gt=0.0, unit="rad/s", doc="tanh velocity scale v_c")


@dataclass(frozen=True, kw_only=True)
class CylinderJoint(_Joint):
    """A single-rod cylinder turning the joint through the hinge of Eq. 3–4."""

    bore_diameter: float = field(gt=0.0, unit="m", doc="Table 4: 44.2 mm")
    rod_diameter: float = field(gt=0.0, unit="m", doc="Table 4: 25 mm")
    stroke: float = field(gt=0.0, unit="m", doc="y ∈ [0, stroke]")
    d0: float = field(gt=0.0, unit="m", doc="pin-to-pin length fully retracted (y = 0)")
    d1: float = field(gt=0.0, unit="m", doc="joint axis to the cylinder's pin on the parent link")
    d2: float = field(gt=0.0, unit="m", doc="joint axis to the rod's pin on the child link")
    leakage: float = field(1.0e-13, ge=0.0, unit=_LEAK_UNIT, doc="cross-port leakage C_in across the piston")
    viscous_friction: float = field(1000.0, ge=0.0, unit="N·s/m", doc="b")
    coulomb_friction: float = field(150.0, ge=0.0, unit="N", doc="F_c")
    coulomb_velocity: float = field(5.0e-3, gt=0.0, unit="m/s", doc="tanh velocity scale v_c")


@dataclass(frozen=True)
class Hydraulics:
    """One arm's hydraulics file, validated."""

    joint1: RotaryJoint = field()
    joint2: RotaryJoint = field()
    joint3: CylinderJoint = field()
    valve_dynamics: bool = field(False, doc="second-order spools (Eq. 13) instead of x_v = u (Eq. 14)")
    xi_floor_pressure: float = field(1.0e4, gt=0.0, unit="Pa", doc="Remark 2: ξ_i >= k_q sqrt(this)")
    supply: SupplySection = field(default_factory=SupplySection)
    fluid: FluidSection = field(default_factory=FluidSection)
    relief: ReliefSection = field(default_factory=ReliefSection)


SECTIONS = ("supply", "fluid", "relief", "joint1", "joint2", "joint3")
_SECTION_TYPES = {"supply": SupplySection, "fluid": FluidSection, "relief": ReliefSection,
                  "joint1": RotaryJoint, "joint2": RotaryJoint, "joint3": CylinderJoint}


def read_hydraulics(path: str | Path) -> dict:
    """The raw tables of a hydraulics file (not yet validated)."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"hydraulics file {str(p)!r} does not exist")
    try:
        with p.open("rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: invalid TOML: {exc}") from None


def _numeric_fields(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls) if f.type in (float, "float")}


def apply_hydraulic_overrides(data: dict, overrides: dict | None, where: str) -> dict:
    """A copy of the file's tables with overrides applied; ``<field>_scale`` multiplies a field.

    ``overrides`` maps section names (``joint3``, ``fluid``, ...) to tables, or top-level keys
    (``valve_dynamics``) to values; ``where`` prefixes error messages (``plant``).
    """
    import copy

    out = copy.deepcopy(data)
    for section, table in (overrides or {}).items():
        if section not in _SECTION_TYPES:
            out[section] = table  # a top-level value; build() validates it
            continue
        if not isinstance(table, dict):
            raise ScenarioError(f"{where}.{section}: expected a table, got {table!r}")
        target = out.setdefault(section, {})
        if not isinstance(target, dict):
            raise ScenarioError(f"{where}.{section}: the hydraulics file gives a value, not a table")
        numeric = _numeric_fields(_SECTION_TYPES[section])
        scales = {}
        for key, value in table.items():
            if key.endswith("_scale") and key[: -len("_scale")] in numeric:
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0:
                    raise ScenarioError(f"{where}.{section}.{key}: must be a number > 0, got {value!r}")
                scales[key[: -len("_scale")]] = float(value)
            else:
                target[key] = value
        for key, scale in scales.items():
            base = target.get(key)
            if base is None:
                default = _default_of(_SECTION_TYPES[section], key)
                if default is None:
                    raise ScenarioError(f"{where}.{section}.{key}_scale: the hydraulics file gives no {key}")
                base = default
            if isinstance(base, bool) or not isinstance(base, (int, float)):
                raise ScenarioError(f"{where}.{section}.{key}: expected a number, got {base!r}")
            target[key] = base * scale
    return out


def _default_of(cls, name: str):
    for f in dataclasses.fields(cls):
        if f.name == name and f.default is not dataclasses.MISSING:
            return f.default
    return None


@functools.lru_cache(maxsize=32)
def _file(path: str, mtime_ns: int) -> tuple[dict, Hydraulics]:
    data = read_hydraulics(path)
    try:
        return data, build(Hydraulics, data)
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def load_hydraulics(path: str | Path, overrides: dict | None = None, where: str | None = None) -> Hydraulics:
    """The validated :class:`Hydraulics` of a file with overrides (see :func:`apply_hydraulic_overrides`).

    Errors name the file, or ``where`` and the dotted field for an override. A file is read and
    validated once per modification time.
    """
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"hydraulics file {str(p)!r} does not exist")
    data, h = _file(str(p), p.stat().st_mtime_ns)
    if not overrides:
        return h
    label = where or str(path)
    data = apply_hydraulic_overrides(data, overrides, label)
    try:
        return build(Hydraulics, data, where or "")
    except ScenarioError as exc:
        raise ScenarioError(f"{exc} (hydraulics {path})" if where else f"{path}: {exc}") from None


def hydraulics_dict(h: Hydraulics) -> dict:
    """The file's tables for ``h`` (every field, TOML-ready)."""
    return to_dict(h)


# ---------------------------------------------------------------------- to the actuator layer
def to_actuators(h: Hydraulics, source: str = "hydraulics"):
    """The :class:`~hydroarm.actuators.ArmActuators` of a validated file; a combination the
    components reject (rod wider than bore, a hinge that cannot close) raises naming ``source``."""
    from hydroarm.actuators.arm_actuators import ArmActuators
    from hydroarm.actuators.cylinder import Cylinder
    from hydroarm.actuators.fluid import Fluid
    from hydroarm.actuators.linkage import HingeLinkage
    from hydroarm.actuators.relief_valve import ReliefValve
    from hydroarm.actuators.rotary import RotaryActuator
    from hydroarm.actuators.servo_valve import ServoValve
    from hydroarm.actuators.supply import Supply

    def valve(j: _Joint) -> ServoValve:
        wv = 2.0 * math.pi * j.spool_frequency_hz if h.valve_dynamics else 0.0
        return ServoValve(flow_gain=j.flow_gain, max_command=j.max_command,
                          transition_pressure=j.transition_pressure, spool_natural_frequency=wv,
                          spool_damping=j.spool_damping)

    def chambers(j: _Joint) -> dict[str, float]:
        return dict(dead_volume_1=j.dead_volume_1, dead_volume_2=j.dead_volume_2, internal_leakage=j.leakage,
                    external_leakage_1=j.external_leakage_1, external_leakage_2=j.external_leakage_2,
                    viscous_friction=j.viscous_friction, coulomb_friction=j.coulomb_friction,
                    coulomb_velocity=j.coulomb_velocity)

    def rotary(j: RotaryJoint) -> RotaryActuator:
        return RotaryActuator(displacement=j.displacement, lower_limit=math.radians(j.lower_stop_deg),
                              upper_limit=math.radians(j.upper_stop_deg), **chambers(j))

    c = h.joint3
    try:
        return ArmActuators(
            supply=Supply(supply_pressure=h.supply.supply_pressure, return_pressure=h.supply.return_pressure),
            fluid=Fluid(density=h.fluid.density, bulk_modulus=h.fluid.bulk_modulus,
                        cavitation_pressure=h.fluid.cavitation_pressure, cavitation_band=h.fluid.cavitation_band),
            relief=ReliefValve(cracking_pressure=h.relief.cracking_pressure, smoothing_band=h.relief.smoothing_band,
                               gain=h.relief.gain),
            joint_1=rotary(h.joint1),
            joint_2=rotary(h.joint2),
            joint_3=Cylinder.from_diameters(c.bore_diameter, c.rod_diameter, stroke=c.stroke, **chambers(c)),
            linkage=HingeLinkage(d0=c.d0, d1=c.d1, d2=c.d2),
            valve_1=valve(h.joint1),
            valve_2=valve(h.joint2),
            valve_3=valve(c),
            xi_floor_pressure=h.xi_floor_pressure,
        )
    except ParameterError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


# ---------------------------------------------------------------------- the machine check
#: Tolerance [rad] on the covered range (the paper's hinge covers 10° … 160° to round-off).
COVER_TOLERANCE = 1e-9


def covered_ranges(acts) -> np.ndarray:
    """(3, 2) joint ranges [rad] each actuator's stroke covers: the rotary stops; for the
    cylinder, q3(y = stroke) … q3(y = 0) (the hinge law is monotone on 0 < q3 < π)."""
    lk = acts.linkage
    return np.array([[acts.joint_1.lower_limit, acts.joint_1.upper_limit],
                     [acts.joint_2.lower_limit, acts.joint_2.upper_limit],
                     [float(lk.joint_angle(acts.joint_3.stroke)), float(lk.joint_angle(0.0))]])


def _fmt(a: float, b: float) -> str:
    return f"{math.degrees(a):.2f}° … {math.degrees(b):.2f}°"


def check_covers(acts, lower, upper, source: str = "hydraulics") -> None:
    """Raise :class:`~hydroarm.errors.MachineError` (one line: the joint, its URDF limits, the
    covered range and the uncovered part) unless each actuator covers its joint's limits [rad]."""
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    cover = covered_ranges(acts)
    for i in range(3):
        lo, hi = lower[i], upper[i]
        what = "stops cover" if i < 2 else "stroke through the hinge covers"
        if i == 2 and not (0.0 < lo and hi < math.pi):
            bad = (lo, min(hi, 0.0)) if lo <= 0.0 else (max(lo, math.pi), hi)
            raise MachineError(
                f"joint 3: the hinge law y(q3) of Eq. 3–4 is monotone only on 0° < q3 < 180°, the URDF limits "
                f"are {_fmt(lo, hi)}: {_fmt(*bad)} uncovered ({source})")
        c_lo, c_hi = cover[i]
        gaps = []
        if lo < c_lo - COVER_TOLERANCE:
            gaps.append(_fmt(lo, min(c_lo, hi)))
        if hi > c_hi + COVER_TOLERANCE:
            gaps.append(_fmt(max(c_hi, lo), hi))
        if gaps:
            raise MachineError(
                f"joint {i + 1}: the actuator's {what} {_fmt(c_lo, c_hi)}, the URDF limits are "
                f"{_fmt(lo, hi)}: {' and '.join(gaps)} uncovered ({source})")


# ---------------------------------------------------------------------- figures of a machine
@dataclass(frozen=True)
class JointFigures:
    """What one joint's actuator can do over the joint's range [lower, upper]."""

    covered: tuple[float, float]  # [rad] the joint range the actuator's stroke covers
    max_speed: float  # [rad/s] largest unloaded joint speed at full command, supply pressure
    max_torque: float  # [N·m] largest stall torque: (A1 Ps − A2 Pr or A2 Ps − A1 Pr) max |J_a|
    ja_range: tuple[float, float]  # [1 or m/rad] min and max of J_a over the range


def unloaded_actuator_speeds(a1: float, a2: float, kq: float, umax: float, ps: float, pr: float,
                             pt: float) -> tuple[float, float]:
    """(extending, retracting) |ẏ| with no load (A1 P1 = A2 P2), the valve fully open and no
    leakage, through the valve's own flow law (Eq. 11–12, metering edges with transition
    pressure ``pt``).

    Extending: A1 ẏ = Q1 = k u sqrt(Ps − P1) and A2 ẏ = Q2 = k u sqrt(P2 − Pr); with r = A1/A2 and
    P2 = r P1 the turbulent law gives P1 = (Ps + r² Pr)/(1 + r³). Retracting swaps the roles:
    P2 = r (r² Ps + Pr)/(1 + r³), A2 |ẏ| = |Q2|. (The regularised root equals the turbulent one
    there: both drops are far above ``pt`` on any practical machine.)
    """
    r = a1 / a2
    p1 = (ps + r * r * pr) / (1.0 + r**3)
    extend = flow_1(umax, p1, ps, pr, kq, pt) / a1
    p2 = r * (r * r * ps + pr) / (1.0 + r**3)
    retract = -flow_2(-umax, p2, ps, pr, kq, pt) / a2
    return extend, retract


def joint_figures(acts, lower, upper, samples: int = 2001) -> list[JointFigures]:
    """:class:`JointFigures` of each joint over the joint limits [rad] (J_a sampled densely)."""
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    ps, pr = acts.supply.supply_pressure, acts.supply.return_pressure
    cover = covered_ranges(acts)
    out = []
    for i, (act, valve) in enumerate(zip(acts.actuators, acts.valves, strict=True)):
        if i < 2:
            ja = np.ones(2)
        else:
            ja = np.asarray(acts.linkage.jacobian(np.linspace(lower[i], upper[i], samples)))
        a1, a2 = act.area_1, act.area_2
        speed = max(unloaded_actuator_speeds(a1, a2, valve.flow_gain, valve.max_command, ps, pr,
                                             valve.transition_pressure))
        arm = np.abs(ja)
        force = max(actuator_force(a1, ps, a2, pr), -actuator_force(a1, pr, a2, ps))  # Eq. 8 at stall
        out.append(JointFigures(covered=(float(cover[i, 0]), float(cover[i, 1])),
                                max_speed=float(speed / arm.min()) if arm.min() > 0.0 else math.inf,
                                max_torque=float(force * arm.max()),
                                ja_range=(float(ja.min()), float(ja.max()))))
    return out


def overrides_keys() -> dict[str, Any]:
    """The sections and fields an override may name (for error messages and docs)."""
    return {s: [f.name for f in dataclasses.fields(t)] for s, t in _SECTION_TYPES.items()}
