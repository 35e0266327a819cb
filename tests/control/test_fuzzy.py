"""The Mamdani engine against an independent brute-force evaluation, and the shipped tables.

The brute force below shares no code with hydroarm.control.fuzzy: it reads the TOML files with
tomllib, builds the sets itself, evaluates memberships with np.interp on a dense output grid,
takes the max over the 49 rules one by one, and integrates with the trapezoid rule.

Error bound of the brute force (the engine's centroid is exact, so this is the whole allowance).
Composite trapezoid rule, uniform spacing h, on g continuous and piecewise C² with kinks κ where
the slope jumps by J_κ: a smooth cell errs by h³ |g''|/12, a cell with a kink at fraction θ by
J θ (1 − θ) h²/2 ≤ J h²/8 more. So |E| ≤ (hi − lo) h² max|g''| / 12 + Σ_κ |J_κ| h² / 8.
For the aggregate μ: g'' = 0 between kinks and |J| ≤ 2 S (S the steepest slope of any output
set), so |E_A| ≤ K S h² / 4 with K the number of kinks. For y μ: g'' = 2 μ', |J| ≤ 2 S Y with
Y = max(|lo|, |hi|), so |E_M| ≤ (hi − lo) S h² / 6 + K Y S h² / 4. The centroid c = M / A then
errs by at most (|E_M| + |c| |E_A|) / (A − |E_A|). K is bounded by the number of candidate
breakpoints, 2 + 5 n + 9 n² for n output sets.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hydroarm.control import FuzzySystem, JointFuzzySystems, load_fls1, load_fls2
from hydroarm.control.fuzzy import FLS1_PATH, FLS2_PATH
from hypothesis import given, settings
from hypothesis import strategies as st

from hydroarm.errors import MeasurementError, ParameterError

# ---- Tables 1 and 2 transcribed from the paper digest (independently of the TOML files) --------

TABLE1_PRINTED = """
NB | M   B  VB VVB VB B  M
NM | S   M  B  VB  B  M  S
NS | VS  S  M  B   M  S  VS
Z  | VVS VS S  M   S  VS VVS
PS | VS  S  M  B   M  S  VS
PM | S   M  B  VB  B  M  S
PB | M   B  VB VVB VB B  M
"""

TABLE2_PRINTED = """
NB | VB B  LB M  LB B  VB
NM | B  LB M  LM M  LB B
NS | LB M  LM S  LM M  LB
Z  | M  LM S  Z  S  LM M
PS | LB M  LM S  LM M  LB
PM | B  LB M  LM M  LB B
PB | VB B  LB M  LB B  VB
"""

INPUT_LABELS = ["NB", "NM", "NS", "Z", "PS", "PM", "PB"]


def parse_table(text: str) -> list[list[str]]:
    rows = []
    for line in text.strip().splitlines():
        head, cells = line.split("|")
        rows.append(cells.split())
    return rows


# ---- independent brute-force Mamdani ------------------------------------------------------------


def _triangles(spec: dict, override: dict, n: int) -> tuple[np.ndarray, tuple[float, float]]:
    lo0, hi0 = spec["universe"]

    def from_spec(s, lo, hi):
        if "triangles" in s:
            return np.array(s["triangles"], float)
        peaks = np.array(s["peaks"], float) if "peaks" in s else lo + (hi - lo) * np.arange(n) / (n - 1)
        left = np.r_[peaks[0], peaks[:-1]]
        right = np.r_[peaks[1:], peaks[-1]]
        return np.c_[left, peaks, right]

    base = from_spec(spec, lo0, hi0)
    if not override:
        return base, (lo0, hi0)
    lo, hi = override.get("universe", (lo0, hi0))
    if "peaks" in override or "triangles" in override:
        return from_spec(override, lo, hi), (lo, hi)
    return lo + (base - lo0) * (hi - lo) / (hi0 - lo0), (lo, hi)


def _input_mu(x: float, tri: np.ndarray) -> np.ndarray:
    n = len(tri)
    out = np.empty(n)
    for k, (a, b, c) in enumerate(tri):
        if k == 0:
            out[k] = np.interp(x, [b, c], [1.0, 0.0]) if c > b else float(x <= b)
        elif k == n - 1:
            out[k] = np.interp(x, [a, b], [0.0, 1.0]) if b > a else float(x >= b)
        else:
            out[k] = np.interp(x, [a, b, c], [0.0, 1.0, 0.0])
    return out


def _output_mu(y: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    up = np.clip((y - a) / (b - a), 0, 1) if b > a else (y >= a).astype(float)
    down = np.clip((c - y) / (c - b), 0, 1) if c > b else (y <= c).astype(float)
    return np.minimum(up, down)


class BruteForce:
    """Mamdani on a dense output grid, straight from the TOML text."""

    def __init__(self, path: Path, joint: int, n_grid: int = 400_001) -> None:
        doc = tomllib.loads(Path(path).read_text())
        ov = doc.get("joints", {}).get(str(joint), {})
        self.labels_out = doc["output"]["labels"]
        self.tri1, self.u1 = _triangles(doc["input1"], ov.get("input1", {}), len(doc["input1"]["labels"]))
        self.tri2, self.u2 = _triangles(doc["input2"], ov.get("input2", {}), len(doc["input2"]["labels"]))
        self.trio, self.uo = _triangles(doc["output"], ov.get("output", {}), len(self.labels_out))
        self.table = doc["rules"]["table"]
        self.y = np.linspace(self.uo[0], self.uo[1], n_grid)
        self.h = self.y[1] - self.y[0]
        self.out_mu = [_output_mu(self.y, *t) for t in self.trio]

    def __call__(self, x1: float, x2: float) -> tuple[float, float]:
        """(centroid, error bound)."""
        x1 = min(max(x1, self.u1[0]), self.u1[1])
        x2 = min(max(x2, self.u2[0]), self.u2[1])
        m1, m2 = _input_mu(x1, self.tri1), _input_mu(x2, self.tri2)
        agg = np.zeros_like(self.y)
        for r, row in enumerate(self.table):
            for s, label in enumerate(row):
                w = min(m1[r], m2[s])
                if w > 0:
                    agg = np.maximum(agg, np.minimum(w, self.out_mu[self.labels_out.index(label)]))
        A = np.trapezoid(agg, self.y)
        M = np.trapezoid(self.y * agg, self.y)
        c = M / A
        n = len(self.trio)
        K = 2 + 5 * n + 9 * n * n
        widths = np.r_[self.trio[:, 1] - self.trio[:, 0], self.trio[:, 2] - self.trio[:, 1]]
        S = 1.0 / widths[widths > 0].min()
        lo, hi = self.uo
        Y = max(abs(lo), abs(hi))
        EA = K * S * self.h**2 / 4
        EM = (hi - lo) * S * self.h**2 / 6 + K * Y * S * self.h**2 / 4
        return c, (EM + abs(c) * EA) / (A - EA)


@pytest.fixture(scope="module")
def fls1() -> JointFuzzySystems:
    return load_fls1()


@pytest.fixture(scope="module")
def fls2() -> JointFuzzySystems:
    return load_fls2()


CASES = [(FLS1_PATH, j) for j in (1, 2, 3)] + [(FLS2_PATH, j) for j in (1, 2, 3)]


@pytest.mark.parametrize(("path", "joint"), CASES, ids=lambda v: getattr(v, "stem", str(v)))
def test_engine_equals_brute_force_within_the_derived_bound(path, joint):
    system = FuzzySystem.from_toml(path, joint=joint)
    brute = BruteForce(path, joint)
    rng = np.random.default_rng(100 + joint)
    lo1, hi1 = brute.u1
    lo2, hi2 = brute.u2
    w1, w2 = hi1 - lo1, hi2 - lo2
    points = [(rng.uniform(lo1 - 0.2 * w1, hi1 + 0.2 * w1), rng.uniform(lo2 - 0.2 * w2, hi2 + 0.2 * w2))
              for _ in range(60)]
    # the breakpoints themselves, where the number of firing rules changes
    points += [(float(a), float(b)) for a in brute.tri1[:, 1][::2] for b in brute.tri2[:, 1][1::2]]
    points += [(lo1 + 0.37 * w1, 1e300), (-1e300, lo2 + 0.61 * w2)]
    worst = 0.0
    for x1, x2 in points:
        got = system(x1, x2)
        want, bound = brute(x1, x2)
        assert bound < 1e-4 * (brute.uo[1] - brute.uo[0]), "the test's bound is too loose to mean anything"
        assert abs(got - want) <= bound, f"at ({x1}, {x2}): engine {got!r}, brute force {want!r}, bound {bound:.3g}"
        worst = max(worst, abs(got - want))
    # the brute force converges to the engine, not just within the allowance
    assert worst < 1e-6 * (brute.uo[1] - brute.uo[0])


def test_single_rule_outputs_are_closed_form_centroids(fls1):
    """At input peaks one rule fires fully: the output is that set's centroid, exactly."""
    s = fls1.systems[0]  # K1 in [20, 200], peaks every 30
    assert s(0.0, 0.0) == pytest.approx(110.0, abs=1e-12)  # (Z, Z) -> M: symmetric triangle
    assert s(0.1, 0.0) == pytest.approx(200.0 - 30.0 / 3.0, abs=1e-12)  # (PB, Z) -> VVB: half triangle
    assert s(0.0, -0.5) == pytest.approx(20.0 + 30.0 / 3.0, abs=1e-12)  # (Z, NB) -> VVS
    assert np.array_equal(s.strengths(0.0, 0.0), [0, 0, 0, 1, 0, 0, 0])


