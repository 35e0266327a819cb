"""Scenario files: one TOML describes a simulation run; validated before the run starts.

``load_scenario(name_or_path, overrides=None)`` reads a built-in scenario (``hydroarm/scenarios/
<name>.toml``) or a TOML file, applies dotted-key overrides, and validates every field: errors
name the dotted path and the bad value (an unknown controller, a dt_control that is not a
multiple of dt_plant, a negative mass, a payload schedule out of order, an unreachable
task-space reference). ``Scenario.to_toml()`` writes back the exact scenario a result came from.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydroarm.errors import ScenarioError
from hydroarm.schema import apply_overrides, build, field, to_dict
from hydroarm.sim.plant import DEFAULT_ATOL, DEFAULT_RTOL, INTEGRATORS

__all__ = ["ArmSection", "ControllerSection", "InitialState", "IntegratorSection", "MetricsSection", "PayloadSchedule",
           "PlantSection",
           "ReferenceSection", "Scenario", "SensorSection", "builtin_scenarios", "load_scenario"]

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
REFERENCE_TYPES = ("joint-sine", "joint-step", "joint-sawtooth", "joint-chirp", "joint-multisine", "table",
                   "task-ellipse", "task-printed", "user")


_HYD_DOC = "overrides of the hydraulics file's [{0}] table, e.g. {{ flow_gain_scale = 1.3 }} (hydroarm.sim.machine)"


@dataclass(frozen=True)
class ArmSection:
    """The plant's rigid arm: its mass error (and ``urdf``, the older spelling of plant.urdf)."""

    urdf: str = field("hydroarm.urdf", doc="the plant's URDF when plant.urdf is empty (shipped name or path)")
    mass_scale: float = field(1.0, gt=0.0, doc="plant link masses and inertias × this (model error)")


@dataclass(frozen=True)
class PlantSection:
    """The plant's machine: its URDF and hydraulics file, per-joint overrides, and model errors."""

    urdf: str = field("", doc="the plant's URDF (shipped name or path); empty: arm.urdf")
    hydraulics: str = field("", doc="hydraulics file; empty: <urdf stem>.hydraulics.toml beside the URDF, "
                                    "else the shipped variant's, else the paper's")
    bulk_modulus_scale: float = field(1.0, gt=0.0, doc="plant β × this (model error)")
    flow_gain_scale: float = field(1.0, gt=0.0, doc="every plant valve's k_q × this (model error)")
    supply_bar: float | None = field(None, gt=0.0, unit="bar",
                                     doc="supply pressure Ps (the relief keeps its ratio to Ps); none: the file's")
    valve_dynamics: bool | None = field(None, doc="second-order spool dynamics instead of x_v ∝ u; none: the file's")
    joint_friction: tuple[float, ...] = field((0.0, 0.0, 0.0), length=3, ge=0.0, unit="N·m·s/rad",
                                              doc="extra viscous joint friction of the plant")
    supply: dict = field(default_factory=dict, doc=_HYD_DOC.format("supply"))
    fluid: dict = field(default_factory=dict, doc=_HYD_DOC.format("fluid"))
    relief: dict = field(default_factory=dict, doc=_HYD_DOC.format("relief"))
    joint1: dict = field(default_factory=dict, doc=_HYD_DOC.format("joint1"))
    joint2: dict = field(default_factory=dict, doc=_HYD_DOC.format("joint2"))
    joint3: dict = field(default_factory=dict, doc=_HYD_DOC.format("joint3"))


