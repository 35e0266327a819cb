"""Numba kernels of the Mamdani engine in :mod:`hydroarm.control.fuzzy` (private).

Mamdani inference with triangular membership functions, min for AND, max aggregation and an
*exact* centroid. The aggregated output ``μ(y) = max_k min(h_k, tri_k(y))`` (``h_k`` the
strength of output set ``k``) is piecewise linear. Each clipped set ``min(h_k, tri_k)`` is linear
between its four vertices ``a``, ``a + h (b - a)``, ``c - h (c - b)``, ``c`` (zero outside
``[a, c]``). The vertices of all firing sets, sorted, cut ``[lo, hi]`` into segments on which
every clipped set is one straight line, so ``μ`` is the upper envelope of a few lines there:
convex, with a kink wherever the envelope passes from one line to a steeper one. The sweep
follows that envelope from the segment's left end (the highest line, the steeper one on a tie),
jumping each time to the line it meets first, and integrates each straight piece exactly:

    ∫ μ dy  = Σ Δ (μ0 + μ1) / 2,      ∫ y μ dy = Σ Δ [μ0 (2 y0 + y1) + μ1 (y0 + 2 y1)] / 6.

Lines are evaluated at the segment ends from the inside, so a vertical edge (``a == b`` or
``b == c``) is a jump, not a ramp; parts of sets beyond the universe do not count. The result is
exact up to round-off (a few ulps of the output universe). With the usual partition (each set
overlaps only its neighbours) a segment holds at most two lines, which meet at most once: that
case is done in closed form. Scratch for the vertices and lines is allocated once per bank
evaluation, not per joint.

Array layout (one row per joint ``j``; a single system is the case of one row):

- ``tri1[j, k] = (a, b, c)``: input-1 set ``k`` rises on [a, b], falls on [b, c]. The first
  and last sets of an input are shoulders: membership 1 below / above their peak ``b``.
- ``uni1[j] = (lo, hi)``: inputs are clipped to the universe before fuzzification.
- ``tri2``, ``uni2``: the same for input 2; ``trio``, ``unio`` for the output (no shoulders).
- ``rules[r1, r2]``: index of the output set of the rule (input-1 set r1 AND input-2 set r2).

The compiled evaluation reads these tables flattened into one float and one int array
(:func:`pack_fls`; :func:`evaluate_bank` packs its arguments the same way) by offsets, since
building views and reshapes of them costs more than the inference itself.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_H = 10  # header of the int pack: nj, n1, n2, n_out, then the float offsets of the six tables


@njit(cache=True, fastmath=False, error_model="numpy")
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


def _scratch_size(n_out: int, n2: int) -> int:
    """Length of the float scratch of one joint's evaluation: strengths, input-2 memberships,
    vertices (4 per set + 2), parameters of the firing sets (7 each), line ends (2 per set)."""
    return n_out + n2 + 13 * n_out + 2


_scratch = njit(cache=True)(_scratch_size)


@njit(cache=True, fastmath=False, error_model="numpy")
def _piece(y0: float, y1: float, m0: float, m1: float) -> tuple[float, float]:
    """(2 ∫ μ, 6 ∫ y μ) over [y0, y1] of the straight piece from (y0, m0) to (y1, m1)."""
    d = y1 - y0
    return d * (m0 + m1), d * (m0 * (2.0 * y0 + y1) + m1 * (y0 + 2.0 * y1))


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _centroid_ws(w: np.ndarray, n: int, base: int, ft: np.ndarray, to: int, lo: float, hi: float) -> float:
    """Exact centroid of max_k min(w[k], tri_k) over [lo, hi] for the ``n`` strengths ``w[:n]`` and
    the output sets ``tri_k = ft[to + 3 k : to + 3 k + 3]``; NaN if nothing fires.
    ``w[base:base + 13 n + 2]`` is scratch.

    Flat arrays and offsets rather than views and reshapes, which cost more than the arithmetic."""
    ps = base + 4 * n + 2  # w[base:ps]: sorted vertices inside (lo, hi); w[ps:ps + 7 n]: (a, c, h, l,
    lu = ps + 7 * n  # r, 1 / (b - a), 1 / (c - b)) of each firing set; w[lu:lu + n], w[lv:lv + n]:
    lv = lu + n  # line values at a segment's ends
    na = 0
    top = base  # end of the sorted vertices
    for k in range(n):
        h = w[k]
        if not h > 0.0:
            continue
        a, b, c = ft[to + 3 * k], ft[to + 3 * k + 1], ft[to + 3 * k + 2]
        o = ps + 7 * na
        w[o] = a
        w[o + 1] = c
        w[o + 2] = h
        w[o + 3] = a + h * (b - a)  # where the rising edge meets the clip level
        w[o + 4] = c - h * (c - b)  # where the clip level meets the falling edge
        w[o + 5] = 1.0 / (b - a) if b > a else 0.0  # slopes (used only where the edge is not vertical)
        w[o + 6] = 1.0 / (c - b) if c > b else 0.0
        na += 1
        for e in (0, 3, 4, 1):  # vertices a, l, r, c
            y = w[o + e]
            if lo < y < hi:  # insertion into the sorted vertices
                r = top - 1
                while r >= base and w[r] > y:
                    w[r + 1] = w[r]
                    r -= 1
                w[r + 1] = y
                top += 1
    if na == 0:
        return np.nan
    area = 0.0
    moment = 0.0
    y0 = lo
    for q in range(base, top + 1):
        y1 = w[q] if q < top else hi
        if y1 <= y0:
            continue
        # the line of every set that is non-zero on (y0, y1), by its values at both ends
        mid = 0.5 * (y0 + y1)
        nl = 0
        for i in range(na):
            o = ps + 7 * i
            a = w[o]
            c = w[o + 1]
            if not (a < mid < c):
                continue
            if mid < w[o + 3]:  # rising edge (b > a here)
                g = w[o + 5]
                w[lu + nl] = (y0 - a) * g
                w[lv + nl] = (y1 - a) * g
            elif mid > w[o + 4]:  # falling edge (c > b here)
                g = w[o + 6]
                w[lu + nl] = (c - y0) * g
                w[lv + nl] = (c - y1) * g
            else:
                w[lu + nl] = w[o + 2]
                w[lv + nl] = w[o + 2]
            nl += 1
        if nl == 0:
            y0 = y1
            continue
        if nl <= 2:
            u0, v0 = w[lu], w[lv]
            if nl == 2:  # the usual case: two neighbouring sets, at most one crossing
                u1, v1 = w[lu + 1], w[lv + 1]
                du = u0 - u1
                dv = v1 - v0
                if (du > 0.0 and dv > 0.0) or (du < 0.0 and dv < 0.0):
                    t = du / (du + dv)
                    yc = y0 + t * (y1 - y0)
                    mc = u0 + t * (v0 - u0)
                    da, dm = _piece(y0, yc, max(u0, u1), mc)
                    area += da
                    moment += dm
                    y0 = yc
                    u0 = mc
                else:
                    u0 = max(u0, u1)
                v0 = max(v0, v1)
            da, dm = _piece(y0, y1, u0, v0)
            area += da
            moment += dm
            y0 = y1
            continue
        # upper envelope: start on the highest line at y0 (the steeper on a tie); at fraction t of
        # the segment move to the line met first among the steeper ones, until none is left
        cur = 0
        for i in range(1, nl):
            if w[lu + i] > w[lu + cur] or (w[lu + i] == w[lu + cur] and w[lv + i] > w[lv + cur]):
                cur = i
        d = y1 - y0
        t0 = 0.0
        ya = y0
        ma = w[lu + cur]
        while True:
            uc = w[lu + cur]
            vc = w[lv + cur]
            nxt = -1
            tn = 2.0
            for i in range(nl):
                dv = w[lv + i] - vc
                if dv > 0.0:
                    du = uc - w[lu + i]  # >= 0 up to round-off: cur is highest at t0
                    t = du / (du + dv)
                    if t < t0:
                        t = t0
                    if t < tn or (t == tn and w[lv + i] > w[lv + nxt]):
                        tn = t
                        nxt = i
            if nxt < 0 or tn >= 1.0:
                da, dm = _piece(ya, y1, ma, vc)
                area += da
                moment += dm
                break
            yb = y0 + tn * d
            mb = uc + tn * (vc - uc)
            da, dm = _piece(ya, yb, ma, mb)
            area += da
            moment += dm
            cur = nxt
            t0 = tn
            ya = yb
            ma = mb
        y0 = y1
    if area <= 0.0:
        return np.nan
    out = moment / (3.0 * area)  # (6 ∫ y μ) / (3 · 2 ∫ μ)
    # round-off can put the centroid an ulp outside the universe; the exact value is inside
    if out < lo:
        out = lo
    elif out > hi:
        out = hi
    return out


@njit(cache=True, fastmath=False, error_model="numpy")
def _centroid(strength: np.ndarray, trio: np.ndarray, lo: float, hi: float) -> float:
    """Exact centroid of max_k min(strength[k], tri_k) over [lo, hi] (output sets ``trio``, shape
    (n, 3)); NaN if nothing fires. :func:`_centroid_ws` with its own scratch, for tests."""
    n = strength.shape[0]
    w = np.empty(14 * n + 2, np.float64)
    w[:n] = strength
    return _centroid_ws(w, n, n, np.ascontiguousarray(trio).ravel(), 0, lo, hi)


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _strengths_ws(x1: float, x2: float, j: int, f: np.ndarray, h: np.ndarray, w: np.ndarray) -> None:
    """Strength of each output set of system ``j`` of the packed bank ``f, h`` (:func:`pack_fls`)
    into ``w[:n_out]``: max over its rules of min(μ1, μ2) (Mamdani min/max).
    ``w[n_out:n_out + n2]`` holds the input-2 memberships."""
    n1, n2, n_out = h[1], h[2], h[3]
    t1 = h[4] + 3 * n1 * j
    t2 = h[6] + 3 * n2 * j
    x1 = min(max(x1, f[h[5] + 2 * j]), f[h[5] + 2 * j + 1])
    x2 = min(max(x2, f[h[7] + 2 * j]), f[h[7] + 2 * j + 1])
    for k in range(n2):
        o = t2 + 3 * k
        w[n_out + k] = _membership(x2, f[o], f[o + 1], f[o + 2], k == 0, k == n2 - 1)
    for k in range(n_out):
        w[k] = 0.0
    for r in range(n1):
        o = t1 + 3 * r
        m1 = _membership(x1, f[o], f[o + 1], f[o + 2], r == 0, r == n1 - 1)
        if m1 <= 0.0:
            continue
        for s in range(n2):
            m2 = w[n_out + s]
            v = m2 if m2 < m1 else m1
            if v > 0.0:
                o = h[_H + r * n2 + s]
                if v > w[o]:
                    w[o] = v


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _eval_joint(a: float, b: float, j: int, f: np.ndarray, h: np.ndarray, w: np.ndarray) -> float:
    """Output of system ``j`` of the packed bank ``f, h`` at ``(a, b)``; ``w``: scratch
    (:func:`_scratch_size`)."""
    if a != a or b != b:
        return np.nan
    n_out = h[3]
    _strengths_ws(a, b, j, f, h, w)
    uo = h[9] + 2 * j
    return _centroid_ws(w, n_out, n_out + h[2], f, h[8] + 3 * n_out * j, f[uo], f[uo + 1])


@njit(cache=True, error_model="numpy")
def _pack(tri1, uni1, tri2, uni2, trio, unio, rules):
    """:func:`pack_fls` in compiled code, with each joint's own inputs (no pairing)."""
    nj, n1, n2, no = tri1.shape[0], tri1.shape[1], tri2.shape[1], trio.shape[1]
    f = np.concatenate((np.ascontiguousarray(tri1).ravel(), np.ascontiguousarray(uni1).ravel(),
                        np.ascontiguousarray(tri2).ravel(), np.ascontiguousarray(uni2).ravel(),
                        np.ascontiguousarray(trio).ravel(), np.ascontiguousarray(unio).ravel()))
    h = np.empty(_H + n1 * n2, np.int64)
    h[0], h[1], h[2], h[3] = nj, n1, n2, no
    h[4] = 0
    h[5] = h[4] + 3 * nj * n1
    h[6] = h[5] + 2 * nj
    h[7] = h[6] + 3 * nj * n2
    h[8] = h[7] + 2 * nj
    h[9] = h[8] + 3 * nj * no
    for r in range(n1):
        for s in range(n2):
            h[_H + r * n2 + s] = rules[r, s]
    return f, h


