"""RK4 plant integration against an adaptive reference, its convergence order, and energy."""

from __future__ import annotations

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
    """Error ratio when halving dt ≈ 2⁴ = 16.

    With the real oil column (ω_h up to ~2000 rad/s) the error at dt ≥ 1e-4 s is dominated by the
    fast hydraulic transients after each command change, which RK4 damps faster than dt⁴ (ratios of
    50–90 are seen: pre-asymptotic), and below that the reference's own error floor (~1e-12 rad) is
    reached. A plant with 2 % of the bulk modulus (ω_h / 7) puts the same code in its asymptotic
    range at dt = 5e-4 → 2.5e-4 s.
    """
    acts = ArmActuators.paper()
    soft = Plant(load_arm(payload_kg=5.0), acts.replace(bulk_modulus=0.02 * acts.fluid.bulk_modulus))
    x0 = soft.initial_state([0.1, 0.6, 1.2], [0.0, 0.0, 0.0])
    x = x0.copy()
    for i, (t0, u) in enumerate(SEGMENTS):
        t1 = SEGMENTS[i + 1][0] if i + 1 < len(SEGMENTS) else T_END
        x = integrate_reference(soft, x, lambda t, u=u: u, t1 - t0, rtol=1e-12, method="LSODA").y[:, -1]
    e1 = np.abs(rk4_final(soft, x0, 5e-4)[:3] - x[:3]).max()
    e2 = np.abs(rk4_final(soft, x0, 2.5e-4)[:3] - x[:3]).max()
    ratio = e1 / e2
    assert 12.0 < ratio < 21.0, (e1, e2, ratio)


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


def test_compiled_torques_equal_numpy_reference(plant, rng=np.random.default_rng(3)):
    """Actuator, friction and end-stop torques: numba kernel vs the numpy reference, incl. past the stops."""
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
