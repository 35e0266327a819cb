"""Chamber pressure dynamics (Eq. 9–10), the cavitation floor and the relief ceiling."""

from __future__ import annotations

import math

import numpy as np
from hydroarm.actuators import Chamber, Fluid, ReliefValve

from tests.actuators.actuator_helpers import BETA, PR, PS, rk4_step


def test_flow_step_into_a_closed_chamber_raises_pressure_at_beta_q_over_v(acts):
    """Joint 1 blocked (q̇ = 0) at q = 0.3 rad, no leakage, valve step to +4 V."""
    plant = acts.replace(joint_1__internal_leakage=0.0)
    q = np.array([0.3, 0.0, 1.0])
    qd = np.zeros(3)
    u = np.array([4.0, 0.0, 0.0])
    p0 = np.array([30e5, 30e5, 51e5, 51e5, 41e5, 61e5])
    # closed form: V1 = V01 + D (q − q_min), Q1 = k_q u sqrt(Ps − P1)
    v1 = 1.2e-4 + 1.15e-4 * (0.3 + math.radians(120.0))
    q1 = 2.16e-8 * 4.0 * math.sqrt(PS - 30e5)
    dp = plant.pressure_derivatives(q, qd, p0, u)
    assert math.isclose(dp[0], BETA * q1 / v1, rel_tol=1e-12)
    # integrated: d sqrt(Ps − P1)/dt = −β k u / (2 V1)  ⇒  sqrt(Ps − P1(t)) linear in t
    p = p0.copy()
    dt = 1e-4
    for k in range(1, 51):
        p = rk4_step(lambda x: plant.pressure_derivatives(q, qd, x, u), p, dt)
        root = math.sqrt(PS - 30e5) - BETA * 2.16e-8 * 4.0 * k * dt / (2 * v1)
        assert math.isclose(p[0], PS - root * root, rel_tol=1e-9), (k, p[0])


def test_chamber_rate_is_beta_q_over_v_away_from_the_floor():
    fluid = Fluid()
    for q in (-3e-4, -1e-6, 0.0, 2e-5):
        r = Chamber.pressure_rate(50e5, 2.5e-4, q, fluid)
        assert math.isclose(r, BETA * q / 2.5e-4, rel_tol=1e-15, abs_tol=0.0)


def test_outflow_vanishes_smoothly_at_the_cavitation_floor():
    fluid = Fluid(cavitation_pressure=0.0, cavitation_band=2e5)
    vol, q = 1.2e-4, -1e-4
    full = BETA * q / vol
    p = np.linspace(-1e5, 3e5, 40001)
    r = np.asarray(Chamber.pressure_rate(p, vol, q, fluid))
    # zero at the floor, full above the band, monotone in between, pushed up below the floor
    assert Chamber.pressure_rate(0.0, vol, q, fluid) == 0.0
    assert np.all(r[p >= 2e5] == full)
    assert np.all(r[p < 0.0] > 0.0)
    assert np.all(np.diff(r) <= 0.0)
    # C¹: the slope of w(P) is continuous at both ends of the band (1 at the floor, 0 at the top)
    w = np.asarray(fluid.decompression_factor(p))
    dw = np.diff(w) / np.diff(p)
    assert np.max(np.abs(np.diff(dw))) * 2e5 < 1e-3
    # inflow is never reduced, not even below the floor
    assert Chamber.pressure_rate(-0.5e5, vol, 1e-4, fluid) == BETA * 1e-4 / vol


def test_relief_flow_is_zero_below_cracking_and_linear_beyond_the_band():
    relief = ReliefValve(cracking_pressure=110e5, smoothing_band=1e5, gain=8e-10)
    assert relief.flow(PS) == 0.0 and relief.flow(110e5) == 0.0
    assert math.isclose(relief.flow(110.5e5), 8e-10 * 0.5e5**2 / 2e5, rel_tol=1e-12)
    assert math.isclose(relief.flow(118e5), 8e-10 * (8e5 - 0.5e5), rel_tol=1e-12)
    p = np.linspace(109e5, 113e5, 40001)
    dq = np.diff(relief.flow(p)) / np.diff(p)
    assert np.all(dq >= 0.0) and dq.max() <= 8e-10 * (1 + 1e-9)
    assert np.max(np.abs(np.diff(dq))) < 1e-3 * 8e-10


def test_external_leakage_drains_to_return_pressure():
    c = Chamber(dead_volume=1e-4, external_leakage=2e-13)
    assert math.isclose(c.leakage_flow(52e5, PR), 2e-13 * 50e5, rel_tol=1e-15)
    assert c.volume(-1.0) == 1e-4  # travel beyond the stop is clipped
