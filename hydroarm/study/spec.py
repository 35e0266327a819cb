"""Study files: base scenarios × controllers × designs of parameter values, validated before any run.

A study file is TOML (see ``hydroarm study --help`` and docs/studies.md)::

    name = "flow-gain"
    scenarios = ["paper-sim-sine"]          # built-in names or paths (relative to the study file)
    controllers = ["bsmc", "afbsmc"]        # every controller runs every case (paired)
    seed = 7                                # drives the random designs: same file, same cases

    [set]                                   # scenario keys for every run
    duration = 5.0
    [scenario_set.paper-sim-sine]           # ... and for one base scenario's runs
    "initial.q" = [-1.0471975511965976, 0.3490658503988659, 0.5235987755982989]

    [[design]]                              # a grid: the Cartesian product of the values
    grid = { "plant.flow_gain_scale" = [0.8, 1.0, 1.2], "payload.masses" = [[0.0], [20.0]] }

    [[design]]                              # random: `samples` draws (crossed with its own grid)
    samples = 20
    sampling = "latin-hypercube"            # or "random"
    random."plant.bulk_modulus_scale" = { dist = "log-uniform", low = 0.5, high = 1.5 }

Each parameter is a dotted scenario key, any key ``hydroarm run --set`` accepts; a list-valued key
(``payload.masses``) takes lists as grid values and ``size = n`` for a random draw. A case is one
base scenario with one set of overrides; its id is a digest of the scenario it resolves to
(controller aside), so the same case gets the same id on any machine and a changed case a new one.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hydroarm.errors import ScenarioError
from hydroarm.schema import build, field, resolve_shipped
from hydroarm.sim.plant import DEFAULT_STUDY_INTEGRATOR

__all__ = ["STUDY_DEFAULTS", "Case", "Study", "load_study"]

#: Scenario keys every study run gets unless the study's ``[set]`` (or a parameter) says otherwise:
#: studies integrate the plant with the error-controlled integrator (docs/integration.md: as
#: accurate as RK4 at 1e-4 s with about 3× fewer right-hand-side evaluations), at its default
#: tolerances; ``integrator.method = "rk4"`` in ``[set]`` gives the paper's fixed step.
STUDY_DEFAULTS: dict[str, Any] = {"integrator.method": DEFAULT_STUDY_INTEGRATOR}

STUDY_DIR = Path(__file__).resolve().parents[1] / "studies"
DISTRIBUTIONS = ("uniform", "log-uniform", "normal", "integers")
SAMPLINGS = ("random", "latin-hypercube")
KEEP = ("none", "failed", "all")


@dataclass(frozen=True)
class Distribution:
    """One random parameter: uniform [low, high), log-uniform, normal (clipped to [low, high] if
    given), or integers in [low, high]; ``size`` > 0 draws a list of that many independent values."""

    dist: str = field(choices=DISTRIBUTIONS)
    low: float | None = field(None, doc="lower bound (uniform, log-uniform, integers; clip for normal)")
    high: float | None = field(None, doc="upper bound (uniform, log-uniform, integers; clip for normal)")
    mean: float | None = field(None, doc="normal: mean")
    std: float | None = field(None, ge=0.0, doc="normal: standard deviation")
    size: int = field(0, ge=0, le=64, doc="0: one number; n: a list of n numbers")

    def __post_init__(self) -> None:
        if self.dist in ("uniform", "log-uniform", "integers"):
            if self.low is None or self.high is None:
                raise ScenarioError(f"{self.dist} needs low and high")
            if not self.high > self.low:
                raise ScenarioError(f"high must be > low, got low = {self.low:g}, high = {self.high:g}")
            if self.dist == "log-uniform" and self.low <= 0.0:
                raise ScenarioError(f"log-uniform needs low > 0, got {self.low:g}")
            if self.dist == "integers" and (self.low != int(self.low) or self.high != int(self.high)):
                raise ScenarioError(f"integers needs whole low and high, got {self.low:g}, {self.high:g}")
        else:
            if self.mean is None or self.std is None:
                raise ScenarioError("normal needs mean and std")

    @property
    def dims(self) -> int:
        return max(1, self.size)

    def transform(self, u: np.ndarray):
        """Values from uniform numbers ``u`` in [0, 1) (shape (dims,)); inverse-CDF, so the same
        mapping serves plain random and Latin-hypercube sampling."""
        from scipy import stats

        if self.dist == "uniform":
            x = self.low + (self.high - self.low) * u
        elif self.dist == "log-uniform":
            x = np.exp(math.log(self.low) + (math.log(self.high) - math.log(self.low)) * u)
        elif self.dist == "integers":
            n = int(self.high) - int(self.low) + 1
            x = int(self.low) + np.minimum(np.floor(u * n), n - 1).astype(int)
        else:
            x = self.mean + self.std * stats.norm.ppf(np.clip(u, 1e-12, 1.0 - 1e-12))
            if self.low is not None or self.high is not None:
                x = np.clip(x, self.low if self.low is not None else -np.inf,
                            self.high if self.high is not None else np.inf)
        vals = [int(v) for v in x] if self.dist == "integers" else [float(v) for v in x]
        return vals if self.size else vals[0]


@dataclass(frozen=True)
class Design:
    """A block of cases: the product of ``grid`` values, crossed with ``samples`` random draws."""

    name: str = field("", doc="label in the results table (default: design1, design2, ...)")
    grid: dict = field(default_factory=dict, doc="dotted key -> list of values")
    random: dict = field(default_factory=dict, doc="dotted key -> distribution table")
    samples: int = field(0, ge=0, le=100_000, doc="random draws (needs `random`)")
    sampling: str = field("random", choices=SAMPLINGS)


@dataclass(frozen=True)
class SuccessSection:
    metric: str = field("rmse_overall_deg", doc="metric column a successful run keeps under the threshold")
    threshold: float = field(2.0, gt=0.0, doc="in the metric's unit (the column name says it)")


@dataclass(frozen=True)
class ReportSection:
    heatmaps: tuple[tuple[str, ...], ...] = field((), doc="[x, y] or [x, y, design] parameter columns; "
                                                      "default: the first two swept")
    worst: int = field(5, ge=0, le=100, doc="worst cases listed per controller")
    metrics: tuple[str, ...] = field((), doc="metric columns drawn; default: every numeric metric")


@dataclass(frozen=True)
class StudyFile:
    name: str = field(doc="study name (output folder name)")
    scenarios: tuple[str, ...] = field(doc="base scenarios: built-in names or TOML paths")
    controllers: tuple[str, ...] = field(doc="controller names; each runs every case")
    description: str = field("")
    seed: int = field(0, ge=0, doc="seed of the random designs")
    keep: str = field("none", choices=KEEP, doc="also save these runs' result folders")
    set: dict = field(default_factory=dict, doc="scenario keys for every run")
    scenario_set: dict = field(default_factory=dict, doc="base scenario -> scenario keys for its runs only")
    design: tuple[Design, ...] = field((), doc="[[design]] blocks; none: one case per base scenario")
    success: SuccessSection = field(default_factory=SuccessSection)
    report: ReportSection = field(default_factory=ReportSection)


@dataclass(frozen=True)
class Case:
    """One base scenario with its overrides (controller aside)."""

    case_id: str
    index: int
    scenario: str            # as written in the study file
    scenario_path: str       # what load_scenario is given
    design: str
    params: dict             # the varied keys only, in file order
    overrides: dict          # STUDY_DEFAULTS + [set] + params: what a run applies
    seed: int                # the resolved scenario's seed


@dataclass(frozen=True)
class Study:
    file: StudyFile
    path: Path
    text: str
    cases: tuple[Case, ...]

    @property
    def name(self) -> str:
        return self.file.name

    @property
    def controllers(self) -> tuple[str, ...]:
        return self.file.controllers

    @property
    def param_keys(self) -> list[str]:
        keys: list[str] = []
        for c in self.cases:
            keys += [k for k in c.params if k not in keys]
        return keys

    def runs(self):
        """(case, controller) in table order: case by case, controllers in file order."""
        for case in self.cases:
            for ctrl in self.controllers:
                yield case, ctrl


def run_id(case: Case, controller: str) -> str:
    return f"{case.case_id}-{controller}"


def flatten_keys(table: Mapping, path: str = "", leaf=lambda v: not isinstance(v, Mapping)) -> dict:
    """``{"plant": {"flow_gain_scale": 1}}`` (TOML's bare dotted keys) -> ``{"plant.flow_gain_scale": 1}``."""
    out = {}
    for k, v in table.items():
        key = f"{path}.{k}" if path else str(k)
        if leaf(v):
            out[key] = v
        else:
            out.update(flatten_keys(v, key, leaf))
    return out


def _is_dist(v) -> bool:
    return not isinstance(v, Mapping) or "dist" in v


def _read_toml(path: Path) -> tuple[dict, str]:
    if not path.is_file():
        raise ScenarioError(f"study file {str(path)!r} does not exist")
    text = path.read_text()
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: invalid TOML: {exc}") from None


def resolve_path(name_or_path: str | Path) -> Path:
    """A shipped study name (``robustness``) or a path."""
    return resolve_shipped(name_or_path, STUDY_DIR, "study")


def _scenario_source(name: str, study_dir: Path) -> str:
    p = Path(name)
    if p.suffix == ".toml" or len(p.parts) > 1:
        q = p if p.is_absolute() else (study_dir / p)
        if not q.is_file():
            raise ScenarioError(f"scenarios: scenario file {name!r} not found (relative to {study_dir})")
        return str(q.resolve())
    return name


def _grid_points(design: Design, where: str) -> tuple[list[str], list[tuple]]:
    grid = flatten_keys(design.grid, leaf=lambda v: not isinstance(v, Mapping))
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where}.grid.{key}: expected a non-empty list of values, got {values!r}")
    keys = list(grid)
    return keys, list(itertools.product(*(grid[k] for k in keys)))


