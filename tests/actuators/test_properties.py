"""Property tests: finite derivatives and physical pressures after a fixed RK4 step at 1e-4 s,
over the whole command, pressure and stroke envelope (hypothesis), and RK4 stability."""

from __future__ import annotations

import math

import numpy as np
from hydroarm.actuators import ArmActuators
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.actuators.actuator_helpers import PR, PS, rk4_amplification, rk4_step

ACTS = ArmActuators.paper()
LIM = ACTS.joint_limits
DT = 1e-4  # [s] the paper's fixed step
QD_MAX = 2.0  # [rad/s] joint speed envelope, 3× the paper's fastest reference (0.66 rad/s)
FLOOR = ACTS.fluid.cavitation_pressure
CEILING = ACTS.relief.cracking_pressure

pressure = st.one_of(
    st.floats(0.0, PS, allow_nan=False),
    st.sampled_from([0.0, PR, PS, 0.5 * (PS + PR), 1.0, PS - 1.0, PR + 1.0]),
)
command = st.one_of(st.floats(-15.0, 15.0, allow_nan=False), st.sampled_from([-15.0, 0.0, 15.0]))
fraction = st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 1.0, 0.5]))
speed = st.floats(-QD_MAX, QD_MAX, allow_nan=False)


@st.composite
def states(draw):
    s = np.array([draw(fraction) for _ in range(3)])
    q = LIM[:, 0] + s * (LIM[:, 1] - LIM[:, 0])
    qd = np.array([draw(speed) for _ in range(3)])
    p = np.array([draw(pressure) for _ in range(6)])
    if draw(st.booleans()):
        p[1::2] = p[0::2]  # ΔP = 0 across each actuator
    u = np.array([draw(command) for _ in range(3)])
    return q, qd, p, u


def _step(acts, q, qd, p, u, dt):
    """RK4 step of the pressures with the joints moving at constant speed."""

    def f(x):
        return np.concatenate([qd, acts.pressure_derivatives(x[:3], qd, x[3:], u)])

    x = rk4_step(f, np.concatenate([q, p]), dt)
    return x[3:]


@settings(max_examples=400, deadline=None, derandomize=True)
@given(states())
def test_derivatives_are_finite_everywhere(state):
    q, qd, p, u = state
    dp = ACTS.pressure_derivatives(q, qd, p, u)
    assert np.all(np.isfinite(dp)), (q, qd, p, u, dp)
    assert np.all(np.isfinite(ACTS.joint_torques(q, qd, p)))
    terms = ACTS.control_terms(q, qd, p, u)
    assert all(np.all(np.isfinite(t)) for t in terms)
    assert np.all(terms.F2 > 0.0)


@settings(max_examples=400, deadline=None, derandomize=True)
@given(states())
def test_pressures_stay_physical_after_an_rk4_step(state):
    """From any state in the envelope one RK4 step at 1e-4 s keeps every pressure inside
    [P_cav, P_crack] (never below the cavitation floor, never into the relief) and finite."""
    q, qd, p, u = state
    p1 = _step(ACTS, q, qd, p, u, DT)
    assert np.all(np.isfinite(p1))
    assert p1.min() >= FLOOR - 1.0, (q, qd, p, u, p1)  # 1 Pa of rounding
    assert p1.max() <= CEILING, (q, qd, p, u, p1)


def test_blocked_cylinder_at_its_stop_settles_without_chatter():
    """Cylinder at y = 0 (bore side at its dead volume, the stiffest chamber), q̇ = 0, full
    command: the driven chamber rises to Ps, the other falls to Pr, without oscillating and
    without passing them, and both settle where the laminar valve flow feeds the cross-port
    leakage: k u g'(0)/sqrt(p_t) ε = C_in (P1 − P2) with ε = Ps − P_high = P_low − Pr."""
    q = np.array([0.0, 0.5, LIM[2, 1]])
    qd = np.zeros(3)
    slope = 3.5e-8 * 15.0 * (45.0 / 32.0) / math.sqrt(5e5)
    eps = 1e-13 * (PS - PR) / (slope + 2e-13)  # ΔP = Ps − Pr − 2ε
    for u3 in (15.0, -15.0):
        u = np.array([0.0, 0.0, u3])
        p = np.array([51e5, 51e5, 51e5, 51e5, 40e5, 60e5])
        hist = [p[4:].copy()]
        for _ in range(3000):
            p = rk4_step(lambda x, u=u: ACTS.pressure_derivatives(q, qd, x, u), p, DT)
            hist.append(p[4:].copy())
        h = np.array(hist)
        d = np.diff(h, axis=0)
        for col in (0, 1):
            big = d[np.abs(d[:, col]) > 1e-3, col]
            assert np.count_nonzero(np.diff(np.sign(big))) <= 1, (u3, col)  # no chatter
        hi, lo = (0, 1) if u3 > 0 else (1, 0)
        assert h[:, hi].max() <= PS and h[:, lo].min() >= PR
        assert abs(h[-1, hi] - (PS - eps)) < 2.0 and abs(h[-1, lo] - (PR + eps)) < 2.0, (h[-1], eps)


def test_linearised_pressure_dynamics_are_rk4_stable_at_the_papers_step(rng):
    """Eigenvalues λ of ∂ṗ/∂p (finite differences) at random states of the envelope, biased to
    the stiff ones (stops, ΔP ≈ 0 at Ps or Pr, the cavitation band, full command), satisfy
    |R(λ dt)| ≤ 1 at dt = 1e-4 s."""
    worst = 0.0
    for k in range(600):
        q = rng.uniform(LIM[:, 0], LIM[:, 1])
        if k % 2 == 0:
            q = np.where(rng.random(3) < 0.5, LIM[:, 0], LIM[:, 1])
        qd = rng.uniform(-QD_MAX, QD_MAX, 3)
        p = rng.uniform(0.0, PS, 6)
        m = rng.random(6)
        p = np.where(m < 0.25, PS + rng.uniform(-6e5, 6e5, 6), p)
        p = np.where((m >= 0.25) & (m < 0.5), rng.uniform(0.0, 8e5, 6), p)
        u = np.where(rng.random(3) < 0.5, 15.0 * np.sign(rng.uniform(-1, 1, 3)), rng.uniform(-15, 15, 3))
        jac = np.empty((6, 6))
        for j in range(6):
            h = max(1.0, 1e-7 * abs(p[j]))
            pp, pm = p.copy(), p.copy()
            pp[j] += h
            pm[j] -= h
            jac[:, j] = (ACTS.pressure_derivatives(q, qd, pp, u) - ACTS.pressure_derivatives(q, qd, pm, u)) / (2 * h)
        lam = np.linalg.eigvals(jac)
        amp = np.abs(rk4_amplification(lam * DT))
        assert amp.max() <= 1.0 + 1e-9, (q, qd, p, u, lam)
        worst = max(worst, np.abs(lam).max())
    # the stiffest mode found is within a factor 2 of RK4's real-axis limit 2.785 / dt
    assert worst * DT < 2.785 / 1.5, worst
    assert worst * DT > 0.5  # the sampling did reach the stiff states
    assert math.isfinite(worst)
