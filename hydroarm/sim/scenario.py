"""Scenario files: one TOML describes a simulation run; validated before the run starts.

``load_scenario(name_or_path, overrides=None)`` reads a built-in scenario (``hydroarm/scenarios/
<name>.toml``) or a TOML file, applies dotted-key overrides, and validates every field: errors
name the dotted path and the bad value (an unknown controller, a dt_control that is not a
multiple of dt_plant, a negative mass, a payload schedule out of order, an unreachable
task-space reference). ``Scenario.to_toml()`` writes back the exact scenario a result came from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydroarm.errors import ScenarioError
from hydroarm.schema import apply_overrides, build, field, to_dict

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

__all__ = ["ArmSection", "ControllerSection", "InitialState", "PayloadSchedule", "PlantSection", "ReferenceSection",
           "Scenario", "SensorSection", "builtin_scenarios", "load_scenario"]

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
REFERENCE_TYPES = ("joint-sine", "joint-step", "joint-sawtooth", "task-ellipse", "task-printed")


@dataclass(frozen=True)
class ArmSection:
    """The plant's rigid arm."""

    urdf: str = field("hydroarm.urdf", doc="shipped URDF name (hydroarm.urdf, ...) or a path")
    mass_scale: float = field(1.0, gt=0.0, doc="plant link masses and inertias × this (model error)")


@dataclass(frozen=True)
class PlantSection:
    """The plant's hydraulics (differences from the nominal parameters the controller uses)."""

    bulk_modulus_scale: float = field(1.0, gt=0.0, doc="plant β × this (model error)")
    flow_gain_scale: float = field(1.0, gt=0.0, doc="plant valve k_q × this (model error)")
    supply_bar: float = field(100.0, gt=0.0, unit="bar", doc="supply pressure Ps (Table 4)")
    valve_dynamics: bool = field(False, doc="second-order spool dynamics instead of x_v ∝ u")
    joint_friction: tuple[float, ...] = field((0.0, 0.0, 0.0), length=3, ge=0.0, unit="N·m·s/rad",
                                              doc="extra viscous joint friction of the plant")


@dataclass(frozen=True)
class InitialState:
    q: tuple[float, ...] = field((0.1, 0.6, 0.8), length=3, unit="rad", doc="Sec. 4: q(0)")
    qd: tuple[float, ...] = field((0.0, 0.0, 0.0), length=3, unit="rad/s")


@dataclass(frozen=True)
class PayloadSchedule:
    """Payload mass at the end effector, piecewise constant: masses[i] from times[i] on."""

    times: tuple[float, ...] = field((0.0,), ge=0.0, unit="s")
    masses: tuple[float, ...] = field((0.0,), ge=0.0, unit="kg")

    def __post_init__(self) -> None:
        if len(self.times) != len(self.masses) or not self.times:
            raise ScenarioError(f"payload: times and masses need the same non-zero length, got "
                                f"{len(self.times)} times and {len(self.masses)} masses")
        if self.times[0] != 0.0:
            raise ScenarioError(f"payload.times[0] must be 0 [s], got {self.times[0]:g}")
        for i in range(1, len(self.times)):
            if self.times[i] <= self.times[i - 1]:
                raise ScenarioError(f"payload.times out of order: times[{i}] = {self.times[i]:g} [s] is not after "
                                    f"times[{i - 1}] = {self.times[i - 1]:g} [s]")

    def mass_at(self, t: float) -> float:
        """Payload [kg] at time t [s]."""
        m = self.masses[0]
        for ti, mi in zip(self.times, self.masses):
            if t >= ti:
                m = mi
        return m


