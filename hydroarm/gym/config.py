"""The environments' configuration: task, scenario, observation, reward weights, randomisation.

One frozen dataclass tree validated by :mod:`hydroarm.schema` (errors name the dotted field, the
bad value and its unit), built from a dict, a TOML file or keyword overrides
(:func:`make_config`). ``Track-v0`` and ``Reach-v0`` differ only in the defaults of
:data:`TASK_DEFAULTS`.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydroarm.errors import ScenarioError
from hydroarm.schema import apply_overrides, build, field, to_dict

__all__ = ["EnvConfig", "Randomisation", "ReachSection", "RewardWeights", "TASK_DEFAULTS", "make_config"]

TASKS = ("track", "reach")


def _check_range(owner: str, name: str, lo_hi: tuple[float, ...], unit: str) -> None:
    lo, hi = lo_hi
    if hi < lo:
        u = f" [{unit}]" if unit else ""
        raise ScenarioError(f"{owner}.{name}: the range [{lo:g}, {hi:g}]{u} has its upper end below its lower end")


@dataclass(frozen=True)
class RewardWeights:
    """reward = −Σ weight × term; each term is reported unweighted in ``info`` (docs/gym.md)."""

    tracking: float = field(1.0, ge=0.0, doc="Σ (e_i / tracking_scale)² (Track: joint error; Reach: distance)")
    valve_travel: float = field(0.05, ge=0.0, doc="Σ (a_k − a_{k−1})², the chattering of the normalised command")
    effort: float = field(0.0, ge=0.0, doc="Σ a², the normalised command")
    saturation: float = field(0.1, ge=0.0, doc="fraction of the three valves commanded at |a| >= 1")
    divergence: float = field(100.0, ge=0.0, doc="once, on termination (divergence or joint-limit violation)")


@dataclass(frozen=True)
class Randomisation:
    """Per-episode draws, all from the generator seeded by ``reset(seed=...)``.

    A range ``[lo, hi]`` with lo = hi is a fixed value (no draw is skipped: the stream layout
    does not depend on which ranges are degenerate)."""

    payload_schedule: str = field("scenario", choices=("scenario", "random"),
                                  doc="scenario: the scenario's schedule; random: masses and times drawn")
    payload_kg: tuple[float, ...] = field((0.0, 20.0), length=2, ge=0.0, unit="kg",
                                          doc="random schedule: each mass uniform in this range")
    payload_changes: int = field(2, ge=0, le=20, doc="random schedule: changes after t = 0, at uniform times")
    flow_gain_scale: tuple[float, ...] = field((1.0, 1.0), length=2, gt=0.0,
                                               doc="each valve's k_q × a uniform draw, per joint")
    bulk_modulus_scale: tuple[float, ...] = field((1.0, 1.0), length=2, gt=0.0, doc="β × a uniform draw")
    joint_friction: tuple[float, ...] = field((0.0, 0.0), length=2, ge=0.0, unit="N·m·s/rad",
                                              doc="extra viscous friction per joint, added to the scenario's")
    sensor_noise_scale: tuple[float, ...] = field((1.0, 1.0), length=2, ge=0.0,
                                                  doc="the scenario's noise stds (angle, velocity, pressure) × a draw")
    initial_q_deg: float = field(0.0, ge=0.0, le=30.0, unit="deg",
                                 doc="initial angles: the scenario's ± a uniform draw per joint")

    def __post_init__(self) -> None:
        for name, unit in (("payload_kg", "kg"), ("flow_gain_scale", ""), ("bulk_modulus_scale", ""),
                           ("joint_friction", "N·m·s/rad"), ("sensor_noise_scale", "")):
            _check_range("randomise", name, getattr(self, name), unit)


@dataclass(frozen=True)
class ReachSection:
    """Reach: a Cartesian target, the end-effector position at joint angles drawn in a box."""

    target_low_deg: tuple[float, ...] = field((-45.0, 20.0, 40.0), length=3, unit="deg",
                                              doc="lower corner of the box the target's joint angles are drawn in")
    target_high_deg: tuple[float, ...] = field((45.0, 70.0, 120.0), length=3, unit="deg",
                                               doc="upper corner of that box")
    move_s: float = field(1.0, gt=0.0, unit="s", doc="duration of the minimum-jerk joint path to the target")
    distance_scale_m: float = field(0.01, gt=0.0, unit="m", doc="distance of tracking term 1")

    def __post_init__(self) -> None:
        for i, (lo, hi) in enumerate(zip(self.target_low_deg, self.target_high_deg, strict=True)):
            if hi < lo:
                raise ScenarioError(f"reach.target_high_deg[{i}] = {hi:g} [deg] is below "
                                    f"reach.target_low_deg[{i}] = {lo:g} [deg]")


@dataclass(frozen=True)
class EnvConfig:
    """One environment, fully described."""

    task: str = field("track", choices=TASKS)
    scenario: str = field("paper-sim-sine", doc="built-in scenario name or TOML path (plant, sensors, reference)")
    scenario_overrides: dict = field(default_factory=dict, doc="dotted scenario keys, e.g. plant.supply_bar")
    initial: str = field("scenario", choices=("scenario", "reference"),
                         doc="Track: start at the scenario's initial state or on the reference (q_d(0), q̇_d(0))")
    episode_s: float = field(10.0, gt=0.0, unit="s", doc="truncation time (a multiple of the scenario's dt_control)")
    dtype: str = field("float64", choices=("float64", "float32"), doc="dtype of the observation and action Boxes")
    obs_previous_action: bool = field(True, doc="append the previous normalised command to the observation")
    obs_normalise: bool = field(False, doc="pressures in units of the supply pressure instead of Pa")
    tracking_scale_deg: float = field(1.0, gt=0.0, unit="deg", doc="joint error of tracking term 1 (Track)")
    joint_limit_margin_deg: float = field(0.0, ge=0.0, unit="deg",
                                          doc="terminate when a joint is past its limit by more than this")
    reward: RewardWeights = field(default_factory=RewardWeights)
    randomise: Randomisation = field(default_factory=Randomisation)
    reach: ReachSection = field(default_factory=ReachSection)

    def to_dict(self) -> dict:
        return to_dict(self)


#: The registered environments' defaults (dotted keys over :class:`EnvConfig`'s own).
TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "track": {
        "task": "track",
        "initial": "reference",
        "episode_s": 10.0,
        "randomise.payload_schedule": "random",
        "randomise.payload_kg": [0.0, 20.0],
        "randomise.payload_changes": 2,
        "randomise.flow_gain_scale": [0.9, 1.1],
        "randomise.bulk_modulus_scale": [0.8, 1.2],
        "randomise.joint_friction": [0.0, 5.0],
        "randomise.sensor_noise_scale": [0.5, 2.0],
        "randomise.initial_q_deg": 2.0,
    },
    "reach": {
        "task": "reach",
        "episode_s": 3.0,
        "randomise.payload_schedule": "random",
        "randomise.payload_kg": [0.0, 20.0],
        "randomise.payload_changes": 0,
        "randomise.flow_gain_scale": [0.9, 1.1],
        "randomise.bulk_modulus_scale": [0.8, 1.2],
        "randomise.joint_friction": [0.0, 5.0],
        "randomise.sensor_noise_scale": [0.5, 2.0],
        "randomise.initial_q_deg": 5.0,
    },
}

#: Every randomisation off and the scenario's initial state: the scenario as ``hydroarm.simulate``
#: runs it (the sensor noise is still drawn, from the seeded stream).
NO_RANDOMISATION: dict[str, Any] = {
    "initial": "scenario",
    "randomise.payload_schedule": "scenario",
    "randomise.flow_gain_scale": [1.0, 1.0],
    "randomise.bulk_modulus_scale": [1.0, 1.0],
    "randomise.joint_friction": [0.0, 0.0],
    "randomise.sensor_noise_scale": [1.0, 1.0],
    "randomise.initial_q_deg": 0.0,
}


def make_config(config=None, task: str | None = None, randomise: bool = True, **overrides) -> EnvConfig:
    """An :class:`EnvConfig` from ``config`` (None, a dict, a TOML path or an EnvConfig) over the
    task's defaults; ``randomise=False`` turns every randomisation off; keyword ``overrides``
    are dotted keys with ``__`` for the dots (``reward__valve_travel=0.1``)."""
    if isinstance(config, EnvConfig):
        data = config.to_dict()
    elif config is None:
        data = {}
    elif isinstance(config, (str, Path)):
        p = Path(config)
        if not p.is_file():
            raise ScenarioError(f"environment config {str(p)!r} does not exist")
        try:
            with p.open("rb") as f:
                data = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{p}: invalid TOML: {exc}") from None
    elif isinstance(config, dict):
        data = dict(config)
    else:
        raise ScenarioError(f"config must be an EnvConfig, a dict or a TOML path, got {type(config).__name__}")
    task = task or data.get("task", "track")
    if task not in TASKS:
        raise ScenarioError(f"task: {task!r} is not one of {', '.join(map(repr, TASKS))}")
    base = apply_overrides({}, TASK_DEFAULTS[task]) if not isinstance(config, EnvConfig) else {}
    merged = _merge(base, data)
    extra = dict(NO_RANDOMISATION) if not randomise else {}
    extra.update({k.replace("__", "."): v for k, v in overrides.items()})
    merged = apply_overrides(merged, extra)
    merged["task"] = task
    return build(EnvConfig, merged)


def _merge(base: dict, top: dict) -> dict:
    out = dict(base)
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k != "scenario_overrides":
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out
