"""The compiled Mamdani engine (control/_fuzzy_kernel.py), which skips the rules whose input sets
do not fire, against a plain-Python evaluation of every rule of the table with the same
inference and the same exact centroid.

The reference below evaluates all n1 × n2 rules (min for AND, max aggregation), then the exact
centroid of the piecewise-linear aggregate over the output universe from every candidate
breakpoint (vertices of the clipped sets and every crossing of two of their lines), with Python
lists and ``sorted``, evaluating the aggregate at each end of a segment from inside it. A rule
with a zero membership has strength zero and cannot raise the max, so the strengths agree to the
last bit; the kernel's centroid follows the aggregate's envelope on fewer breakpoints, so the
two agree up to round-off, a few ulps of the output universe.
Inputs: random points inside and 30 % beyond the universes, every foot and peak of every set
(where the set of firing rules changes), the universe edges, ±inf and NaN; banks: the shipped
FLS 1 and FLS 2 (per-joint universes, crossed pairing) and random banks whose sets overlap
three or more at a time, with degenerate (right-angled) triangles and unequal set counts.
"""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.control import load_fls1, load_fls2
from hydroarm.control._fuzzy_kernel import evaluate_bank, fls_eval, pack_fls, strengths_bank
from hydroarm.control.fuzzy import JointFuzzySystems


def ref_membership(x, a, b, c, left, right):
    if x == b:
        return 1.0
    if x < b:
        if left:
            return 1.0
        if x <= a:
            return 0.0
        return (x - a) / (b - a)
    if right:
        return 1.0
    if x >= c:
        return 0.0
    return (c - x) / (c - b)


def ref_strengths(x1, x2, tri1, u1, tri2, u2, rules, n_out):
    x1 = min(max(x1, u1[0]), u1[1])
    x2 = min(max(x2, u2[0]), u2[1])
    n1, n2 = len(tri1), len(tri2)
    strength = [0.0] * n_out
    for r in range(n1):  # every rule of the table
        m1 = ref_membership(x1, *tri1[r], r == 0, r == n1 - 1)
        for s in range(n2):
            m2 = ref_membership(x2, *tri2[s], s == 0, s == n2 - 1)
            w = m2 if m2 < m1 else m1
            o = rules[r][s]
            if w > strength[o]:
                strength[o] = w
    return strength


def ref_clipped(y, a, b, c, h, side):
    """min(h, tri(y)) as the limit from the right (side > 0) or the left (side < 0), so that a
    vertical edge (a == b or b == c) is a jump between two breakpoints."""
    if (y < a or y >= c) if side > 0 else (y <= a or y > c):
        return 0.0
    m = (y - a) / (b - a) if (y < b if side > 0 else y <= b) else (c - y) / (c - b)
    return m if m < h else h


def ref_centroid(strength, trio, lo, hi):
    active = [k for k in range(len(strength)) if strength[k] > 0.0]
    if not active:
        return float("nan")
    pts = [lo, hi]
    lines = []  # per set: its (slope, intercept, lo, hi) pieces
    for k in active:
        a, b, c = trio[k]
        h = strength[k]
        pts += [a, b, c, a + h * (b - a), c - h * (c - b)]
        pieces = []
        if b > a:
            pieces.append((1.0 / (b - a), -a / (b - a), a, b))
        if c > b:
            pieces.append((-1.0 / (c - b), c / (c - b), b, c))
        pieces.append((0.0, h, a, c))
        lines.append(pieces)
    for i in range(len(active)):
        for j in range(i + 1, len(active)):
            for su, tu, lu, hu in lines[i]:
                for sv, tv, lv, hv in lines[j]:
                    if su - sv != 0.0:
                        y = (tv - tu) / (su - sv)
                        if lo < y < hi and lu <= y <= hu and lv <= y <= hv:
                            pts.append(y)
    area = moment = 0.0
    pts = sorted(y for y in pts if lo <= y <= hi)  # the centroid is over the universe only
    for y0, y1 in zip(pts[:-1], pts[1:], strict=True):
        if y1 <= y0:
            continue
        mu0 = max(0.0, *(ref_clipped(y0, *trio[k], strength[k], 1) for k in active))
        mu1 = max(0.0, *(ref_clipped(y1, *trio[k], strength[k], -1) for k in active))
        d = y1 - y0
        area += 0.5 * d * (mu0 + mu1)
        moment += d * (mu0 * (2.0 * y0 + y1) + mu1 * (y0 + 2.0 * y1)) / 6.0
    if area <= 0.0:
        return float("nan")
    return min(max(moment / area, lo), hi)


def ref_bank(x1, x2, tri1, uni1, tri2, uni2, trio, unio, rules):
    out = []
    for j in range(len(x1)):
        if x1[j] != x1[j] or x2[j] != x2[j]:
            out.append(float("nan"))
            continue
        s = ref_strengths(x1[j], x2[j], tri1[j].tolist(), uni1[j], tri2[j].tolist(), uni2[j],
                          rules.tolist(), trio.shape[1])
        out.append(ref_centroid(s, trio[j].tolist(), unio[j, 0], unio[j, 1]))
    return np.array(out)


def _shipped():
    fls1, fls2 = load_fls1(), load_fls2()
    crossed = JointFuzzySystems(fls2.systems, (2, 0, 1), (1, 2, 0), source="crossed")
    return [(b._tri1, b._uni1, b._tri2, b._uni2, b._trio, b._unio, b.rule_index, b._i1, b._i2)
            for b in (fls1, fls2, crossed)]