def test_table1_orientation_gain_grows_with_error_and_falls_with_its_rate(fls1):
    s = fls1.systems[1]
    assert s(0.1, 0.0) > s(0.05, 0.0) > s(0.0, 0.0) > s(0.0, 0.25) > s(0.0, 0.5)


@given(e=st.floats(-0.3, 0.3), ed=st.floats(-1.5, 1.5), joint=st.integers(0, 2))
@settings(max_examples=300, deadline=None)
def test_table1_symmetry(fls1, e, ed, joint):
    s = fls1.systems[joint]
    base = s(e, ed)
    assert s(-e, ed) == pytest.approx(base, rel=1e-12, abs=1e-9)
    assert s(e, -ed) == pytest.approx(base, rel=1e-12, abs=1e-9)
    assert s(-e, -ed) == pytest.approx(base, rel=1e-12, abs=1e-9)


@given(t1=st.floats(-300, 300), t2=st.floats(-300, 300), joint=st.integers(0, 2))
@settings(max_examples=300, deadline=None)
def test_table2_symmetry(fls2, t1, t2, joint):
    s = fls2.systems[joint]
    base = s(t1, t2)
    assert s(-t1, t2) == pytest.approx(base, rel=1e-12, abs=1e-9)
    assert s(t1, -t2) == pytest.approx(base, rel=1e-12, abs=1e-9)


