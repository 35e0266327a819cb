"""Numba kernels of the Mamdani engine in :mod:`hydroarm.control.fuzzy` (private).

Mamdani inference with triangular membership functions, min for AND, max aggregation and an
*exact* centroid. The aggregated output ``μ(y) = max_k min(h_k, tri_k(y))`` (``h_k`` the
strength of output set ``k``) is piecewise linear; its kinks are the vertices of each clipped
triangle and the points where two of the lines that make it up cross (rising edge, falling edge,
clip level of any two sets; crossings with the zero line are the vertices). With every such point
as a breakpoint ``μ`` is linear between consecutive breakpoints, so the area and first moment
follow exactly from the breakpoint values:

    ∫ μ dy  = Σ Δ (μ0 + μ1) / 2,      ∫ y μ dy = Σ Δ [μ0 (2 y0 + y1) + μ1 (y0 + 2 y1)] / 6.

The result is exact up to round-off (a few ulps of the output universe per breakpoint).

Array layout (one row per joint ``j``; a single system is the case of one row):

- ``tri1[j, k] = (a, b, c)``: input-1 set ``k`` rises on [a, b], falls on [b, c]. The first
  and last sets of an input are shoulders: membership 1 below / above their peak ``b``.
- ``uni1[j] = (lo, hi)``: inputs are clipped to the universe before fuzzification.
- ``tri2``, ``uni2``: the same for input 2; ``trio``, ``unio`` for the output (no shoulders).
- ``rules[r1, r2]``: index of the output set of the rule (input-1 set r1 AND input-2 set r2).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False)
def _membership(x: float, a: float, b: float, c: float, left_shoulder: bool, right_shoulder: bool) -> float:
    if x == b:
        return 1.0
    if x < b:
        if left_shoulder:
            return 1.0
        if x <= a:
            return 0.0
        return (x - a) / (b - a)
    if right_shoulder:
        return 1.0
    if x >= c:
        return 0.0
    return (c - x) / (c - b)


@njit(cache=True, fastmath=False)
def _clipped(y: float, a: float, b: float, c: float, h: float) -> float:
    """min(h, tri(y)) for a plain (non-shoulder) triangle."""
    if y <= a or y >= c:
        if y == b:  # degenerate edge a == b or b == c
            return h
        return 0.0
    if y == b:
        m = 1.0
    elif y < b:
        m = (y - a) / (b - a)
    else:
        m = (c - y) / (c - b)
    return m if m < h else h


@njit(cache=True, fastmath=False)
def _centroid(strength: np.ndarray, trio: np.ndarray, lo: float, hi: float) -> float:
    """Exact centroid of max_k min(strength[k], tri_k) over [lo, hi]; NaN if nothing fires."""
    n = strength.shape[0]
    active = np.empty(n, np.int64)
    na = 0
    for k in range(n):
        if strength[k] > 0.0:
            active[na] = k
            na += 1
    if na == 0:
        return np.nan
    # lines that make up each clipped set: mu = s * y + t
    # rising: s = 1/(b-a), t = -a/(b-a); falling: s = -1/(c-b), t = c/(c-b); clip: s = 0, t = h
    cap = 2 + 5 * na + 9 * na * na
    pts = np.empty(cap, np.float64)
    npts = 0
    pts[npts] = lo
    npts += 1
    pts[npts] = hi
    npts += 1
    ls = np.empty(3 * na, np.float64)
    lt = np.empty(3 * na, np.float64)
    lo_dom = np.empty(3 * na, np.float64)  # the piece of line u matters only on [lo_dom, hi_dom]
    hi_dom = np.empty(3 * na, np.float64)
    lv = np.zeros(3 * na, np.bool_)
    for i in range(na):
        k = active[i]
        a, b, c, h = trio[k, 0], trio[k, 1], trio[k, 2], strength[k]
        pts[npts] = a
        pts[npts + 1] = b
        pts[npts + 2] = c
        pts[npts + 3] = a + h * (b - a)
        pts[npts + 4] = c - h * (c - b)
        npts += 5
        if b > a:
            ls[3 * i] = 1.0 / (b - a)
            lt[3 * i] = -a / (b - a)
            lo_dom[3 * i] = a
            hi_dom[3 * i] = b
            lv[3 * i] = True
        if c > b:
            ls[3 * i + 1] = -1.0 / (c - b)
            lt[3 * i + 1] = c / (c - b)
            lo_dom[3 * i + 1] = b
            hi_dom[3 * i + 1] = c
            lv[3 * i + 1] = True
        ls[3 * i + 2] = 0.0
        lt[3 * i + 2] = h
        lo_dom[3 * i + 2] = a
        hi_dom[3 * i + 2] = c
        lv[3 * i + 2] = True
    # crossings of two sets' pieces: a kink of the max can only be where the active pieces of two
    # sets meet, i.e. inside both pieces' domains (a superset is harmless)
    for i in range(na):
        for j in range(i + 1, na):
            for u in range(3 * i, 3 * i + 3):
                if not lv[u]:
                    continue
                for v in range(3 * j, 3 * j + 3):
                    if not lv[v]:
                        continue
                    ds = ls[u] - ls[v]
                    if ds != 0.0:
                        y = (lt[v] - lt[u]) / ds
                        if (lo < y < hi and lo_dom[u] <= y <= hi_dom[u] and lo_dom[v] <= y <= hi_dom[v]):
                            pts[npts] = y
                            npts += 1
    p = pts[:npts]
    # insertion sort: a few dozen points, faster than a general sort at this size
    for q in range(1, npts):
        key = p[q]
        r = q - 1
        while r >= 0 and p[r] > key:
            p[r + 1] = p[r]
            r -= 1
        p[r + 1] = key
    # the aggregated membership max_k min(strength, tri_k) at each point (p[0] <= lo < hi), and
    # the trapezoids between successive distinct points
    area = 0.0
    moment = 0.0
    y0 = mu0 = 0.0
    for q in range(npts):
        y1 = p[q]
        if q > 0 and y1 <= y0:
            continue
        if y1 > hi:
            break
        mu1 = 0.0
        for i in range(na):
            k = active[i]
            m = _clipped(y1, trio[k, 0], trio[k, 1], trio[k, 2], strength[k])
            if m > mu1:
                mu1 = m
        if q > 0:
            d = y1 - y0
            area += 0.5 * d * (mu0 + mu1)
            moment += d * (mu0 * (2.0 * y0 + y1) + mu1 * (y0 + 2.0 * y1)) / 6.0
        y0 = y1
        mu0 = mu1
    if area <= 0.0:
        return np.nan
    out = moment / area
    # round-off can put the centroid an ulp outside the universe; the exact value is inside
    if out < lo:
        out = lo
    elif out > hi:
        out = hi
    return out


@njit(cache=True, fastmath=False)
def _strengths(x1: float, x2: float, tri1: np.ndarray, lo1: float, hi1: float, tri2: np.ndarray,
               lo2: float, hi2: float, rules: np.ndarray, n_out: int) -> np.ndarray:
    """Strength of each output set: max over its rules of min(μ1, μ2) (Mamdani min/max)."""
    x1 = min(max(x1, lo1), hi1)
    x2 = min(max(x2, lo2), hi2)
    n1 = tri1.shape[0]
    n2 = tri2.shape[0]
    mu2 = np.empty(n2, np.float64)
    for k in range(n2):
        mu2[k] = _membership(x2, tri2[k, 0], tri2[k, 1], tri2[k, 2], k == 0, k == n2 - 1)
    strength = np.zeros(n_out, np.float64)
    for r in range(n1):
        m1 = _membership(x1, tri1[r, 0], tri1[r, 1], tri1[r, 2], r == 0, r == n1 - 1)
        if m1 <= 0.0:
            continue
        for s in range(n2):
            w = mu2[s] if mu2[s] < m1 else m1
            if w > 0.0:
                o = rules[r, s]
                if w > strength[o]:
                    strength[o] = w
    return strength


@njit(cache=True, fastmath=False)
def evaluate_bank(x1: np.ndarray, x2: np.ndarray, tri1: np.ndarray, uni1: np.ndarray, tri2: np.ndarray,
                  uni2: np.ndarray, trio: np.ndarray, unio: np.ndarray, rules: np.ndarray) -> np.ndarray:
    """Output of system ``j`` at ``(x1[j], x2[j])`` for every row ``j``; NaN for a NaN input."""
    nj = x1.shape[0]
    out = np.empty(nj, np.float64)
    n_out = trio.shape[1]
    for j in range(nj):
        a = x1[j]
        b = x2[j]
        if a != a or b != b:
            out[j] = np.nan
            continue
        s = _strengths(a, b, tri1[j], uni1[j, 0], uni1[j, 1], tri2[j], uni2[j, 0], uni2[j, 1], rules, n_out)
        out[j] = _centroid(s, trio[j], unio[j, 0], unio[j, 1])
    return out


@njit(cache=True, fastmath=False)
def strengths_bank(x1: float, x2: float, tri1: np.ndarray, uni1: np.ndarray, tri2: np.ndarray,
                   uni2: np.ndarray, rules: np.ndarray, n_out: int) -> np.ndarray:
    """Output-set strengths of one system (row 0 of the arrays), for inspection and tests."""
    return _strengths(x1, x2, tri1[0], uni1[0, 0], uni1[0, 1], tri2[0], uni2[0, 0], uni2[0, 1], rules, n_out)


_H = 10  # header of the int pack: nj, n1, n2, n_out, then the float offsets of the six tables


def pack_fls(tri1, uni1, tri2, uni2, trio, unio, rules, pair1, pair2) -> tuple[np.ndarray, np.ndarray]:
    """(floats, ints) of a fuzzy bank: the tables of ``evaluate_bank`` flattened one after the
    other, and an int64 header (joints, labels of input 1, input 2, output, table offsets)
    followed by the rule table and the two 0-based input pairings."""
    tables = [np.ascontiguousarray(a, dtype=np.float64) for a in (tri1, uni1, tri2, uni2, trio, unio)]
    offsets = np.cumsum([0] + [a.size for a in tables])[:-1]
    nj, n1, n2, no = tri1.shape[0], tri1.shape[1], tri2.shape[1], trio.shape[1]
    rules = np.ascontiguousarray(rules, dtype=np.int64)
    if rules.shape != (n1, n2) or len(pair1) != nj or len(pair2) != nj:
        raise ValueError(f"inconsistent fuzzy bank: rules {rules.shape}, labels ({n1}, {n2}), {nj} joints")
    ints = np.concatenate([np.array([nj, n1, n2, no], np.int64), offsets.astype(np.int64), rules.ravel(),
                           np.asarray(pair1, np.int64), np.asarray(pair2, np.int64)])
    return np.concatenate([a.ravel() for a in tables]), ints


@njit(cache=True)
def fls_eval(x1, x2, f, h):
    """evaluate_bank of a packed bank (:func:`pack_fls`) at the paired inputs."""
    nj, n1, n2, no = h[0], h[1], h[2], h[3]
    tri1 = f[h[4]:h[4] + nj * n1 * 3].reshape((nj, n1, 3))
    uni1 = f[h[5]:h[5] + 2 * nj].reshape((nj, 2))
    tri2 = f[h[6]:h[6] + nj * n2 * 3].reshape((nj, n2, 3))
    uni2 = f[h[7]:h[7] + 2 * nj].reshape((nj, 2))
    trio = f[h[8]:h[8] + nj * no * 3].reshape((nj, no, 3))
    unio = f[h[9]:h[9] + 2 * nj].reshape((nj, 2))
    rules = h[_H:_H + n1 * n2].reshape((n1, n2))
    p1 = h[_H + n1 * n2:_H + n1 * n2 + nj]
    p2 = h[_H + n1 * n2 + nj:_H + n1 * n2 + 2 * nj]
    return evaluate_bank(x1[p1], x2[p2], tri1, uni1, tri2, uni2, trio, unio, rules)