@dataclass(frozen=True)
class ReferenceSection:
    """The desired trajectory (see hydroarm.sim.reference for each type's formula)."""

    type: str = field("joint-sine", choices=REFERENCE_TYPES)
    amplitude_deg: tuple[float, ...] = field((60.0, 40.0, 60.0), length=3, unit="deg")
    offset_deg: tuple[float, ...] = field((0.0, 60.0, 90.0), length=3, unit="deg")
    phase_rad: tuple[float, ...] = field((-math.pi / 2,) * 3, length=3, unit="rad")
    period: float = field(10.0, gt=0.0, unit="s")
    blend: float = field(0.5, gt=0.0, unit="s", doc="joint-sawtooth corner / joint-step transition time")
    step_times: tuple[float, ...] = field((0.0,), ge=0.0, unit="s", doc="joint-step: switching times")
    step_targets_deg: tuple[tuple[float, ...], ...] = field(((0.0, 30.0, 40.0),), unit="deg",
                                                            doc="joint-step: one target per time")
    center: tuple[float, ...] = field((0.3, 0.0, 0.55), length=3, unit="m", doc="task-*: path centre")
    semi_axes: tuple[float, ...] = field((0.1, 0.2), length=2, unit="m", doc="task-*: x and y amplitudes")
    z_slope: float = field(0.1, doc="task-*: Pz = cz + z_slope·(Px + Py)")

    def __post_init__(self) -> None:
        if self.type == "joint-step":
            if len(self.step_times) != len(self.step_targets_deg):
                raise ScenarioError(f"reference: {len(self.step_times)} step_times but "
                                    f"{len(self.step_targets_deg)} step_targets_deg")
            for i, tgt in enumerate(self.step_targets_deg):
                if len(tgt) != 3:
                    raise ScenarioError(f"reference.step_targets_deg[{i}]: expected 3 angles, got {list(tgt)!r}")
            if any(b <= a for a, b in zip(self.step_times, self.step_times[1:])):
                raise ScenarioError(f"reference.step_times out of order: {list(self.step_times)!r}")


@dataclass(frozen=True)
class ControllerSection:
    name: str = field("afbsmc", doc="controller: built-in (hydroarm.control.CONTROLLERS), registered, or module:Class")
    preset: str = field("hydroarm", doc="gain preset: paper-sim, paper-exp, hydroarm (docs/parameters.md)")
    gains: dict = field(default_factory=dict, doc="gain overrides, e.g. lambda = [60, 60, 50]")
    urdf: str = field("hydroarm.urdf", doc="the controller's nominal arm model (no payload)")
    voltage_limit: float = field(15.0, gt=0.0, unit="V", doc="valve command saturation (Sec. 4)")


@dataclass(frozen=True)
class SensorSection:
    """Measurement model: noise, encoder quantisation, velocity source (seeded)."""

    angle_noise_rad: float = field(1e-4, ge=0.0, unit="rad", doc="white noise std on joint angles")
    velocity_noise_rad_s: float = field(1e-3, ge=0.0, unit="rad/s", doc="white noise std on measured velocity")
    pressure_noise_Pa: float = field(2e4, ge=0.0, unit="Pa", doc="white noise std on chamber pressures")
    encoder_ppr: int = field(0, ge=0, doc="encoder pulses/rev (0: no quantisation); E40H6-5000: 5000")
    encoder_decoding: int = field(4, choices=None, ge=1, le=4, doc="quadrature decoding factor")
    velocity: str = field("measured", choices=("measured", "filtered-difference"))
    velocity_cutoff_hz: float = field(40.0, gt=0.0, unit="Hz", doc="filtered-difference low-pass cutoff")