@dataclass(frozen=True)
class IntegratorSection:
    """How the plant is integrated over each control period (docs/integration.md). The
    tolerances apply to the error-controlled methods only; rk4 steps dt_plant."""

    method: str = field("rk4", choices=INTEGRATORS,
                        doc="rk4: classic RK4 at dt_plant (the paper); vern7, dop853, dopri5, bs3: error-controlled,"
                            " per hold")
    rtol: float = field(DEFAULT_RTOL, gt=0.0, lt=1.0, doc="relative tolerance")
    atol_angle_rad: float = field(DEFAULT_ATOL["angle"], gt=0.0, unit="rad", doc="absolute tolerance, joint angles")
    atol_velocity_rad_s: float = field(DEFAULT_ATOL["velocity"], gt=0.0, unit="rad/s",
                                       doc="absolute tolerance, joint velocities")
    atol_pressure_Pa: float = field(DEFAULT_ATOL["pressure"], gt=0.0, unit="Pa",
                                    doc="absolute tolerance, chamber pressures")
    atol_spool_V: float = field(DEFAULT_ATOL["spool"], gt=0.0, unit="V",
                                doc="absolute tolerance, spool positions (× ω_v on their rates)")
    max_step: float = field(1e-3, gt=0.0, unit="s", doc="largest step (a step never crosses a control sample)")
    stop_events: bool = field(True, doc="locate end-stop contacts (and turns inside a stop) instead of stepping across")
    step_controller: str = field("pi", choices=("pi", "elementary"), doc="step-size controller")

    @property
    def atol(self) -> dict:
        """Absolute tolerances per state kind, as :meth:`hydroarm.sim.plant.Plant.set_integrator` takes them."""
        return {"angle": self.atol_angle_rad, "velocity": self.atol_velocity_rad_s,
                "pressure": self.atol_pressure_Pa, "spool": self.atol_spool_V}


@dataclass(frozen=True)
class InitialState:
    """Where the arm starts: at ``q``, ``qd`` (``start = "state"``) or at rest on q_d(0)
    (``start = "reference"``: no reaching phase; ``q`` and ``qd`` are then not used)."""

    start: str = field("state", choices=("state", "reference"), doc="state: q, qd below; reference: q_d(0), at rest")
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
        for ti, mi in zip(self.times, self.masses, strict=True):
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
    chirp_f0_hz: tuple[float, ...] = field((0.05, 0.05, 0.05), length=3, ge=0.0, unit="Hz",
                                           doc="joint-chirp: frequency at t = 0")
    chirp_f1_hz: tuple[float, ...] = field((1.0, 1.0, 1.0), length=3, ge=0.0, unit="Hz",
                                           doc="joint-chirp: frequency at the end of the sweep")
    chirp_time: float = field(10.0, gt=0.0, unit="s", doc="joint-chirp: sweep duration (then held at f1)")
    chirp_sweep: str = field("linear", choices=("linear", "exponential"), doc="joint-chirp: frequency law")
    multisine_hz: tuple[tuple[float, ...], ...] = field(((0.1, 0.3, 0.7),) * 3, unit="Hz",
                                                        doc="joint-multisine: component frequencies, per joint")
    multisine_deg: tuple[tuple[float, ...], ...] = field(((10.0, 5.0, 2.0),) * 3, unit="deg",
                                                         doc="joint-multisine: component amplitudes, per joint")
    multisine_phase_rad: tuple[tuple[float, ...], ...] = field((), unit="rad",
                                                               doc="joint-multisine: phases per joint ([]: Schroeder)")
    table_file: str = field("", doc="table: CSV of t,q1,q2,q3 [rad], t,q1_deg,q2_deg,q3_deg or t,x,y,z [m]")
    table_spline: str = field("not-a-knot", choices=("not-a-knot", "clamped", "natural"),
                              doc="table: cubic spline end condition (clamped: at rest at both ends)")
    source: str = field("", doc="user: the Python callable given to simulate(reference=...)")

    def __post_init__(self) -> None:
        if self.type == "joint-chirp" and self.chirp_sweep == "exponential":
            for j, (a, b) in enumerate(zip(self.chirp_f0_hz, self.chirp_f1_hz, strict=True)):
                if not (a > 0.0 and b > 0.0):
                    raise ScenarioError(f"reference: an exponential chirp needs chirp_f0_hz and chirp_f1_hz > 0 [Hz], "
                                        f"joint {j + 1} has {a:g} and {b:g}")
        if self.type == "joint-multisine":
            self._check_multisine()
        if self.type == "table" and not self.table_file:
            raise ScenarioError("reference.table_file: a table reference needs a CSV file")
        if self.type == "joint-step":
            if len(self.step_times) != len(self.step_targets_deg):
                raise ScenarioError(f"reference: {len(self.step_times)} step_times but "
                                    f"{len(self.step_targets_deg)} step_targets_deg")
            for i, tgt in enumerate(self.step_targets_deg):
                if len(tgt) != 3:
                    raise ScenarioError(f"reference.step_targets_deg[{i}]: expected 3 angles, got {list(tgt)!r}")
            if any(b <= a for a, b in itertools.pairwise(self.step_times)):
                raise ScenarioError(f"reference.step_times out of order: {list(self.step_times)!r}")

    def _check_multisine(self) -> None:
        hz, deg, ph = self.multisine_hz, self.multisine_deg, self.multisine_phase_rad
        for key, val in (("multisine_hz", hz), ("multisine_deg", deg)) + ((("multisine_phase_rad", ph),) if ph else ()):
            if len(val) != 3:
                raise ScenarioError(f"reference.{key}: expected one list per joint (3), got {len(val)}")
        for j in range(3):
            if len(deg[j]) != len(hz[j]) or (ph and len(ph[j]) != len(hz[j])):
                raise ScenarioError(f"reference: joint {j + 1} has {len(hz[j])} multisine_hz but {len(deg[j])} "
                                    f"multisine_deg" + (f" and {len(ph[j])} multisine_phase_rad" if ph else ""))
            for k, f in enumerate(hz[j]):
                if not f > 0.0:
                    raise ScenarioError(f"reference.multisine_hz[{j}][{k}]: must be > 0 [Hz], got {f:g}")


