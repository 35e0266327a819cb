"""The exact centroid of the Mamdani aggregate (control/_fuzzy_kernel.py::_centroid) against a
dense-sampled integration with a derived error bound, at random strengths and output sets.

The brute force shares no code with the kernel: it cuts [lo, hi] at every vertex of every
clipped set (a, b, c, a + h (b - a), c - h (c - b)), samples each piece at N midpoints, takes
μ(y) = max_k min(h_k, tri_k(y)) at each, and sums with the midpoint rule. Between two such cuts
every clipped set is one straight line, so μ is the max of lines there: convex and piecewise
linear, its slope rising from s_min to s_max with kinks κ whose slope jumps J_κ add up to at most
s_max − s_min. Cutting at the vertices keeps the jumps of vertical edges (a == b, b == c) on the
cuts, where the midpoint rule never samples.

Error bound (midpoint rule, cell width δ = L / N on a piece of length L): a cell with a kink at
fraction θ errs by J min(θ, 1 − θ)² δ² / 2 ≤ J δ² / 8, a cell on one line not at all, so
|E_A| ≤ (s_max − s_min) δ² / 8. For y μ = (y ℓ + Σ J (y − κ)₊²) + Σ κ J (y − κ)₊: the first part
is C¹ with |g''| = 2 |μ'| ≤ 2 max |s| (error ≤ L δ² 2 max|s| / 24), the second a sum of hinges,
so |E_M| ≤ L δ² max|s| / 12 + Y (s_max − s_min) δ² / 8 with Y = max(|y|) on the piece. The
slopes are those of the clipped sets' lines on the piece (0 for a clip level or outside the
support). Moments are taken about the universe's middle y_m (y above is y − y_m, so Y ≤ half the
universe); the centroid y_m + M / A then errs by at most (|E_M| + |M / A| |E_A|) / (A − |E_A|). Cutting
at the clip points makes the bound scale with the strengths: a piece carrying a slope of 1/w
lies inside a ramp of length h w, so tiny strengths get a tiny absolute bound. On top the kernel
may be off by its own round-off, a few ulps of the universe: allowance 16 eps max(|lo|, |hi|).
"""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.control._fuzzy_kernel import _centroid

EPS = np.finfo(float).eps
N_CELLS = 3000  # midpoint cells per piece


def _clipped(y: np.ndarray, a: float, b: float, c: float, h: float) -> np.ndarray:
    up = (y - a) / (b - a) if b > a else np.where(y >= a, 1.0, 0.0)
    down = (c - y) / (c - b) if c > b else np.where(y <= c, 1.0, 0.0)
    return np.clip(np.minimum(np.minimum(up, down), h), 0.0, None)


def _slope(m: float, a: float, b: float, c: float, h: float) -> float:
    """Slope of min(h, tri) at a point m that is not a vertex."""
    if m <= a or m >= c:
        return 0.0
    if m < b and (m - a) / (b - a) < h:
        return 1.0 / (b - a)
    if m > b and (c - m) / (c - b) < h:
        return -1.0 / (c - b)
    return 0.0


def brute_centroid(strength, trio, lo, hi):
    """(centroid, error bound) by the midpoint rule on the pieces between vertices."""
    act = [k for k in range(len(strength)) if strength[k] > 0.0]
    cuts = [lo, hi]
    for k in act:
        a, b, c = trio[k]
        h = strength[k]
        cuts += [a, b, c, a + h * (b - a), c - h * (c - b)]
    cuts = np.unique(np.clip(cuts, lo, hi))
    y_ref = 0.5 * (lo + hi)  # moments about the universe's middle: a bound that ignores the offset
    A = M = EA = EM = 0.0
    u = (np.arange(N_CELLS) + 0.5) / N_CELLS
    for p, q in zip(cuts[:-1], cuts[1:], strict=True):
        L = q - p
        d = L / N_CELLS
        y = p + L * u
        mu = np.zeros_like(y)
        for k in act:
            mu = np.maximum(mu, _clipped(y, *trio[k], strength[k]))
        A += d * mu.sum()
        M += d * ((y - y_ref) * mu).sum()
        mid = 0.5 * (p + q)
        s = [0.0] + [_slope(mid, *trio[k], strength[k]) for k in act]
        jumps = max(s) - min(s)
        steep = max(abs(v) for v in s)
        Y = max(abs(p - y_ref), abs(q - y_ref))
        EA += jumps * d * d / 8.0
        EM += L * d * d * steep / 12.0 + Y * jumps * d * d / 8.0
    c = M / A
    return y_ref + c, (EM + abs(c) * EA) / (A - EA)


