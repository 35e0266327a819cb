"""Mamdani fuzzy systems with two inputs and one output (paper Sec. 3.2, Tables 1 and 2).

The paper's two fuzzy logic systems (FLS) schedule the outer-loop gain of the backstepping
sliding mode controller:

- **FLS 1** (Table 1, Fig. 5–6) maps each joint's tracking error and its rate ``(e_i, ė_i)`` to
  the gain ``K1_i``; the robust gain follows as ``η = K1 / 1000``.
- **FLS 2** (Table 2, Fig. 7–8) maps observed load torques ``(τ̂_load_j, τ̂_load_i)`` to the boost
  ``Km_i``, used as ``K1* = K1 + Km`` (Eq. 35). Which joint ``j`` pairs with ``i`` is not said in
  the paper; it is data (``[pairing]`` in the TOML file).

Inference: triangular membership functions, the outermost set of each input a shoulder
(membership 1 beyond its peak), inputs outside their universe clipped to its edge, min for AND,
max aggregation, centroid defuzzification. The centroid is computed *exactly* (the aggregated
output is piecewise linear; see :mod:`hydroarm.control._fuzzy_kernel`), so the result is free of
discretisation error and always lies inside the output universe. The kernels are compiled with
numba (``cache=True``; the first call in a fresh environment compiles for a few seconds).

Data files (TOML) hold the sets and the 49-rule tables, so users edit rules without touching
code; :func:`load_fls1` and :func:`load_fls2` read the shipped ``control/data/*.toml`` and the
format is documented in those files. The universes and breakpoints of the paper's Fig. 5–8 were
lost; the shipped values are this project's choice (docs/parameters.md, ``## Control``).

References
----------
Truong et al., Appl. Sci. 9(16) 3290 (2019), Sec. 3.2. E. H. Mamdani, S. Assilian, "An
experiment in linguistic synthesis with a fuzzy logic controller", Int. J. Man-Mach. Stud. 7
(1975).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from hydroarm.control import _fuzzy_kernel as _k

from hydroarm.errors import MeasurementError, ParameterError

__all__ = [
    "FLS1_PATH",
    "FLS2_PATH",
    "FuzzySet",
    "FuzzySystem",
    "FuzzyVariable",
    "JointFuzzySystems",
    "load_fls1",
    "load_fls2",
]

_DATA = resources.files("hydroarm.control") / "data"
FLS1_PATH = Path(str(_DATA / "fls1_gain_k1.toml"))
"""Shipped FLS 1 file (Table 1)."""
FLS2_PATH = Path(str(_DATA / "fls2_gain_km.toml"))
"""Shipped FLS 2 file (Table 2, with the printed "LM" read as "LS")."""

_VARIABLE_KEYS = {"name", "unit", "labels", "universe", "peaks", "triangles"}
_OVERRIDE_KEYS = {"universe", "peaks", "triangles"}
_TOP_KEYS = {"name", "title", "input1", "input2", "output", "rules", "joints", "pairing"}


@dataclass(frozen=True)
class FuzzySet:
    """One triangular membership function: rises on [a, b], peaks at b, falls on [b, c]."""

    label: str
    a: float  # [unit of the variable] left foot
    b: float  # [unit of the variable] peak
    c: float  # [unit of the variable] right foot


@dataclass(frozen=True, eq=False)
class FuzzyVariable:
    """A linguistic variable: its universe and one triangular set per label."""

    name: str
    unit: str
    universe: tuple[float, float]  # [unit] (lo, hi); inputs are clipped to it
    labels: tuple[str, ...]
    triangles: np.ndarray  # [unit] shape (n, 3): (a, b, c) per label, read-only

    @property
    def sets(self) -> tuple[FuzzySet, ...]:
        """The sets as records, in label order."""
        return tuple(FuzzySet(lab, *map(float, t)) for lab, t in zip(self.labels, self.triangles, strict=True))

    def index(self, label: str) -> int:
        """Position of ``label`` (KeyError listing the valid labels if absent)."""
        try:
            return self.labels.index(label)
        except ValueError:
            raise KeyError(f"{self.name}: no label {label!r}; labels: {', '.join(self.labels)}") from None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FuzzyVariable):
            return NotImplemented
        return (self.name, self.unit, self.universe, self.labels) == (
            other.name, other.unit, other.universe, other.labels) and np.array_equal(self.triangles, other.triangles)

    __hash__ = None  # type: ignore[assignment]


class FuzzySystem:
    """A two-input one-output Mamdani system.

    ``rules[r][s]`` is the output label of the rule "IF input1 is ``input1.labels[r]`` AND input2
    is ``input2.labels[s]``" (rows are input 1, as in the paper's tables).
    """

    def __init__(self, input1: FuzzyVariable, input2: FuzzyVariable, output: FuzzyVariable,
                 rules, name: str = "fuzzy", source: str = "<code>") -> None:
        self.input1, self.input2, self.output = input1, input2, output
        self.name, self.source = name, source
        _check_variable(source, "input1", input1, role="input")
        _check_variable(source, "input2", input2, role="input")
        _check_variable(source, "output", output, role="output")
        self.rules = _check_rules(source, rules, input1, input2, output)
        self.rule_index = np.array([[output.labels.index(c) for c in row] for row in self.rules], np.int64)
        self.rule_index.setflags(write=False)
        self._tri1 = np.array(input1.triangles[None], np.float64)  # own copies: users may hold the arrays
        self._tri2 = np.array(input2.triangles[None], np.float64)
        self._trio = np.array(output.triangles[None], np.float64)
        self._uni1 = np.array([input1.universe], np.float64)
        self._uni2 = np.array([input2.universe], np.float64)
        self._unio = np.array([output.universe], np.float64)
        self._x1 = np.empty(1)
        self._x2 = np.empty(1)

    # ---- loading ------------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path: str | Path, joint: int | None = None) -> FuzzySystem:
        """Read a system from a TOML file (format: the shipped ``control/data/*.toml``).

        ``joint`` (1-based) applies that joint's ``[joints.<n>.*]`` overrides; ``None`` gives the
        shared definition.
        """
        path = Path(path)
        doc = _read_toml(path)
        return _system_from_doc(str(path), doc, joint)

    # ---- evaluation ---------------------------------------------------------------------------
    def __call__(self, x1: float, x2: float) -> float:
        """Crisp output at ``(x1, x2)``; inputs beyond a universe act as its edge.

        Raises :class:`~hydroarm.errors.MeasurementError` if an input is NaN.
        """
        self._x1[0] = x1
        self._x2[0] = x2
        y = float(_k.evaluate_bank(self._x1, self._x2, self._tri1, self._uni1, self._tri2, self._uni2,
                                   self._trio, self._unio, self.rule_index)[0])
        if y != y:
            raise MeasurementError(f"{self.name}: input is NaN ({self.input1.name}={x1!r}, {self.input2.name}={x2!r})")
        return y

    evaluate = __call__

    def strengths(self, x1: float, x2: float) -> np.ndarray:
        """Firing strength of each output set (max over its rules of min(μ1, μ2)), shape (n_out,)."""
        return _k.strengths_bank(float(x1), float(x2), self._tri1, self._uni1, self._tri2, self._uni2,
                                 self.rule_index, len(self.output.labels))

    def __repr__(self) -> str:
        return (f"FuzzySystem({self.name!r}: {self.input1.name} x {self.input2.name} -> {self.output.name}, "
                f"{self.rule_index.size} rules, from {self.source})")


class JointFuzzySystems:
    """One :class:`FuzzySystem` per joint, and which joint feeds each input.

    ``out[i] = systems[i](x1[input1_joint[i]], x2[input2_joint[i]])`` (0-based here; the TOML
    ``[pairing]`` is 1-based). All joints' systems share the rule table and the labels; their
    universes and sets may differ. One call evaluates every joint in a single compiled kernel.
    """

    def __init__(self, systems, input1_joint=None, input2_joint=None, source: str = "<code>") -> None:
        self.systems = tuple(systems)
        n = len(self.systems)
        if n == 0:
            raise ParameterError(f"{source}: need at least one joint system")
        self.source = source
        self.input1_joint = _check_pairing(source, "pairing.input1", input1_joint, n)
        self.input2_joint = _check_pairing(source, "pairing.input2", input2_joint, n)
        s0 = self.systems[0]
        for j, s in enumerate(self.systems):
            if (s.input1.labels, s.input2.labels, s.output.labels) != (s0.input1.labels, s0.input2.labels,
                                                                        s0.output.labels):
                raise ParameterError(f"{source}: joint {j + 1} uses other labels than joint 1")
            if not np.array_equal(s.rule_index, s0.rule_index):
                raise ParameterError(f"{source}: joint {j + 1} uses another rule table than joint 1")
        self.rule_index = s0.rule_index
        self._tri1 = np.ascontiguousarray(np.stack([s.input1.triangles for s in self.systems]))
        self._tri2 = np.ascontiguousarray(np.stack([s.input2.triangles for s in self.systems]))
        self._trio = np.ascontiguousarray(np.stack([s.output.triangles for s in self.systems]))
        self._uni1 = np.array([s.input1.universe for s in self.systems], np.float64)
        self._uni2 = np.array([s.input2.universe for s in self.systems], np.float64)
        self._unio = np.array([s.output.universe for s in self.systems], np.float64)
        self._i1 = np.array(self.input1_joint, np.int64)
        self._i2 = np.array(self.input2_joint, np.int64)
        self._identity = self.input1_joint == self.input2_joint == tuple(range(n))
        self._pack = None

    @classmethod
    def from_toml(cls, path: str | Path, n_joints: int = 3) -> JointFuzzySystems:
        """Read the per-joint systems of a TOML file (shared rules, per-joint overrides, pairing)."""
        path = Path(path)
        doc = _read_toml(path)
        src = str(path)
        systems = [_system_from_doc(src, doc, j) for j in range(1, n_joints + 1)]
        joints = doc.get("joints", {})
        extra = sorted(set(joints) - {str(j) for j in range(1, n_joints + 1)})
        if extra:
            raise ParameterError(f"{src}: [joints] has entries {extra} but the arm has joints 1..{n_joints}")
        pairing = doc.get("pairing", {})
        if not isinstance(pairing, dict):
            raise ParameterError(f"{src}: [pairing] must be a table")
        _reject_unknown(src, "pairing", pairing, {"input1", "input2"})
        p1 = pairing.get("input1")
        p2 = pairing.get("input2")
        p1 = None if p1 is None else _one_based(src, "pairing.input1", p1, n_joints)
        p2 = None if p2 is None else _one_based(src, "pairing.input2", p2, n_joints)
        return cls(systems, p1, p2, source=src)

    @property
    def n_joints(self) -> int:
        return len(self.systems)

    @property
    def kernel_pack(self) -> tuple[np.ndarray, np.ndarray]:
        """The bank as two flat arrays (float64 tables, int64 header + rules + pairings) for the
        compiled controllers (:func:`hydroarm.control._fuzzy_kernel.fls_eval`): one call with two
        arrays instead of nine. Private to the controllers; do not modify."""
        if self._pack is None:
            self._pack = _k.pack_fls(self._tri1, self._uni1, self._tri2, self._uni2, self._trio, self._unio,
                                  self.rule_index, self._i1, self._i2)
        return self._pack

    def __call__(self, x1, x2) -> np.ndarray:
        """Outputs of all joints, shape (n_joints,), from per-joint inputs ``x1``, ``x2``.

        Raises :class:`~hydroarm.errors.MeasurementError` if an input that is used is NaN.
        """
        x1 = np.asarray(x1, np.float64)
        x2 = np.asarray(x2, np.float64)
        n = len(self.systems)
        if x1.shape != (n,) or x2.shape != (n,):
            raise MeasurementError(f"{self.source}: inputs must have shape ({n},), got {x1.shape} and {x2.shape}")
        if not self._identity:
            x1 = x1[self._i1]
            x2 = x2[self._i2]
        y = _k.evaluate_bank(x1, x2, self._tri1, self._uni1, self._tri2, self._uni2, self._trio, self._unio,
                             self.rule_index)
        if not all(map(math.isfinite, y.tolist())):
            raise MeasurementError(f"{self.source}: NaN input (x1={x1}, x2={x2})")
        return y

    evaluate = __call__

    def __repr__(self) -> str:
        return f"JointFuzzySystems({len(self.systems)} joints, from {self.source})"


def load_fls1(path: str | Path | None = None) -> JointFuzzySystems:
    """FLS 1 (Table 1): ``K1 = fls1(e, ė)`` per joint. Default: the shipped file."""
    return JointFuzzySystems.from_toml(FLS1_PATH if path is None else path)


def load_fls2(path: str | Path | None = None) -> JointFuzzySystems:
    """FLS 2 (Table 2): ``Km = fls2(τ̂_load, τ̂_load)`` per joint, paired as the file says."""
    return JointFuzzySystems.from_toml(FLS2_PATH if path is None else path)


# ---- parsing and validation ----------------------------------------------------------------------


def _read_toml(path: Path) -> dict:
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ParameterError(f"{path}: no such fuzzy-system file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: invalid TOML: {exc}") from None


def _reject_unknown(src: str, where: str, table: dict, allowed: set[str]) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ParameterError(f"{src}: [{where}] has unknown keys {unknown}; allowed: {sorted(allowed)}")


def _system_from_doc(src: str, doc: dict, joint: int | None) -> FuzzySystem:
    _reject_unknown(src, "top level", doc, _TOP_KEYS)
    for key in ("input1", "input2", "output", "rules"):
        if not isinstance(doc.get(key), dict):
            raise ParameterError(f"{src}: missing table [{key}]")
    joints = doc.get("joints", {})
    if not isinstance(joints, dict):
        raise ParameterError(f"{src}: [joints] must be a table of per-joint overrides")
    override = {}
    if joint is not None:
        override = joints.get(str(joint), {})
        if not isinstance(override, dict):
            raise ParameterError(f"{src}: [joints.{joint}] must be a table")
        _reject_unknown(src, f"joints.{joint}", override, {"input1", "input2", "output"})
    variables = []
    for key in ("input1", "input2", "output"):
        where = key if joint is None else f"{key} (joint {joint})"
        ov = override.get(key, {})
        if not isinstance(ov, dict):
            raise ParameterError(f"{src}: [joints.{joint}.{key}] must be a table")
        _reject_unknown(src, f"joints.{joint}.{key}", ov, _OVERRIDE_KEYS)
        variables.append(_variable(src, key, where, doc[key], ov))
    rules = doc["rules"]
    _reject_unknown(src, "rules", rules, {"table"})
    if "table" not in rules:
        raise ParameterError(f"{src}: [rules] needs `table`, a list of rows of output labels")
    name = str(doc.get("name", Path(src).stem))
    if joint is not None:
        name = f"{name}[joint {joint}]"
    return FuzzySystem(*variables, rules["table"], name=name, source=src)


def _floats(src: str, field: str, value, shape_desc: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{src}: {field} must be {shape_desc} of numbers, got {value!r}") from None
    if not np.isfinite(a).all():
        raise ParameterError(f"{src}: {field} must be finite, got {value!r}")
    return a


def _variable(src: str, key: str, where: str, spec: dict, override: dict) -> FuzzyVariable:
    _reject_unknown(src, key, spec, _VARIABLE_KEYS)
    for req in ("labels", "universe"):
        if req not in spec:
            raise ParameterError(f"{src}: [{key}] needs `{req}`")
    labels = spec["labels"]
    if (not isinstance(labels, list) or len(labels) < 2
            or not all(isinstance(s, str) and s for s in labels)):
        raise ParameterError(f"{src}: [{key}].labels must list at least 2 non-empty strings, got {labels!r}")
    if len(set(labels)) != len(labels):
        raise ParameterError(f"{src}: [{key}].labels has duplicates: {labels!r}")
    n = len(labels)
    base_uni = _universe(src, f"[{key}].universe", spec["universe"])
    if "peaks" in spec and "triangles" in spec:
        raise ParameterError(f"{src}: [{key}] gives both `peaks` and `triangles`; give one")
    base_tri = _shape(src, f"[{key}]", spec, n, base_uni)
    if override:
        if "peaks" in override and "triangles" in override:
            raise ParameterError(f"{src}: [{where}] override gives both `peaks` and `triangles`; give one")
        uni = _universe(src, f"[{where}].universe", override["universe"]) if "universe" in override else base_uni
        if "peaks" in override or "triangles" in override:
            tri = _shape(src, f"[{where}]", override, n, uni)
        else:  # carry the shared shape over to the new universe by the affine map
            lo0, hi0 = base_uni
            lo, hi = uni
            tri = lo + (base_tri - lo0) * ((hi - lo) / (hi0 - lo0))
    else:
        uni, tri = base_uni, base_tri
    tri = np.ascontiguousarray(tri, np.float64)
    tri.setflags(write=False)
    return FuzzyVariable(str(spec.get("name", key)), str(spec.get("unit", "")), uni, tuple(labels), tri)


def _universe(src: str, field: str, value) -> tuple[float, float]:
    u = _floats(src, field, value, "a pair [lo, hi]")
    if u.shape != (2,) or not u[0] < u[1]:
        raise ParameterError(f"{src}: {field} must be [lo, hi] with lo < hi, got {value!r}")
    return float(u[0]), float(u[1])


def _shape(src: str, where: str, spec: dict, n: int, uni: tuple[float, float]) -> np.ndarray:
    """Triangles from `triangles`, from `peaks` (a partition), or an even partition of the universe."""
    if "triangles" in spec:
        tri = _floats(src, f"{where}.triangles", spec["triangles"], "a list of [a, b, c]")
        if tri.shape != (n, 3):
            raise ParameterError(f"{src}: {where}.triangles must have {n} rows [a, b, c] (one per label), "
                                 f"got shape {tri.shape}")
        return tri
    if "peaks" in spec:
        peaks = _floats(src, f"{where}.peaks", spec["peaks"], "a list")
        if peaks.shape != (n,):
            raise ParameterError(f"{src}: {where}.peaks must have {n} entries (one per label), got {peaks.shape}")
    else:
        peaks = np.linspace(uni[0], uni[1], n)
    if not (np.diff(peaks) > 0).all():
        raise ParameterError(f"{src}: {where}.peaks must increase strictly, got {peaks.tolist()}")
    ext = np.concatenate([[peaks[0]], peaks, [peaks[-1]]])
    return np.stack([ext[:-2], ext[1:-1], ext[2:]], axis=1)


def _check_variable(src: str, key: str, var: FuzzyVariable, role: str) -> None:
    tri = np.asarray(var.triangles, np.float64)
    n = len(var.labels)
    lo, hi = var.universe
    if tri.shape != (n, 3):
        raise ParameterError(f"{src}: [{key}] needs {n} triangles (one per label), got shape {tri.shape}")
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    bad = np.flatnonzero(~((a <= b) & (b <= c) & (a < c)))
    if bad.size:
        k = int(bad[0])
        raise ParameterError(f"{src}: [{key}] set {var.labels[k]!r} breakpoints must satisfy a <= b <= c and "
                             f"a < c (non-monotone), got {tri[k].tolist()}")
    if not (np.diff(b) > 0).all():
        raise ParameterError(f"{src}: [{key}] peaks must increase strictly in label order "
                             f"(non-monotone breakpoints), got {b.tolist()}")
    if not ((lo <= b) & (b <= hi)).all():
        raise ParameterError(f"{src}: [{key}] peaks {b.tolist()} must lie in the universe [{lo}, {hi}]")
    if role == "output":
        if not ((lo <= a) & (c <= hi)).all():
            raise ParameterError(f"{src}: [{key}] output sets must lie inside the universe [{lo}, {hi}], "
                                 f"got {tri.tolist()}")
        # a vertical edge inside the universe would make the aggregate discontinuous
        vert = np.flatnonzero(((a == b) & (b > lo)) | ((b == c) & (b < hi)))
        if vert.size:
            k = int(vert[0])
            raise ParameterError(f"{src}: [{key}] set {var.labels[k]!r} has a vertical edge inside the universe "
                                 f"({tri[k].tolist()}); only the sets at the universe ends may have a == b or b == c")
    else:
        # every point of the universe must belong to some set with membership > 0 (first and
        # last sets are shoulders), so that some rule always fires. The uncovered part of
        # [lo, hi] is closed; if not empty its lowest point is lo or a right foot c_k, so
        # checking those points (and hi) is exact.
        for x in [lo, hi, *c.tolist()]:
            if lo <= x <= hi and max(_membership(x, tri, k, n) for k in range(n)) <= 0.0:
                raise ParameterError(f"{src}: [{key}] sets leave a gap at {x} [{var.unit}]: every point of the "
                                     f"universe [{lo}, {hi}] must belong to some set (neighbouring sets must overlap)")


def _membership(x: float, tri: np.ndarray, k: int, n: int) -> float:
    return float(_k._membership(float(x), float(tri[k, 0]), float(tri[k, 1]), float(tri[k, 2]), k == 0, k == n - 1))


def _check_rules(src: str, table, in1: FuzzyVariable, in2: FuzzyVariable, out: FuzzyVariable) -> tuple:
    n1, n2 = len(in1.labels), len(in2.labels)
    if not isinstance(table, (list, tuple)) or len(table) != n1:
        got = len(table) if isinstance(table, (list, tuple)) else type(table).__name__
        raise ParameterError(f"{src}: [rules].table must have {n1} rows (one per {in1.name} label), got {got}")
    rows = []
    for r, row in enumerate(table):
        if not isinstance(row, (list, tuple)) or len(row) != n2:
            got = len(row) if isinstance(row, (list, tuple)) else type(row).__name__
            raise ParameterError(f"{src}: [rules].table row {r + 1} ({in1.name} = {in1.labels[r]}) must have {n2} "
                                 f"entries (one per {in2.name} label), got {got}")
        for s, cell in enumerate(row):
            if cell not in out.labels:
                raise ParameterError(
                    f"{src}: [rules].table row {r + 1} column {s + 1} ({in1.name} = {in1.labels[r]}, "
                    f"{in2.name} = {in2.labels[s]}): unknown output label {cell!r}; labels: {', '.join(out.labels)}")
        rows.append(tuple(row))
    return tuple(rows)


def _one_based(src: str, field: str, value, n: int) -> tuple[int, ...]:
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= n for v in value)):
        raise ParameterError(f"{src}: {field} must list {n} joint numbers in 1..{n}, got {value!r}")
    return tuple(v - 1 for v in value)


def _check_pairing(src: str, field: str, value, n: int) -> tuple[int, ...]:
    if value is None:
        return tuple(range(n))
    value = tuple(int(v) for v in value)
    if len(value) != n or not all(0 <= v < n for v in value):
        raise ParameterError(f"{src}: {field} must give {n} joint indices in 0..{n - 1}, got {value!r}")
    return value
