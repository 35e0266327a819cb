"""RK4 plant integration against an adaptive reference, its convergence order, and energy."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pinocchio as pin
import pytest
from hydroarm.actuators import ArmActuators

from hydroarm.arm import load_arm
from hydroarm.sim.plant import Plant, integrate_reference, rk4_rigid
from tests.actuators import reference as ref_eq
from tests.sim.pinocchio_plant import PinocchioPlant

SEGMENTS = [(0.0, np.array([0.8, -0.6, 0.5])), (0.5, np.array([-0.7, 0.5, -0.4])),
            (1.0, np.array([0.5, 0.8, 0.6])), (1.5, np.array([-0.9, -0.4, -0.5]))]
T_END = 2.0


def u_at(t):
    u = SEGMENTS[0][1]
    for t0, uu in SEGMENTS:
        if t >= t0:
            u = uu
    return u


@pytest.fixture(scope="module")
def plant():
    return Plant(load_arm(payload_kg=5.0), ArmActuators.paper())


@pytest.fixture(scope="module")
def x0(plant):
    return plant.initial_state([0.1, 0.6, 1.2], [0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def reference(plant, x0):
    """solve_ivp (LSODA, rtol 1e-10) segment by segment, restarting at each command change."""
    x = x0.copy()
    for i, (t0, u) in enumerate(SEGMENTS):
        t1 = SEGMENTS[i + 1][0] if i + 1 < len(SEGMENTS) else T_END
        sol = integrate_reference(plant, x, lambda t, u=u: u, t1 - t0, rtol=1e-10, method="LSODA")
        x = sol.y[:, -1]
    return x


def rk4_final(plant, x0, dt):
    x = x0.copy()
    n_seg = int(round(0.5 / dt))
    for _, u in SEGMENTS:
        plant.step(x, u, dt, n_seg)
    return x


def test_rk4_matches_adaptive_reference(plant, x0, reference):
    x = rk4_final(plant, x0, 1e-4)
    assert np.abs(x[:3] - x0[:3]).max() > 0.05  # the arm really moved
    err = np.abs(x[:3] - reference[:3]).max()
    assert err <= 1e-6, err


def test_rk4_is_fourth_order():
    """Self-convergence: with x_h the state after 2 s at step h, (x_h − x_h/2) / (x_h/2 − x_h/4)
    → 2⁴ = 16 for a fourth-order method, at two successive pairs of halvings.

    The differences of successive runs need no reference solution, so the measure has no error
    floor of its own (an adaptive reference's ~1e-12 rad floor is what made an error-ratio test
    against ``solve_ivp`` sit at the edge of its window). With the real oil column (ω_h up to
    ~2000 rad/s) dt ≥ 1e-4 s is pre-asymptotic (fast transients after each command change, damped
    faster than dt⁴); a plant with 5 % of the bulk modulus puts the same code in its asymptotic
    range at dt = 5e-4 → 1.25e-4 s, where the ratios measure 15.8 and 16.0 (order 3.98–4.0). The
    window 16 ± 3 (order 3.7–4.25) leaves room for round-off and for the machine, and excludes
    every lower order (2³ = 8 and below). The whole state counts: angles [rad], velocities
    [rad/s] and pressures [MPa].

    Catches a wrong stage (a stage evaluated at x + h/2 k1 instead of x + h/2 k2, the last at
    x + h/2 k3), wrong weights, or a command applied at the wrong stage: each lowers the order.
    """
    acts = ArmActuators.paper()
    soft = Plant(load_arm(payload_kg=5.0), acts.replace(bulk_modulus=0.05 * acts.fluid.bulk_modulus))
    x0 = soft.initial_state([0.1, 0.6, 1.2], [0.0, 0.0, 0.0])
    scale = np.concatenate([np.ones(6), np.full(6, 1e-6)])
    xs = [rk4_final(soft, x0, dt) * scale for dt in (5e-4, 2.5e-4, 1.25e-4, 6.25e-5)]
    assert np.abs(xs[-1][:3] - x0[:3]).max() > 0.05  # the arm really moved
    diffs = [np.abs(a - b).max() for a, b in pairwise(xs)]
    ratios = [d0 / d1 for d0, d1 in pairwise(diffs)]
    assert all(13.0 < r < 19.0 for r in ratios), (diffs, ratios)


@pytest.mark.parametrize("kind", [Plant, PinocchioPlant])
def test_compiled_step_equals_numpy_rk4(kind, x0):
    """The compiled step and the pin.aba-per-stage reference are the textbook RK4 of
    Plant.derivative (which uses pin.aba)."""
    plant = kind(load_arm(payload_kg=5.0), ArmActuators.paper())
    dt = 1e-4
    x = x0.copy()
    ref = x0.copy()
    u = np.array([2.0, -1.0, 0.5])
    for _ in range(50):
        plant.step(x, u, dt, 1)
        k1 = plant.derivative(ref, u)
        k2 = plant.derivative(ref + 0.5 * dt * k1, u)
        k3 = plant.derivative(ref + 0.5 * dt * k2, u)
        k4 = plant.derivative(ref + dt * k3, u)
        ref = ref + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose(x, ref, rtol=1e-12, atol=1e-9)


def test_rigid_arm_conserves_energy():
    arm = load_arm()
    q0, v0 = np.array([0.1, 0.6, 0.8]), np.array([0.3, -0.5, 1.0])

    def energy(q, v):
        return pin.computeKineticEnergy(arm.model, arm.data, q, v) + pin.computePotentialEnergy(arm.model, arm.data, q)

    e0 = energy(q0, v0)
    q, v = rk4_rigid(arm, q0, v0, lambda q, v: np.zeros(3), 1e-4, 50_000)
    assert np.abs(q - q0).max() > 0.5  # it swung
    assert abs(energy(q, v) - e0) / abs(e0) <= 1e-6


def test_compiled_torques_equal_numpy_reference(plant):
    """Actuator, friction and end-stop torques: numba kernel vs the numpy reference, incl. past the stops."""
    rng = np.random.default_rng(3)
    lo, hi = plant.arm.lower_limits, plant.arm.upper_limits
    for _ in range(200):
        x = np.zeros(plant.n)
        x[0:3] = rng.uniform(lo - 0.05, hi + 0.05)
        x[3:6] = rng.uniform(-2, 2, 3)
        x[6:12] = rng.uniform(2e5, 1e7, 6)
        assert np.allclose(plant.torques(x), ref_eq.plant_torques(plant, x), rtol=1e-12, atol=1e-9)
        p = x[6:12]
        a1 = np.array([a.area_1 for a in plant.actuators.actuators])
        a2 = np.array([a.area_2 for a in plant.actuators.actuators])
        assert np.allclose(plant.actuator_forces(x), a1 * p[0::2] - a2 * p[1::2])