@dataclass(frozen=True)
class Scenario:
    """One simulation run, fully described."""

    name: str = field("custom")
    description: str = field("")
    duration: float = field(20.0, gt=0.0, unit="s")
    dt_plant: float = field(1e-4, gt=0.0, le=1e-2, unit="s", doc="RK4 step (paper: 1e-4)")
    dt_control: float = field(1e-3, gt=0.0, unit="s", doc="controller period, ZOH (rig: 1e-3)")
    control_rate_note: str = field("", doc="why this control rate")
    seed: int = field(0, ge=0)
    arm: ArmSection = field(default_factory=ArmSection)
    plant: PlantSection = field(default_factory=PlantSection)
    initial: InitialState = field(default_factory=InitialState)
    payload: PayloadSchedule = field(default_factory=PayloadSchedule)
    reference: ReferenceSection = field(default_factory=ReferenceSection)
    controller: ControllerSection = field(default_factory=ControllerSection)
    sensors: SensorSection = field(default_factory=SensorSection)

    def __post_init__(self) -> None:
        ratio = self.dt_control / self.dt_plant
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ScenarioError(f"dt_control = {self.dt_control:g} [s] is not a multiple of dt_plant = "
                                f"{self.dt_plant:g} [s]")
        steps = self.duration / self.dt_control
        if abs(steps - round(steps)) > 1e-6:
            raise ScenarioError(f"duration = {self.duration:g} [s] is not a multiple of dt_control = "
                                f"{self.dt_control:g} [s]")
        for i, t in enumerate(self.payload.times):
            k = t / self.dt_control
            if abs(k - round(k)) > 1e-6:
                raise ScenarioError(f"payload.times[{i}] = {t:g} [s] is not on the control grid "
                                    f"(dt_control = {self.dt_control:g} [s])")

    @property
    def substeps(self) -> int:
        """Plant steps per control period."""
        return int(round(self.dt_control / self.dt_plant))

    @property
    def n_control(self) -> int:
        """Control samples in the run."""
        return int(round(self.duration / self.dt_control))

    def to_dict(self) -> dict:
        return to_dict(self)

    def to_toml(self) -> str:
        """The scenario as TOML text that :func:`load_scenario` reads back to an equal Scenario."""
        return _dump_toml(self.to_dict())


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def _dump_toml(d: dict, prefix: str = "") -> str:
    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in tables:
        name = f"{prefix}{k}"
        out += f"\n[{name}]\n" + _dump_toml(v, name + ".")
    return out


def builtin_scenarios() -> dict[str, str]:
    """Built-in scenario names and their one-line descriptions."""
    out = {}
    for p in sorted(SCENARIO_DIR.glob("*.toml")):
        with p.open("rb") as f:
            out[p.stem] = tomllib.load(f).get("description", "")
    return out


def _read(name_or_path: str | Path) -> tuple[dict, str]:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario file {str(p)!r} does not exist")
        source = str(p)
    else:
        p = SCENARIO_DIR / f"{name_or_path}.toml"
        if not p.is_file():
            names = ", ".join(builtin_scenarios())
            raise ScenarioError(f"unknown scenario {str(name_or_path)!r}; built-in scenarios: {names}")
        source = p.stem
    try:
        with p.open("rb") as f:
            return tomllib.load(f), source
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: invalid TOML: {exc}") from None


def load_scenario(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """A validated :class:`Scenario` from a built-in name or a TOML path, with dotted overrides."""
    data, _ = _read(name_or_path)
    data = apply_overrides(data, overrides)
    scenario = build(Scenario, data)
    _validate_semantics(scenario)
    return scenario


def _validate_semantics(sc: Scenario) -> None:
    """Checks that need other layers: controller name, URDF, reachability of the reference."""
    from hydroarm import control

    try:
        control.resolve_controller(sc.controller.name)  # built-in, registered or module:Class
    except ScenarioError as exc:
        raise ScenarioError(f"controller.name: {exc}") from None
    presets = getattr(control, "PRESETS", None)
    if presets is not None and sc.controller.preset not in presets:
        raise ScenarioError(f"controller.preset: unknown preset {sc.controller.preset!r}; "
                            f"valid: {', '.join(sorted(presets))}")
    if sc.reference.type.startswith("task-"):
        _check_task_reachable(sc)


def _check_task_reachable(sc: Scenario) -> None:
    """Every point of a task-space path must be reachable within the joint limits (sampled)."""
    import numpy as np

    from hydroarm.arm import load_arm
    from hydroarm.errors import ReachabilityError
    from hydroarm.sim.reference import task_path
    from hydroarm.sim.simulate import resolve_urdf

    arm = load_arm(resolve_urdf(sc.arm.urdf))
    t = np.linspace(0.0, min(sc.duration, sc.reference.period), 97)
    p, _, _ = task_path(sc.reference, t)
    q = np.asarray(sc.initial.q, float)
    for ti, pi in zip(t, p):
        try:
            q = arm.ik(pi, q0=q)
        except ReachabilityError as exc:
            raise ScenarioError(f"reference: the {sc.reference.type} path is unreachable at t = {ti:.3f} [s]: "
                                f"{exc}") from None