@dataclass(frozen=True)
class MetricsSection:
    """What the metrics report besides the whole run (hydroarm.sim.metrics)."""

    window: tuple[float, ...] = field((), ge=0.0, unit="s",
                                      doc="[t0, t1] or [t0] (to the end): errors also inside this window")

    def __post_init__(self) -> None:
        if len(self.window) > 2:
            raise ScenarioError(f"metrics.window: expected [t0] or [t0, t1] [s], got {list(self.window)!r}")
        if len(self.window) == 2 and not self.window[1] > self.window[0]:
            raise ScenarioError(f"metrics.window: t1 = {self.window[1]:g} [s] must be after "
                                f"t0 = {self.window[0]:g} [s]")


@dataclass(frozen=True)
class ControllerSection:
    """The controller and its nominal machine (URDF without payload, hydraulics, overrides)."""

    name: str = field("afbsmc", doc="controller: built-in (hydroarm.control.CONTROLLERS), registered, or module:Class")
    preset: str = field("hydroarm", doc="gain preset: paper-sim, paper-exp, hydroarm (docs/parameters.md), "
                                        "or a preset file *.toml (hydroarm tune)")
    gains: dict = field(default_factory=dict, doc="gain overrides, e.g. lambda = [60, 60, 50]")
    urdf: str = field("hydroarm.urdf", doc="the controller's nominal arm model (no payload)")
    voltage_limit: float = field(15.0, gt=0.0, unit="V", doc="valve command saturation (Sec. 4)")
    hydraulics: str = field("", doc="the nominal hydraulics file; empty: the controller URDF's (as plant.hydraulics)")
    xi_floor_pressure: float | None = field(None, gt=0.0, unit="Pa", doc="Remark 2's floor; none: the file's")
    supply: dict = field(default_factory=dict, doc=_HYD_DOC.format("supply"))
    fluid: dict = field(default_factory=dict, doc=_HYD_DOC.format("fluid"))
    relief: dict = field(default_factory=dict, doc=_HYD_DOC.format("relief"))
    joint1: dict = field(default_factory=dict, doc=_HYD_DOC.format("joint1"))
    joint2: dict = field(default_factory=dict, doc=_HYD_DOC.format("joint2"))
    joint3: dict = field(default_factory=dict, doc=_HYD_DOC.format("joint3"))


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
    metrics: MetricsSection = field(default_factory=MetricsSection)
    integrator: IntegratorSection = field(default_factory=IntegratorSection)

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
        if self.initial.start == "reference" and any(self.initial.qd):
            raise ScenarioError(f"initial.qd = {list(self.initial.qd)!r} [rad/s]: with initial.start = 'reference' the "
                                f"arm starts at rest on q_d(0); set qd to zeros or start = 'state'")

    @property
    def control_times(self):
        """The control samples' times t_k = k·dt_control [s], k = 0 .. n_control − 1 (numpy array)."""
        import numpy as np

        return np.arange(self.n_control) * self.dt_control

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
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text (byte {exc.start} is {exc.object[exc.start]:#04x}); "
                            f"a scenario is a TOML file, which is UTF-8") from None


#: What a scenario file must set (in the file or by an override): everything else has a default.
REQUIRED_FIELDS = ("duration", "dt_control", "reference.type")


def _check_required(data: dict, source: str) -> None:
    def has(key: str) -> bool:
        node = data
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                return False
            node = node[part]
        return True

    missing = [k for k in REQUIRED_FIELDS if not has(k)]
    if missing:
        raise ScenarioError(f"{source}: missing required field(s) {', '.join(missing)}: a scenario says how long to "
                            f"run, at which control period, and which reference to follow")


def load_scenario(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """A validated :class:`Scenario` from a built-in name or a TOML path, with dotted overrides.

    The file (with the overrides) must set :data:`REQUIRED_FIELDS`; an empty file is an error. A
    relative ``reference.table_file`` is looked up next to the scenario file, then in the
    current folder, and stored as an absolute path (so the saved scenario names the file read)."""
    data, source = _read(name_or_path)
    data = apply_overrides(data, overrides)
    _check_required(data, source)
    scenario = build(Scenario, data)
    scenario = _resolve_table(scenario, _folder_of(source))
    scenario = _resolve_preset(scenario, _folder_of(source))
    _validate_semantics(scenario)
    return scenario


def _folder_of(source: str) -> Path:
    """The folder of the scenario file ``_read`` read (a path, or a built-in's name)."""
    p = Path(source)
    return p.resolve().parent if p.is_file() else SCENARIO_DIR


def _resolve_table(sc: Scenario, folder: Path) -> Scenario:
    import dataclasses

    f = sc.reference.table_file
    if sc.reference.type != "table" or not f:
        return sc
    p = Path(f).expanduser()
    if not p.is_absolute():
        for base in (folder, Path.cwd()):
            if (base / p).is_file():
                p = base / p
                break
    if not p.is_file():
        raise ScenarioError(f"reference.table_file: {f!r} is not a file (looked in {folder} and the current folder)")
    return dataclasses.replace(sc, reference=dataclasses.replace(sc.reference, table_file=str(p.resolve())))


def _resolve_preset(sc: Scenario, folder: Path) -> Scenario:
    """A preset file (``controller.preset = "x.toml"``) is looked up next to the scenario file, then
    in the current folder, stored as an absolute path and loaded once here to validate it."""
    import dataclasses

    from hydroarm.control.gains import is_preset_file, load_preset_file
    from hydroarm.errors import ParameterError

    f = sc.controller.preset
    if not is_preset_file(f):
        return sc
    p = Path(f).expanduser()
    if not p.is_absolute():
        p = next((b / p for b in (folder, Path.cwd()) if (b / p).is_file()), p)
    if not p.is_file():
        raise ScenarioError(f"controller.preset: {f!r} is not a file (looked in {folder} and the current folder)")
    try:
        load_preset_file(p)
    except ParameterError as exc:
        raise ScenarioError(f"controller.preset: {exc}") from None
    return dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, preset=str(p.resolve())))