def test_table2_symmetric_under_swapping_the_inputs_when_universes_match(fls2):
    s = FuzzySystem.from_toml(FLS2_PATH)  # shared definition: both universes +-150 N*m
    rng = np.random.default_rng(7)
    for a, b in rng.uniform(-200, 200, (50, 2)):
        assert s(a, b) == pytest.approx(s(b, a), rel=1e-12, abs=1e-9)


finite = st.floats(allow_nan=False, allow_infinity=False) | st.sampled_from([1e300, -1e300, 1e-300, 0.0, -0.0])


@given(x1=finite, x2=finite, joint=st.integers(0, 2), which=st.sampled_from(["fls1", "fls2"]))
@settings(max_examples=500, deadline=None)
def test_outputs_inside_the_output_universe_for_any_finite_input(fls1, fls2, x1, x2, joint, which):
    s = (fls1 if which == "fls1" else fls2).systems[joint]
    y = s(x1, x2)
    lo, hi = s.output.universe
    assert lo <= y <= hi
    # saturation: beyond the universe an input acts as its edge
    u1, u2 = s.input1.universe, s.input2.universe
    assert y == s(min(max(x1, u1[0]), u1[1]), min(max(x2, u2[0]), u2[1]))


def test_infinite_inputs_saturate_and_nan_is_an_error(fls1):
    s = fls1.systems[0]
    assert s(math.inf, -math.inf) == s(0.1, -0.5)
    with pytest.raises(MeasurementError, match="NaN"):
        s(math.nan, 0.0)
    with pytest.raises(MeasurementError, match="NaN"):
        fls1(np.array([0.0, math.nan, 0.0]), np.zeros(3))


def test_bank_evaluates_each_joint_with_its_pairing(fls1, fls2):
    e = np.array([0.01, -0.04, 0.09])
    ed = np.array([0.3, -0.1, 0.0])
    assert np.array_equal(fls1(e, ed), [fls1.systems[i](e[i], ed[i]) for i in range(3)])
    tau = np.array([3.0, -80.0, 25.0])
    assert fls2.input1_joint == (1, 2, 1) and fls2.input2_joint == (0, 1, 2)
    want = [fls2.systems[0](tau[1], tau[0]), fls2.systems[1](tau[2], tau[1]), fls2.systems[2](tau[1], tau[2])]
    assert np.array_equal(fls2(tau, tau), want)
    with pytest.raises(MeasurementError, match="shape"):
        fls1(np.zeros(2), np.zeros(3))