def _random_points(design: Design, where: str, seed: int, index: int) -> tuple[list[str], list[tuple]]:
    raw = flatten_keys(design.random, leaf=_is_dist)
    if design.samples and not raw:
        raise ScenarioError(f"{where}.samples = {design.samples}: needs a `random` table of distributions")
    if raw and not design.samples:
        raise ScenarioError(f"{where}.random: needs samples > 0, got samples = {design.samples}")
    dists = {}
    for key, spec in raw.items():
        if not isinstance(spec, Mapping):
            raise ScenarioError(f"{where}.random.{key}: expected a table like {{ dist = \"uniform\", low = 0, "
                                f"high = 1 }}, got {spec!r}")
        try:
            dists[key] = build(Distribution, spec, f"{where}.random.{key}")
        except ScenarioError as exc:
            msg = str(exc)
            raise ScenarioError(msg if msg.startswith(where) else f"{where}.random.{key}: {msg}") from None
    if not dists:
        return [], [()]
    dims = sum(d.dims for d in dists.values())
    rng_seed = [seed, index]  # one stream per design: adding a design leaves the others' cases as they were
    if design.sampling == "latin-hypercube":
        from scipy.stats import qmc

        u = qmc.LatinHypercube(d=dims, seed=np.random.default_rng(rng_seed)).random(design.samples)
    else:
        u = np.random.default_rng(rng_seed).random((design.samples, dims))
    points = []
    for row in u:
        vals, j = [], 0
        for d in dists.values():
            vals.append(d.transform(row[j:j + d.dims]))
            j += d.dims
        points.append(tuple(vals))
    return list(dists), points