def _sets(rng, n, lo, hi, kind):
    """n output triangles over [lo, hi], peaks in increasing order, widths varied per set."""
    w = hi - lo
    if kind == "apart":  # supports that do not overlap (gaps where nothing fires)
        edges = np.sort(rng.uniform(lo, hi, 2 * n))
        tri = np.column_stack([edges[0::2], np.empty(n), edges[1::2]])
        tri[:, 1] = tri[:, 0] + rng.uniform(0.0, 1.0, n) * (tri[:, 2] - tri[:, 0])
        return tri
    peaks = np.sort(rng.uniform(lo, hi, n))
    left = rng.uniform(0.02, 0.7, n) * w
    right = rng.uniform(0.02, 0.7, n) * w
    if kind == "partition" and n > 1:  # the shipped shape: feet at the neighbours' peaks, ends vertical
        peaks = lo + w * np.sort(np.r_[0.0, rng.uniform(0.05, 0.95, n - 2), 1.0])
        ext = np.r_[peaks[0], peaks, peaks[-1]]
        return np.column_stack([ext[:-2], peaks, ext[2:]])
    tri = np.column_stack([peaks - left, peaks, peaks + right])
    if kind == "degenerate":  # vertical edges, inside the universe too
        for k in range(n):
            r = rng.integers(3)
            if r == 1:
                tri[k, 0] = tri[k, 1]
            elif r == 2:
                tri[k, 2] = tri[k, 1]
    if kind == "nested":  # one set inside another, and an exact duplicate
        if n >= 2:
            tri[1] = tri[0, 1] + np.array([-0.3, 0.0, 0.2]) * (tri[0, 2] - tri[0, 0])
        if n >= 3:
            tri[2] = tri[0]
    return tri


def _strengths(rng, n, kind):
    s = rng.uniform(0.0, 1.0, n)
    s[rng.random(n) < 0.35] = 0.0
    if kind == "one":
        s[:] = 0.0
        s[rng.integers(n)] = rng.choice([1.0, rng.uniform(0.01, 1.0), 1e-9])
    elif kind == "all":
        s = rng.uniform(0.01, 1.0, n)
    elif kind == "ones":
        s[rng.random(n) < 0.5] = 1.0
    elif kind == "tiny":
        s = s * 10.0 ** rng.uniform(-14.0, -4.0, n)
    elif kind == "mixed":  # tiny next to large
        s[rng.random(n) < 0.5] = 10.0 ** rng.uniform(-13.0, -6.0)
    if not (s > 0.0).any():
        s[rng.integers(n)] = rng.uniform(0.01, 1.0)
    return s


SHAPES = ["plain", "partition", "apart", "degenerate", "nested"]
STRENGTHS = ["random", "one", "all", "ones", "tiny", "mixed"]


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("kind", STRENGTHS)
def test_exact_centroid_equals_brute_force_within_the_derived_bound(shape, kind):
    rng = np.random.default_rng(100 * SHAPES.index(shape) + STRENGTHS.index(kind))
    worst = 0.0
    for _ in range(12):
        n = int(rng.integers(1, 10))
        lo = rng.uniform(-60.0, 40.0)
        hi = lo + rng.uniform(0.5, 250.0)
        trio = _sets(rng, n, lo, hi, shape)
        if shape == "plain" and rng.random() < 0.5:  # feet beyond the universe
            trio[0, 0] = lo - 0.3 * (hi - lo)
            trio[-1, 2] = hi + 0.2 * (hi - lo)
        s = _strengths(rng, n, kind)
        got = _centroid(s, trio, lo, hi)
        want, bound = brute_centroid(s, trio.tolist(), lo, hi)
        assert bound < 1e-6 * (hi - lo), "the test's bound is too loose to mean anything"
        tol = bound + 16 * EPS * max(abs(lo), abs(hi))
        assert abs(got - want) <= tol, (f"strengths {s.tolist()}, sets {trio.tolist()}, universe ({lo}, {hi}): "
                                        f"kernel {got!r}, brute force {want!r}, allowance {tol:.3g}")
        assert lo <= got <= hi
        worst = max(worst, abs(got - want) / (hi - lo))
    assert worst < 1e-6


def test_nothing_fires_gives_nan_and_a_lone_set_its_closed_form_centroid():
    trio = np.array([[0.0, 0.0, 2.0], [1.0, 3.0, 4.0], [3.0, 6.0, 6.0]])
    assert np.isnan(_centroid(np.zeros(3), trio, 0.0, 6.0))
    # a full triangle's centroid is (a + b + c) / 3, each set alone at strength 1
    for k in range(3):
        s = np.zeros(3)
        s[k] = 1.0
        assert _centroid(s, trio, 0.0, 6.0) == pytest.approx(trio[k].sum() / 3.0, rel=4 * EPS, abs=4 * EPS)