def test_per_joint_universes_as_documented(fls1, fls2):
    assert [s.output.universe for s in fls1.systems] == [(20.0, 200.0), (20.0, 200.0), (5.0, 50.0)]
    assert all(s.input1.universe == (-0.1, 0.1) and s.input2.universe == (-0.5, 0.5) for s in fls1.systems)
    assert [(s.input1.universe, s.input2.universe) for s in fls2.systems] == [
        ((-150.0, 150.0), (-10.0, 10.0)), ((-40.0, 40.0), (-150.0, 150.0)), ((-150.0, 150.0), (-40.0, 40.0))]
    assert [s.output.universe for s in fls2.systems] == [(0.0, 100.0), (0.0, 100.0), (0.0, 25.0)]


# ---- the shipped tables are the paper's -----------------------------------------------------------


def test_shipped_table1_equals_the_printed_table(fls1):
    printed = parse_table(TABLE1_PRINTED)
    for s in fls1.systems:
        assert [list(r) for r in s.rules] == printed
        assert list(s.input1.labels) == INPUT_LABELS == list(s.input2.labels)
        assert list(s.output.labels) == ["VVS", "VS", "S", "M", "B", "VB", "VVB"]
    assert tomllib.loads(FLS1_PATH.read_text())["rules"]["table"] == printed


def test_shipped_table2_equals_the_printed_table_with_lm_read_as_ls(fls2):
    printed = parse_table(TABLE2_PRINTED)
    assert sum(row.count("LM") for row in printed) == 8  # the erratum: LM is not an output label
    corrected = [["LS" if c == "LM" else c for c in row] for row in printed]
    for s in fls2.systems:
        assert [list(r) for r in s.rules] == corrected
        assert list(s.output.labels) == ["Z", "S", "LS", "M", "LB", "B", "VB"]
        assert "LM" not in s.output.labels
    assert tomllib.loads(FLS2_PATH.read_text())["rules"]["table"] == corrected


def test_the_table_as_printed_is_rejected(tmp_path):
    text = FLS2_PATH.read_text()
    doc = tomllib.loads(text)
    printed = parse_table(TABLE2_PRINTED)
    start = text.index("table = [")
    end = text.index("]\n\n", start) + 2
    p = tmp_path / "printed.toml"
    p.write_text(text[:start] + "table = " + repr(printed) + "\n" + text[end:])
    assert tomllib.loads(p.read_text())["output"] == doc["output"]
    with pytest.raises(ParameterError, match=r"printed\.toml.*unknown output label 'LM'"):
        load_fls2(p)


# ---- validation of user files ---------------------------------------------------------------------