def _validate_semantics(sc: Scenario) -> None:
    """Checks that need other layers: controller name, URDF, reachability of the reference."""
    from hydroarm import control

    try:
        control.resolve_controller(sc.controller.name)  # built-in, registered or module:Class
    except ScenarioError as exc:
        raise ScenarioError(f"controller.name: {exc}") from None
    presets = getattr(control, "PRESETS", None)
    if presets is not None and sc.controller.preset not in presets and not sc.controller.preset.endswith(".toml"):
        raise ScenarioError(f"controller.preset: unknown preset {sc.controller.preset!r}; "
                            f"valid: {', '.join(sorted(presets))} or a preset file (*.toml)")
    _check_machines(sc)
    from hydroarm.sim.result import check_memory

    check_memory(sc)  # before anything allocates a sample per control period
    if sc.reference.type.startswith("task-") or sc.reference.type == "table":
        _check_task_reachable(sc)
    _check_limits(sc)


def _check_limits(sc: Scenario) -> None:
    """The initial pose, and a joint-space reference on every control sample, must lie within
    the plant URDF's joint limits (task-space paths are kept inside them by the IK)."""
    import numpy as np

    from hydroarm.arm import load_arm
    from hydroarm.sim.reference import check_within_limits, evaluate_reference, task_points
    from hydroarm.sim.simulate import resolve_urdf

    arm = load_arm(resolve_urdf(sc.plant.urdf or sc.arm.urdf))
    lo, hi = arm.lower_limits, arm.upper_limits
    if sc.initial.start == "state":
        check_within_limits(np.asarray(sc.initial.q), [0.0], lo, hi, what="initial.q")
    ref = sc.reference
    if ref.type == "user" or ref.type.startswith("task-"):
        return
    t = sc.control_times
    if ref.type == "table" and task_points(ref, t[:1]) is not None:
        return
    q_d, _, _ = evaluate_reference(ref, t)
    check_within_limits(q_d, t, lo, hi, what=f"reference ({ref.type})")


