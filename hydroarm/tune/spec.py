"""Tune files: which controller, which gains in which bounds, which study's cases, which objective.

A tune file is TOML (see ``hydroarm tune --help`` and docs/tuning.md)::

    name = "afbsmc-robust"
    controller = "afbsmc"
    base = "hydroarm"                 # the preset the search starts from (its gains are trial 0)
    study = "robust-search.toml"      # a study file (relative to this file) or a shipped study name
    trials = 40
    seed = 1

    [set]                             # scenario keys added to the study's [set]
    duration = 5.0

    [objective]
    metric = "window_rmse_overall_deg"
    statistic = "max"                 # "max", "mean" or "quantile" (then quantile = 0.9)
    divergence = 100.0                # weight of the fraction of cases that diverged
    saturation = 10.0                 # weight of the mean (over cases) of the worst joint's saturated fraction
    chattering = 0.001                # weight of the mean chattering [V/s] (deg per V/s)

    [gains.K2]                        # any key of hydroarm.control.GAIN_KEYS
    low = 100.0
    high = 3000.0
    log = true                        # sample log(K2) uniformly (gains spanning decades)
    per_joint = true                  # one parameter per joint: K2_1, K2_2, K2_3

A gain's parameter is named after it (``K2``), or ``K2_<joint>`` with ``per_joint``; ``joints``
limits which joints are tuned (the others keep the base preset's value); ``scale = true`` makes the
parameter a factor on the base preset's values (bounds are factors, joint ratios kept);
``choices = [...]`` makes it categorical (``cross_term``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydroarm.errors import HydroarmError, ScenarioError
from hydroarm.schema import build, field, resolve_shipped

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

__all__ = ["GainParam", "Objective", "Tune", "TuneFile", "load_tune"]

TUNE_DIR = Path(__file__).resolve().parents[1] / "tunes"
STATISTICS = ("max", "mean", "quantile")
ENGINES = ("local", "ray")


@dataclass(frozen=True)
class GainParam:
    """One gain searched: bounds (or choices), scale, and which joints."""

    low: float | None = field(None, doc="lower bound (in the gain's unit, or a factor with scale = true)")
    high: float | None = field(None, doc="upper bound")
    log: bool = field(False, doc="sample the logarithm uniformly (for gains spanning decades)")
    per_joint: bool = field(False, doc="one parameter per tuned joint; false: one value for all of them")
    joints: tuple[int, ...] = field((1, 2, 3), doc="the joints tuned (1-based); others keep the base value")
    scale: bool = field(False, doc="the parameter multiplies the base preset's value")
    choices: tuple[str, ...] = field((), doc="categorical gain (cross_term): the values tried")


@dataclass(frozen=True)
class Objective:
    """Objective = statistic over cases of ``metric`` + weighted penalties (all weights ≥ 0)."""

    metric: str = field("window_rmse_overall_deg", doc="a run's metric column (hydroarm study results)")
    statistic: str = field("max", choices=STATISTICS, doc="over the cases: worst, mean or a quantile")
    quantile: float = field(0.9, gt=0.0, le=1.0, doc="with statistic = \"quantile\"")
    diverged_value: float = field(90.0, ge=0.0, doc="the metric of a diverged run (metric's unit)")
    divergence: float = field(100.0, ge=0.0, doc="weight of the fraction of cases that diverged")
    saturation: float = field(0.0, ge=0.0, doc="weight of the mean over cases of the worst joint's saturated "
                                               "fraction of time")
    chattering: float = field(0.0, ge=0.0, unit="1/(V/s)",
                              doc="weight of the mean over cases and joints of chattering_V_per_s")
    prune: bool = field(True, doc="stop a trial at its first diverged case (Optuna state PRUNED)")
    bound_prune: bool = field(True, doc="with statistic = \"max\": stop a trial once its worst case so far "
                                        "exceeds the best objective (it cannot win)")
    stable_inner_loop: bool = field(True, doc="prune, before any run, gains whose sampled inner loop is unstable "
                                              "on the nominal model (hydroarm.control.inner_loop_spectral_radius)")


@dataclass(frozen=True)
class VerifySection:
    """After the search: base and tuned preset on ``study`` (heat map) and on the ``nominal`` case."""

    study: str = field("", doc="study file or shipped name; empty: the search's study")
    set: dict = field(default_factory=dict, doc="scenario keys added to that study's [set]")
    nominal: str = field("paper-sim-sine", doc="scenario of the nominal check (as shipped, plus nominal_set)")
    nominal_set: dict = field(default_factory=dict, doc="scenario keys for the nominal run")
    tolerance: float = field(0.10, ge=0.0, doc="tuned window RMSE allowed above the base's on the nominal case")
    heatmap: tuple[str, ...] = field(("plant.flow_gain_scale", "payload.masses_2"),
                                     doc="[x, y] parameter columns of the heat map")


@dataclass(frozen=True)
class TuneFile:
    name: str = field(doc="tune name (output folder out/tune-<name>)")
    controller: str = field(doc="the controller tuned")
    study: str = field(doc="study file (relative to the tune file) or shipped study name")
    description: str = field("")
    base: str = field("hydroarm", doc="preset the search starts from; its gains are the first trial")
    trials: int = field(40, ge=1, le=100_000, doc="trials in total (a rerun continues to this count)")
    seed: int = field(0, ge=0, doc="seed of the TPE sampler")
    startup_trials: int = field(10, ge=0, doc="random trials before TPE models the history")
    enqueue_base: bool = field(True, doc="trial 0 = the base preset's gains")
    set: dict = field(default_factory=dict, doc="scenario keys added to the study's [set]")
    gains: dict = field(default_factory=dict, doc="gain name -> search range table")
    objective: Objective = field(default_factory=Objective)
    verify: VerifySection | None = field(None, doc="base vs tuned after the search; none: skipped")


@dataclass(frozen=True)
class Tune:
    file: TuneFile
    path: Path
    text: str
    params: dict[str, GainParam]  # gain key -> range
    study: Any                    # hydroarm.study.Study with the tune's cases
    dt_control: float             # [s] of the first case (the inner-loop stability check)

    @property
    def name(self) -> str:
        return self.file.name

    def search_space(self) -> dict[str, Any]:
        """Optuna parameter name -> distribution."""
        try:
            import optuna
        except ImportError:
            raise HydroarmError("hydroarm tune needs Optuna: pip install 'hydroarm[tune]'") from None

        space = {}
        for key, gp in self.params.items():
            for pname in param_names(key, gp):
                if gp.choices:
                    space[pname] = optuna.distributions.CategoricalDistribution(list(gp.choices))
                else:
                    space[pname] = optuna.distributions.FloatDistribution(gp.low, gp.high, log=gp.log)
        return space

    def gains_of(self, values: dict[str, Any]) -> dict[str, Any]:
        """Parameter values -> the gain overrides of the base preset (only the tuned gains)."""
        from hydroarm.control import Gains

        base = Gains.preset(self.file.base).to_dict()
        out: dict[str, Any] = {}
        for key, gp in self.params.items():
            b = base[key]
            if gp.choices:
                out[key] = values[key]
                continue
            if isinstance(b, list):
                v = list(b)
                for j in gp.joints:
                    x = values[f"{key}_{j}" if gp.per_joint else key]
                    v[j - 1] = b[j - 1] * x if gp.scale else x
                out[key] = [float(x) for x in v]
            else:
                x = values[key]
                out[key] = float(b * x if gp.scale else x)
        return out

    def base_values(self) -> dict[str, Any]:
        """The parameter values that give the base preset (trial 0), clipped into the bounds."""
        from hydroarm.control import Gains

        base = Gains.preset(self.file.base).to_dict()
        vals: dict[str, Any] = {}
        for key, gp in self.params.items():
            for pname in param_names(key, gp):
                if gp.choices:
                    vals[pname] = base[key] if base[key] in gp.choices else gp.choices[0]
                    continue
                if gp.scale:
                    x = 1.0
                else:
                    b = base[key]
                    x = b[int(pname.rsplit("_", 1)[1]) - 1 if gp.per_joint else gp.joints[0] - 1] \
                        if isinstance(b, list) else b
                vals[pname] = min(max(float(x), gp.low), gp.high)
        return vals


def param_names(key: str, gp: GainParam) -> list[str]:
    return [f"{key}_{j}" for j in gp.joints] if gp.per_joint and not gp.choices else [key]


def resolve_path(name_or_path: str | Path) -> Path:
    """A shipped tune name (``afbsmc-robust``) or a path."""
    return resolve_shipped(name_or_path, TUNE_DIR, "tune")


def _study_source(name: str, folder: Path) -> str:
    p = Path(name)
    if p.suffix == ".toml" or len(p.parts) > 1:
        q = p if p.is_absolute() else folder / p
        if not q.is_file():
            raise ScenarioError(f"study: study file {name!r} not found (relative to {folder})")
        return str(q)
    return name


def _gain_param(key: str, table: Any, base, base_name: str) -> GainParam:
    from hydroarm.control import GAIN_KEYS, Gains
    from hydroarm.errors import ParameterError

    where = f"gains.{key}"
    if key not in GAIN_KEYS:
        raise ScenarioError(f"{where}: unknown gain {key!r}; valid gains: {', '.join(GAIN_KEYS)}")
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: expected a table like {{ low = 100, high = 1000, log = true }}, got {table!r}")
    gp = build(GainParam, table, where)
    value = base.to_dict()[key]
    if isinstance(value, str):
        if not gp.choices:
            raise ScenarioError(f"{where}: {key} is a choice ({value!r}): give choices = [...]")
        for c in gp.choices:
            try:
                Gains.preset("hydroarm", {key: c})
            except ParameterError as exc:
                raise ScenarioError(f"{where}.choices: {exc}") from None
        return gp
    if gp.choices:
        raise ScenarioError(f"{where}.choices: {key} is a number; give low and high")
    if gp.low is None or gp.high is None:
        raise ScenarioError(f"{where}: needs low and high")
    if not gp.high > gp.low:
        raise ScenarioError(f"{where}: high must be > low, got low = {gp.low:g}, high = {gp.high:g}")
    if gp.log and gp.low <= 0.0:
        raise ScenarioError(f"{where}.low: log = true needs low > 0, got {gp.low:g}")
    if not math.isfinite(gp.low) or not math.isfinite(gp.high):
        raise ScenarioError(f"{where}: bounds must be finite, got low = {gp.low:g}, high = {gp.high:g}")
    per_joint = isinstance(value, list)
    if not per_joint and (gp.per_joint or tuple(gp.joints) != (1, 2, 3)):
        raise ScenarioError(f"{where}: {key} is one number for the arm: per_joint and joints do not apply")
    if not gp.joints or len(set(gp.joints)) != len(gp.joints) or any(j not in (1, 2, 3) for j in gp.joints):
        raise ScenarioError(f"{where}.joints: expected distinct joint numbers among 1, 2, 3, got {list(gp.joints)!r}")
    if per_joint and not gp.per_joint and not gp.scale and len({value[j - 1] for j in gp.joints}) > 1:
        raise ScenarioError(f"{where}: {key} of preset {base_name!r} is {value!r}, not equal on joints "
                            f"{list(gp.joints)!r}: one value for them would change the preset; set per_joint = true, "
                            "scale = true (a factor on each joint's value) or fewer joints")
    for bound in (gp.low, gp.high):  # both ends must give valid gains
        if per_joint:
            v = [value[j - 1] * bound if gp.scale else bound for j in (1, 2, 3)]
            v = [v[j - 1] if j in gp.joints else value[j - 1] for j in (1, 2, 3)]
        else:
            v = value * bound if gp.scale else bound
        try:
            base.override({key: v})
        except ParameterError as exc:
            raise ScenarioError(f"{where}: bound {bound:g} gives an invalid gain: {exc}") from None
    return gp


def load_tune(name_or_path: str | Path, extra_set: dict | None = None) -> Tune:
    """A validated :class:`Tune` (its study's cases resolved for the tuned controller)."""
    from hydroarm import control
    from hydroarm.control import Gains
    from hydroarm.errors import ParameterError
    from hydroarm.study import load_study
    from hydroarm.study.spec import flatten_keys, replace_file

    path = resolve_path(name_or_path)
    if not path.is_file():
        raise ScenarioError(f"tune file {str(path)!r} does not exist")
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: invalid TOML: {exc}") from None
    tf = build(TuneFile, data)
    if tf.controller not in control.CONTROLLERS:
        raise ScenarioError(f"controller: unknown controller {tf.controller!r}; valid: "
                            f"{', '.join(sorted(control.CONTROLLERS))}")
    try:
        base = Gains.preset(tf.base)
    except ParameterError as exc:
        raise ScenarioError(f"base: {exc}") from None
    if not tf.gains:
        raise ScenarioError("gains: name at least one gain to search, e.g. [gains.K2] low = 100, high = 1000")
    params = {k: _gain_param(k, v, base, tf.base) for k, v in tf.gains.items()}
    folder = path.resolve().parent
    sets = {**flatten_keys(tf.set), **dict(extra_set or {})}
    for k in sets:
        if k == "controller.name" or k == "controller.preset" or k.startswith("controller.gains"):
            raise ScenarioError(f"set.{k}: the tune sets the controller, its preset and the tuned gains")
    try:
        study = load_study(_study_source(tf.study, folder), extra_set={**sets, "controller.preset": tf.base})
    except HydroarmError as exc:
        raise ScenarioError(f"study {tf.study!r}: {exc}") from None
    study = replace_file(study, controllers=(tf.controller,))
    from hydroarm.sim import load_scenario

    first = study.cases[0]
    dt = load_scenario(first.scenario_path, overrides={**first.overrides, "controller.name": tf.controller}).dt_control
    if tf.verify is not None and tf.verify.study:
        _study_source(tf.verify.study, folder)  # a missing file is an error now, not after the search
    return Tune(tf, path, text, params, study, dt)


def verify_source(tune: Tune) -> str:
    v = tune.file.verify
    return _study_source(v.study, tune.path.resolve().parent) if v and v.study else str(tune.study.path)


def with_trials(tune: Tune, trials: int) -> Tune:
    return dataclasses.replace(tune, file=dataclasses.replace(tune.file, trials=trials))
