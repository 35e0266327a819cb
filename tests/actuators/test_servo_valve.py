"""Servo valve flow law (Eq. 11–12), saturation, ξ factors and spool dynamics (Eq. 13)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydroarm.actuators import ArmActuators, ServoValve, Supply, flow_gain_as_printed

from tests.actuators.actuator_helpers import PR, PS, rk4_step

SUPPLY = Supply()


def test_flows_equal_printed_eq_11_12_away_from_the_transition():
    valve = ServoValve(flow_gain=2.16e-8)
    # u > 0: supply → chamber 1, chamber 2 → return
    q1, q2 = valve.flows(6.0, 40.0e5, 30.0e5, SUPPLY)
    assert math.isclose(q1, 2.16e-8 * 6.0 * math.sqrt(PS - 40.0e5), rel_tol=1e-12)
    assert math.isclose(q2, 2.16e-8 * 6.0 * math.sqrt(30.0e5 - PR), rel_tol=1e-12)
    # u < 0: chamber 1 → return (Q1 < 0), supply → chamber 2 (Q2 < 0: "out of" is negative)
    q1, q2 = valve.flows(-4.0, 40.0e5, 30.0e5, SUPPLY)
    assert math.isclose(q1, -2.16e-8 * 4.0 * math.sqrt(40.0e5 - PR), rel_tol=1e-12)
    assert math.isclose(q2, -2.16e-8 * 4.0 * math.sqrt(PS - 30.0e5), rel_tol=1e-12)
    # the unregularised printed law gives the same numbers here
    np.testing.assert_allclose(
        valve.flows_printed(-4.0, 40.0e5, 30.0e5, SUPPLY), (q1, q2), rtol=1e-12
    )


def test_zero_command_gives_zero_flow_at_any_pressure(rng):
    valve = ServoValve(flow_gain=3.5e-8)
    p1, p2 = rng.uniform(0, PS, (2, 500))
    q1, q2 = valve.flows(np.zeros(500), p1, p2, SUPPLY)
    assert np.all(q1 == 0.0) and np.all(q2 == 0.0)


def test_antisymmetry_u_to_minus_u_at_mirrored_pressures(rng):
    """Q(−u, Ps + Pr − P) = −Q(u, P), including the laminar region and ΔP = 0."""
    valve = ServoValve(flow_gain=3.5e-8)
    u = rng.uniform(-15, 15, 3000)
    p1, p2 = rng.uniform(0, PS, (2, 3000))
    p1[:200] = PS  # ΔP = 0 at the supply edge
    p2[200:400] = PR  # ΔP = 0 at the return edge
    q1, q2 = valve.flows(u, p1, p2, SUPPLY)
    m1, m2 = valve.flows(-u, PS + PR - p1, PS + PR - p2, SUPPLY)
    np.testing.assert_allclose(m1, -q1, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(m2, -q2, rtol=1e-12, atol=1e-18)


def test_command_saturates_at_15_volts():
    valve = ServoValve(flow_gain=2.16e-8)
    assert valve.flows(40.0, 30e5, 30e5, SUPPLY) == valve.flows(15.0, 30e5, 30e5, SUPPLY)
    assert valve.flows(-40.0, 30e5, 30e5, SUPPLY) == valve.flows(-15.0, 30e5, 30e5, SUPPLY)
    assert valve.saturate(-99.0) == -15.0


def test_xi_equals_flow_per_volt_and_respects_remark_2_floor():
    valve = ServoValve(flow_gain=3.5e-8)
    xi1, xi2 = valve.xi(40.0e5, 30.0e5, 1.0, SUPPLY, 1.0e4)
    assert math.isclose(xi1, 3.5e-8 * math.sqrt(PS - 40.0e5), rel_tol=1e-12)
    assert math.isclose(xi2, 3.5e-8 * math.sqrt(30.0e5 - PR), rel_tol=1e-12)
    xi1, xi2 = valve.xi(40.0e5, 30.0e5, -1.0, SUPPLY, 1.0e4)
    assert math.isclose(xi1, 3.5e-8 * math.sqrt(40.0e5 - PR), rel_tol=1e-12)
    assert math.isclose(xi2, 3.5e-8 * math.sqrt(PS - 30.0e5), rel_tol=1e-12)
    # chamber 1 at (and above) supply with the supply branch: ξ1 → floor, never 0 or NaN
    for p1 in (PS, PS + 5.0e5):
        xi1, _ = valve.xi(p1, 30.0e5, 1.0, SUPPLY, 1.0e4)
        assert xi1 == pytest.approx(3.5e-8 * 100.0, rel=1e-12)


def test_spool_step_response_matches_second_order_closed_form():
    acts = ArmActuators.paper(spool_dynamics=True)
    assert acts.n_spool_states == 6
    wn = acts.valve_1.spool_natural_frequency
    zeta = acts.valve_1.spool_damping
    u = np.array([5.0, -3.0, 20.0])  # the last one saturates at 15 V
    target = np.array([5.0, -3.0, 15.0])
    x = np.zeros(6)
    dt = 1e-5
    wd = wn * math.sqrt(1 - zeta**2)
    for k in range(1, 1501):
        x = rk4_step(lambda s: acts.spool_derivatives(s, u), x, dt)
        if k % 100 == 0:
            t = k * dt
            shape = 1 - math.exp(-zeta * wn * t) * (
                math.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * math.sin(wd * t)
            )
            np.testing.assert_allclose(x[:3], target * shape, rtol=1e-6, atol=1e-9)


def test_eq11_with_sqrt_2_over_rho_cannot_track_the_papers_sine_case():
    """Erratum (docs/paper-notes.md): Sec. 4's k_q must already contain sqrt(2/ρ).

    Case 2 asks q1 to follow 60° sin(πt/5): peak speed 60° · π/5 = 0.658 rad/s. A rotary actuator
    with no load and full command runs at v = k u sqrt((Ps − Pr)/2) / D (Q1 = Q2 = D v).
    """
    peak = math.radians(60.0) * math.pi / 5.0
    D = 1.15e-4
    head = math.sqrt((PS - PR) / 2.0)
    v_lumped = 2.16e-8 * 15.0 * head / D
    v_printed = flow_gain_as_printed(2.16e-8, 870.0) * 15.0 * head / D
    assert v_printed < 0.5 * peak < 5.0 * peak < v_lumped
    assert math.isclose(flow_gain_as_printed(2.16e-8, 870.0), 2.16e-8 * math.sqrt(2 / 870.0))


def test_eq11_with_literal_sign_function_would_draw_flow_from_a_pressurised_chamber():
    """Erratum (docs/paper-notes.md): Eq. 11 prints sign(x_v); read as ±1 both edges would be
    open at once and chamber 1 would *lose* fluid to the supply side for P1 > (Ps + Pr)/2."""
    k, u, p1 = 2.16e-8, 5.0, 80.0e5
    literal = k * u * (np.sign(u) * math.sqrt(PS - p1) + np.sign(-u) * math.sqrt(p1 - PR))
    step = ServoValve(flow_gain=k).flows(u, p1, 50e5, SUPPLY)[0]
    assert literal < 0.0 < step