def _random_sets(rng, n, lo, hi, degenerate):
    """n triangles over [lo, hi] with peaks in increasing order, feet reaching past up to three
    neighbours (so up to four sets fire at once); right-angled sets when ``degenerate``."""
    peaks = np.sort(rng.uniform(lo, hi, n))
    peaks[0], peaks[-1] = lo, hi
    w = hi - lo
    tri = np.empty((n, 3))
    for k in range(n):
        tri[k] = peaks[k] - rng.uniform(0.05, 0.6) * w, peaks[k], peaks[k] + rng.uniform(0.05, 0.6) * w
        if degenerate and k % 3 == 1:
            tri[k, 0] = peaks[k]  # vertical rising edge
        if degenerate and k % 3 == 2:
            tri[k, 2] = peaks[k]  # vertical falling edge
    return tri


def _random_bank(rng, nj, n1, n2, no, degenerate):
    def universes(scale):
        lo = rng.uniform(-2.0, -0.5, nj) * scale
        return np.column_stack([lo, lo + rng.uniform(1.0, 3.0, nj) * scale])

    uni1, uni2, unio = universes(1.0), universes(7.0), universes(40.0)
    tri1 = np.stack([_random_sets(rng, n1, *uni1[j], degenerate) for j in range(nj)])
    tri2 = np.stack([_random_sets(rng, n2, *uni2[j], degenerate) for j in range(nj)])
    trio = np.stack([_random_sets(rng, no, *unio[j], degenerate) for j in range(nj)])
    rules = rng.integers(0, no, (n1, n2))
    return tri1, uni1, tri2, uni2, trio, unio, rules, rng.permutation(nj), rng.integers(0, nj, nj)


def _inputs(rng, tri, uni, n):
    """n inputs per joint (shape (n, nj)): random in and beyond the universe, then every foot and
    peak of every set and the universe edges, then ±inf."""
    nj = len(uni)
    w = uni[:, 1] - uni[:, 0]
    rand = rng.uniform(uni[:, 0] - 0.3 * w, uni[:, 1] + 0.3 * w, (n, nj))
    edges = np.concatenate([tri.reshape(nj, -1), uni], axis=1).T  # (points, nj)
    edges = edges[rng.permutation(len(edges))]
    inf = np.array([np.full(nj, np.inf), np.full(nj, -np.inf)])
    return np.concatenate([rand, edges, inf])


BANKS = [("fls1", 0), ("fls2", 1), ("crossed", 2)] + [(f"random{i}", None) for i in range(6)]


def _bank(name, index, rng):
    if index is not None:
        return _shipped()[index]
    i = int(name[-1])
    shapes = [(3, 7, 7, 7), (3, 5, 4, 6), (2, 3, 6, 2), (3, 9, 5, 8), (1, 4, 4, 5), (3, 6, 3, 9)]
    return _random_bank(rng, *shapes[i], degenerate=i % 2 == 1)


@pytest.mark.parametrize(("name", "index"), BANKS, ids=[b[0] for b in BANKS])
def test_engine_equals_the_full_rule_evaluation(name, index, rng):
    tri1, uni1, tri2, uni2, trio, unio, rules, p1, p2 = _bank(name, index, rng)
    f, h = pack_fls(tri1, uni1, tri2, uni2, trio, unio, rules, p1, p2)
    nj = len(uni1)
    a1 = _inputs(rng, tri1, uni1, 150)
    a2 = _inputs(rng, tri2, uni2, 150)
    # pair random rows of the two input lists, and every edge of input 1 against every edge of 2
    m = max(len(a1), len(a2))
    pairs = [(a1[k % len(a1)], a2[rng.integers(len(a2))]) for k in range(m)]
    pairs += [(a1[k], a2[i]) for k in range(150, len(a1)) for i in range(150, len(a2))][::3]
    nan = np.full(nj, 0.3)
    nan[0] = np.nan
    pairs += [(nan, a2[0]), (a1[0], nan)]
    span = unio[:, 1] - unio[:, 0]
    tol = 8 * np.finfo(float).eps * np.maximum(np.abs(unio).max(axis=1), span)
    worst = 0.0
    for x1, x2 in pairs:
        # x1, x2 are the inputs of the joints the pairing names
        y1, y2 = x1[p1], x2[p2]
        want = ref_bank(y1, y2, tri1, uni1, tri2, uni2, trio, unio, rules)
        got = fls_eval(x1, x2, f, h)
        direct = evaluate_bank(np.ascontiguousarray(y1), np.ascontiguousarray(y2), tri1, uni1, tri2, uni2,
                               trio, unio, rules)
        np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
        np.testing.assert_array_equal(got, direct)
        ok = ~np.isnan(want)
        err = np.abs(got - want)[ok]
        assert np.all(err <= tol[ok]), f"at x1={y1}, x2={y2}: engine {got}, full evaluation {want}"
        worst = max(worst, float(err.max(initial=0.0)))
    assert worst <= tol.max()


@pytest.mark.parametrize(("name", "index"), BANKS, ids=[b[0] for b in BANKS])
def test_strengths_equal_the_full_rule_strengths(name, index, rng):
    tri1, uni1, tri2, uni2, trio, unio, rules, _, _ = _bank(name, index, rng)
    a1 = _inputs(rng, tri1[:1], uni1[:1], 100)[:, 0]
    a2 = _inputs(rng, tri2[:1], uni2[:1], 100)[:, 0]
    n_out = trio.shape[1]
    for k in range(len(a1)):
        x1, x2 = a1[k], a2[(7 * k) % len(a2)]
        want = ref_strengths(x1, x2, tri1[0].tolist(), uni1[0], tri2[0].tolist(), uni2[0], rules.tolist(), n_out)
        got = strengths_bank(x1, x2, tri1, uni1, tri2, uni2, rules, n_out)
        np.testing.assert_array_equal(got, want)