def case_digest(scenario_dict: dict) -> str:
    """12 hex digits of the resolved scenario (controller name removed): the case id."""
    d = copy.deepcopy(scenario_dict)
    d.get("controller", {}).pop("name", None)
    blob = json.dumps(d, sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


def load_study(name_or_path: str | Path, extra_set: Mapping[str, Any] | None = None) -> Study:
    """A validated :class:`Study` (every case resolved to a valid scenario for every controller).

    ``extra_set`` adds scenario keys to the file's ``[set]`` (as ``hydroarm study run --set``)."""
    from hydroarm import control
    from hydroarm.sim import load_scenario

    path = resolve_path(name_or_path)
    data, text = _read_toml(path)
    sf = build(StudyFile, data)
    if not sf.scenarios:
        raise ScenarioError("scenarios: needs at least one base scenario")
    if not sf.controllers:
        raise ScenarioError("controllers: needs at least one controller")
    unknown = [c for c in sf.controllers if c not in control.CONTROLLERS]
    if unknown:
        raise ScenarioError(f"controllers: unknown controller {unknown[0]!r}; valid: "
                            f"{', '.join(sorted(control.CONTROLLERS))}")
    if len(set(sf.controllers)) != len(sf.controllers):
        raise ScenarioError(f"controllers: listed twice in {list(sf.controllers)!r}")
    for pair in sf.report.heatmaps:
        if len(pair) not in (2, 3):
            raise ScenarioError(f"report.heatmaps: each entry names two parameter columns (and a design), "
                                f"got {list(pair)!r}")
    base_set = {**STUDY_DEFAULTS, **flatten_keys(sf.set), **dict(extra_set or {})}
    if "controller.name" in base_set:
        raise ScenarioError("set.controller.name: the controllers are listed in `controllers`")

    for scen, keys in sf.scenario_set.items():
        if scen not in sf.scenarios:
            raise ScenarioError(f"scenario_set.{scen}: not one of the study's scenarios ({', '.join(sf.scenarios)})")
        if not isinstance(keys, Mapping):
            raise ScenarioError(f"scenario_set.{scen}: expected a table of scenario keys, got {keys!r}")
    designs = sf.design or (Design(),)
    study_dir = path.resolve().parent
    cases, seen = [], {}
    for scen in sf.scenarios:
        source = _scenario_source(scen, study_dir)
        for di, design in enumerate(designs):
            where = f"design[{di}]"
            label = design.name or f"design{di + 1}"
            gkeys, gpoints = _grid_points(design, where)
            rkeys, rpoints = _random_points(design, where, sf.seed, di)
            both = set(gkeys) & set(rkeys)
            if both:
                raise ScenarioError(f"{where}: {sorted(both)[0]!r} is both in grid and in random")
            if "controller.name" in gkeys + rkeys:
                raise ScenarioError(f"{where}: controller.name is not a parameter; list them in `controllers`")
            for g in gpoints:
                for r in rpoints:
                    params = dict(zip(gkeys + rkeys, g + r, strict=True))
                    overrides = {**base_set, **flatten_keys(sf.scenario_set.get(scen, {})), **params}
                    try:
                        sc = load_scenario(source, overrides={**overrides, "controller.name": sf.controllers[0]})
                    except ScenarioError as exc:
                        shown = ", ".join(f"{k} = {v!r}" for k, v in params.items()) or "no parameters"
                        head = f"{where} case" if sf.design else "case"
                        raise ScenarioError(f"{head} ({scen}, {shown}): {exc}") from None
                    cid = case_digest(sc.to_dict())
                    if cid in seen:
                        continue  # the same scenario twice (e.g. a grid value equal to the default): run once
                    seen[cid] = True
                    cases.append(Case(cid, len(cases), scen, source, label, params, overrides, sc.seed))
    from hydroarm.errors import HydroarmError
    from hydroarm.sim import build_controller, build_plant

    for ctrl in sf.controllers:  # what only building tells (gain names, a controller's own bounds, the URDF)
        sc = load_scenario(cases[0].scenario_path, overrides={**cases[0].overrides, "controller.name": ctrl})
        try:
            build_controller(sc)
            if ctrl == sf.controllers[0]:
                build_plant(sc)
        except HydroarmError as exc:
            raise ScenarioError(f"{ctrl} on the first case ({cases[0].scenario}): {exc}") from None
    return Study(sf, path, text, tuple(cases))


def replace_file(study: Study, **changes) -> Study:
    return dataclasses.replace(study, file=dataclasses.replace(study.file, **changes))
