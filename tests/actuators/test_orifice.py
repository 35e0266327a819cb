"""The regularised orifice law against the printed square root (Eq. 11–12)."""

from __future__ import annotations

import math

import numpy as np
from hydroarm.actuators import Orifice


def test_matches_printed_law_above_ten_transition_pressures(rng):
    orifice = Orifice(transition_pressure=5.0e5)
    dp = rng.uniform(10 * 5.0e5, 1.2e7, 2000) * rng.choice([-1.0, 1.0], 2000)
    dp = np.concatenate([dp, [10 * 5.0e5, -10 * 5.0e5, 1.0e7]])
    printed = np.sign(dp) * np.sqrt(np.abs(dp))
    rel = np.abs(orifice.root(dp) - printed) / np.abs(printed)
    assert rel.max() <= 1e-6, (dp[rel.argmax()], rel.max())


def test_printed_root_is_signed_sqrt():
    assert Orifice.root_printed(4.0e6) == 2000.0
    assert Orifice.root_printed(-9.0e4) == -300.0


def test_laminar_region_joins_sqrt_with_matching_value_slope_and_curvature():
    pt = 3.0e5
    orifice = Orifice(transition_pressure=pt)
    # derivatives of the laminar polynomial just below p_t vs sqrt just above, by finite
    # differences, against the closed forms of sqrt: 1/(2 sqrt p), −1/(4 p^1.5)
    h = 1e-5 * pt
    below = pt - 2 * h
    f = orifice.root
    slope_below = (f(pt - h) - f(pt - 3 * h)) / (2 * h)
    curv_below = (f(pt - h) - 2 * f(below) + f(pt - 3 * h)) / h**2
    p = below
    assert math.isclose(f(pt * (1 - 1e-12)), math.sqrt(pt), rel_tol=1e-9)
    assert math.isclose(slope_below, 0.5 / math.sqrt(p), rel_tol=1e-6)
    assert math.isclose(curv_below, -0.25 / p**1.5, rel_tol=2e-3)


def test_odd_strictly_increasing_and_finite_through_zero():
    orifice = Orifice(transition_pressure=5.0e5)
    x = np.linspace(-2.0e6, 2.0e6, 40001)
    r = orifice.root(x)
    assert np.all(np.isfinite(r))
    assert np.all(np.diff(r) > 0.0)
    np.testing.assert_allclose(orifice.root(-x), -r, rtol=0, atol=1e-12)
    assert orifice.root(0.0) == 0.0


def test_slope_at_zero_is_45_over_32_root_pt():
    pt = 5.0e5
    orifice = Orifice(transition_pressure=pt)
    h = 1.0
    fd = (orifice.root(h) - orifice.root(-h)) / (2 * h)
    assert math.isclose(fd, 45.0 / 32.0 / math.sqrt(pt), rel_tol=1e-9)
    assert math.isclose(orifice.laminar_slope, 45.0 / 32.0 / math.sqrt(pt), rel_tol=1e-15)