@njit(cache=True, fastmath=False, error_model="numpy")
def evaluate_bank(x1: np.ndarray, x2: np.ndarray, tri1: np.ndarray, uni1: np.ndarray, tri2: np.ndarray,
                  uni2: np.ndarray, trio: np.ndarray, unio: np.ndarray, rules: np.ndarray) -> np.ndarray:
    """Output of system ``j`` at ``(x1[j], x2[j])`` for every row ``j``; NaN for a NaN input."""
    f, h = _pack(tri1, uni1, tri2, uni2, trio, unio, rules)
    nj = x1.shape[0]
    out = np.empty(nj, np.float64)
    w = np.empty(_scratch(h[3], h[2]), np.float64)
    for j in range(nj):
        out[j] = _eval_joint(x1[j], x2[j], j, f, h, w)
    return out


@njit(cache=True, fastmath=False, error_model="numpy")
def strengths_bank(x1: float, x2: float, tri1: np.ndarray, uni1: np.ndarray, tri2: np.ndarray,
                   uni2: np.ndarray, rules: np.ndarray, n_out: int) -> np.ndarray:
    """Output-set strengths of one system (row 0 of the arrays), for inspection and tests."""
    f, h = _pack(tri1[:1], uni1[:1], tri2[:1], uni2[:1], np.zeros((1, n_out, 3)), np.zeros((1, 2)), rules)
    w = np.empty(n_out + h[2], np.float64)
    _strengths_ws(x1, x2, 0, f, h, w)
    return w[:n_out].copy()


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


@njit(cache=True, error_model="numpy")
def fls_eval(x1, x2, f, h):
    """evaluate_bank of a packed bank (:func:`pack_fls`) at the paired inputs."""
    nj, n1, n2, no = h[0], h[1], h[2], h[3]
    p = _H + n1 * n2  # pairings: h[p:p + nj] for input 1, h[p + nj:p + 2 nj] for input 2
    out = np.empty(nj, np.float64)
    w = np.empty(_scratch(no, n2), np.float64)
    for j in range(nj):
        out[j] = _eval_joint(x1[h[p + j]], x2[h[p + nj + j]], j, f, h, w)
    return out