def _check_machines(sc: Scenario) -> None:
    """Both machines load (files, overrides, components) and each actuator covers its joint."""
    from hydroarm.sim.machine import controller_machine, plant_machine

    if sc.plant.urdf and sc.arm.urdf not in ("hydroarm.urdf", sc.plant.urdf):
        raise ScenarioError(f"arm.urdf = {sc.arm.urdf!r} and plant.urdf = {sc.plant.urdf!r} disagree "
                            f"(arm.urdf is the older spelling of plant.urdf: set one)")
    plant_machine(sc, with_arm=False)
    controller_machine(sc, with_arm=False)


def _check_task_reachable(sc: Scenario) -> None:
    """Every point of a task-space path must be reachable within the joint limits (sampled)."""
    import numpy as np

    from hydroarm.arm import load_arm
    from hydroarm.errors import ReachabilityError
    from hydroarm.sim.reference import task_path, task_points
    from hydroarm.sim.simulate import resolve_urdf

    arm = load_arm(resolve_urdf(sc.plant.urdf or sc.arm.urdf))
    if sc.reference.type == "table":  # a table's whole run, at its own rows or finer
        t = np.linspace(0.0, sc.control_times[-1], 97)
        path = task_points(sc.reference, t)
        if path is None:  # a joint-space table
            return
        p = path[0]
    else:
        t = np.linspace(0.0, min(sc.duration, sc.reference.period), 97)
        p, _, _ = task_path(sc.reference, t)
    q = np.asarray(sc.initial.q, float)
    for ti, pi in zip(t, p, strict=True):
        try:
            q = arm.ik(pi, q0=q)
        except ReachabilityError as exc:
            raise ScenarioError(f"reference: the {sc.reference.type} path is unreachable at t = {ti:.3f} [s]: "
                                f"{exc}") from None