def _mutate(tmp_path: Path, old: str, new: str, source: Path = FLS1_PATH) -> Path:
    text = source.read_text()
    assert old in text, old
    p = tmp_path / "user_fls.toml"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize(("old", "new", "match"), [
    ('["M",   "B",  "VB", "VVB", "VB", "B",  "M"  ],  # e = NB', '["M", "B", "VB", "XXL", "VB", "B", "M"],',
     r"row 1 column 4 .*unknown output label 'XXL'; labels: VVS, VS"),
    ('    ["M",   "B",  "VB", "VVB", "VB", "B",  "M"  ],  # e = NB\n', "", r"\[rules\]\.table must have 7 rows"),
    ('["S",   "M",  "B",  "VB",  "B",  "M",  "S"  ],  # e = NM', '["S", "M", "B", "VB", "B", "M"],',
     r"row 2 .* must have 7 entries"),
    ('universe = [-0.1, 0.1]', 'universe = [0.1, -0.1]', r"\[input1\]\.universe must be \[lo, hi\] with lo < hi"),
    ('universe = [-0.1, 0.1]', 'universe = [-0.1, 0.1]\npeaks = [-0.1, -0.05, 0.0, -0.01, 0.02, 0.05, 0.1]',
     r"\[input1\]\.peaks must increase strictly"),
    ('universe = [-0.5, 0.5]', 'universe = [-0.5, 0.5]\ntriangles = [[-0.5, -0.5, -0.3], [-0.3, -0.35, 0.0], '
     '[-0.3, -0.1, 0.0], [-0.1, 0.0, 0.1], [0.0, 0.1, 0.3], [0.1, 0.3, 0.5], [0.3, 0.5, 0.5]]',
     r"\[input2\] set 'NM' breakpoints must satisfy a <= b <= c"),
    ('universe = [-0.5, 0.5]', 'universe = [-0.5, 0.5]\ntriangles = [[-0.5, -0.5, -0.3], [-0.5, -0.3, -0.1], '
     '[-0.3, -0.2, -0.1], [-0.1, 0.0, 0.1], [0.0, 0.1, 0.3], [0.1, 0.3, 0.5], [0.3, 0.5, 0.5]]',
     r"\[input2\] sets leave a gap at -0\.1"),
    ('universe = [20.0, 200.0]', 'universe = [20.0, 200.0]\ntriangles = [[20, 20, 50], [20, 50, 80], '
     '[50, 80, 110], [80, 110, 140], [110, 140, 170], [140, 170, 200], [170, 200, 230]]',
     r"\[output\] output sets must lie inside the universe"),
    ('universe = [20.0, 200.0]', 'universe = [20.0, 200.0]\ntriangles = [[20, 20, 50], [50, 50, 80], '
     '[50, 80, 110], [80, 110, 140], [110, 140, 170], [140, 170, 200], [170, 200, 200]]',
     r"\[output\] set 'VS' has a vertical edge inside the universe"),
    ('labels = ["NB", "NM", "NS", "Z", "PS", "PM", "PB"]\nuniverse = [-0.1, 0.1]',
     'labels = ["NB", "NM", "NS", "Z", "PS", "PM", "PB"]\nunivers = [-0.1, 0.1]',
     r"\[input1\] has unknown keys \['univers'\]"),
    ('labels = ["NB", "NM", "NS", "Z", "PS", "PM", "PB"]\nuniverse = [-0.5, 0.5]',
     'labels = ["NB", "NM", "NS", "Z", "PS", "PM", "NB"]\nuniverse = [-0.5, 0.5]',
     r"\[input2\]\.labels has duplicates"),
    ('[joints.3.output]', '[joints.4.output]', r"\[joints\] has entries \['4'\] but the arm has joints 1\.\.3"),
    ('[joints.3.output]\nuniverse = [5.0, 50.0]', '[joints.3.output]\nuniverse = [5.0, "fifty"]',
     r"\[output \(joint 3\)\]\.universe must be a pair"),
    ('\n[rules]\n', '\n[rulez]\n', r"top level\] has unknown keys \['rulez'\]"),
    ('[joints.3.output]', '[pairing]\ninput1 = [1, 2, 4]\n[joints.3.output]',
     r"pairing\.input1 must list 3 joint numbers in 1\.\.3"),
    ('universe = [-0.1, 0.1]', 'universe = [-0.1, nan]', r"\[input1\]\.universe must be finite"),
    ('\n[rules]\n', '\n[rules\n', r"invalid TOML"),
])
def test_invalid_files_raise_parameter_error_naming_file_and_field(tmp_path, old, new, match):
    p = _mutate(tmp_path, old, new)
    with pytest.raises(ParameterError, match=match) as info:
        load_fls1(p)
    msg = str(info.value)
    assert str(p) in msg and "\n" not in msg


def test_single_system_loader_validates_too(tmp_path):
    p = _mutate(tmp_path, 'universe = [20.0, 200.0]', 'universe = [20.0, 200.0]\n'
                'triangles = [[20, 20, 50], [20, 50, 80], [50, 80, 110], [80, 110, 140], [110, 140, 170], '
                '[140, 170, 200]]')
    with pytest.raises(ParameterError, match=r"user_fls\.toml: \[output\]\.triangles must have 7 rows"):
        FuzzySystem.from_toml(p)
    with pytest.raises(ParameterError, match="no such fuzzy-system file"):
        FuzzySystem.from_toml(tmp_path / "missing.toml")


def test_user_file_with_custom_sets_loads_and_is_used(tmp_path):
    """Non-uniform peaks in a user's file change the output exactly as the brute force says."""
    p = _mutate(tmp_path, 'universe = [-0.1, 0.1]', 'universe = [-0.1, 0.1]\n'
                'peaks = [-0.1, -0.04, -0.015, 0.0, 0.015, 0.04, 0.1]')
    custom = FuzzySystem.from_toml(p, joint=1)
    shipped = FuzzySystem.from_toml(FLS1_PATH, joint=1)
    assert custom(0.02, 0.1) != shipped(0.02, 0.1)
    want, bound = BruteForce(p, 1)(0.02, 0.1)
    assert abs(custom(0.02, 0.1) - want) <= bound
