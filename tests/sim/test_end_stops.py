"""End stops: the stop torque is C¹ in the state at contact (so fixed-step RK4 keeps its order
through an impact), the compiled law equals its numpy reference, and runs that never reach a
stop do not see it."""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.actuators import ArmActuators

from hydroarm.arm import load_arm
from hydroarm.sim import load_scenario, simulate
from hydroarm.sim.plant import STOP_ONSET, Plant

from ..actuators.reference import plant_torques


@pytest.fixture(scope="module")
def plant():
    return Plant(load_arm(), ArmActuators.paper())


def _trajectory(plant, x0, u, dt, t_end, sample=1e-4):
    x = x0.copy()
    m = int(round(sample / dt))
    out = []
    for _ in range(int(round(t_end / sample))):
        plant.step(x, u, dt, m)
        out.append(x[:6].copy())
    return np.array(out)


def test_stop_torque_is_continuous_with_its_slope_at_contact(plant, rng):
    """Across each stop of each joint, at random pressures and speeds: the torque's jump over
    ±1e-10 rad is O(1e-10) (no damper switched on at contact) and its one-sided slopes agree: the
    stop's own slope (k + 6 c |q̇| / δ0) s is < 3 N·m/rad at s = depth/δ0 ≤ 1e-6."""
    for _ in range(20):
        x = plant.initial_state(rng.uniform(plant.arm.lower_limits + 0.1, plant.arm.upper_limits - 0.1), np.zeros(3))
        x[3:6] = rng.uniform(-3.0, 3.0, 3)
        for i in range(3):
            for edge in (plant.fric[3 + i], plant.fric[6 + i]):
                taus = []
                for dq in (-2e-9, -1e-10, 1e-10, 2e-9):
                    y = x.copy()
                    y[i] = edge + dq
                    taus.append(plant.torques(y)[i])
                assert abs(taus[2] - taus[1]) < 1e-6
                left, right = (taus[1] - taus[0]) / 1.9e-9, (taus[3] - taus[2]) / 1.9e-9
                assert abs(left - right) < 3.0, (i, edge, left, right)


def test_compiled_stop_law_equals_the_numpy_reference(plant, rng):
    for _ in range(400):
        x = plant.initial_state(rng.uniform(plant.arm.lower_limits + 0.05, plant.arm.upper_limits - 0.05),
                                np.zeros(3))
        depth = rng.uniform(-0.2, 2.5, 3) * STOP_ONSET  # outside, in the onset, past it
        upper = rng.random(3) < 0.5
        x[0:3] = np.where(upper, plant.fric[6:9] + depth, plant.fric[3:6] - depth)
        x[3:6] = rng.uniform(-4.0, 4.0, 3)
        np.testing.assert_allclose(plant.torques(x), plant_torques(plant, x), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("volts, starts, t_end, levels", [
    (10.0, (0.40, 0.45, 0.50, 0.55), 0.06, 5),  # into the 10° stop at 13–22 rad/s
    (-10.0, (2.3, 2.4, 2.5, 2.6), 0.06, 5),  # into the 160° stop at 13–14 rad/s
    (1.0, (0.22, 0.25, 0.28, 0.30), 0.1, 4),  # into the 10° stop at 1 V
])
def test_rk4_self_convergence_order_through_an_impact_is_at_least_two(plant, volts, starts, t_end, levels):
    """A valve step drives joint 3 into a stop, bounces and settles. Halving the plant step from
    1e-4 s, the largest joint-velocity difference between successive solutions over impact and
    rebound (summed over four starting angles, so that where the contact falls inside a step
    averages out) shrinks by at least 2² each time. With the former law, a damper switched on at
    contact, it shrinks by about 2¹ (order 1) and is 0.1–4 rad/s at 1e-4 s."""
    u = np.array([0.0, 0.0, volts])
    diffs = np.zeros(levels - 1)
    for q3 in starts:
        x0 = plant.initial_state([0.0, 0.6, q3], np.zeros(3))
        sols = [_trajectory(plant, x0, u, 1e-4 / 2**k, t_end) for k in range(levels)]
        assert sols[-1][:, 2].min() < plant.fric[5] or sols[-1][:, 2].max() > plant.fric[8]  # the stop was hit
        diffs += [np.abs(a[:, 3:6] - b[:, 3:6]).max() for a, b in zip(sols, sols[1:], strict=False)]
    orders = np.log2(diffs[:-1] / diffs[1:])
    assert np.all(orders >= 2.0), (diffs, orders)
    assert diffs[0] < 0.15 * len(starts)  # [rad/s] between 1e-4 and 5e-5 s


def test_runs_that_never_reach_a_stop_are_unaffected_by_it(monkeypatch):
    """Plant with and without end stops, the paper's sine case (reaching phase included): the
    same run, bit for bit, while no joint passes a limit."""
    import importlib

    simulate_module = importlib.import_module("hydroarm.sim.simulate")

    sc = load_scenario("paper-sim-sine", overrides={"duration": 1.5})
    with_stops = simulate(sc, progress=False)
    arm = load_arm()
    assert np.all(with_stops.q > arm.lower_limits) and np.all(with_stops.q < arm.upper_limits)
    built = []

    class NoStops(Plant):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, stops=False, **kwargs)
            built.append(self)

    monkeypatch.setattr(simulate_module, "Plant", NoStops)
    without = simulate(sc, progress=False)
    assert built and built[0].fric[9] == 0.0
    for key in ("q", "qd", "p", "u", "d_hat"):
        assert np.array_equal(with_stops.series[key], without.series[key]), key
