"""The one-pass log terms (hydroarm.sim._rk4.sample_terms_rows, which ``plant_terms`` runs over
a run's logged states) against the Pinocchio path sample by sample: one set of scratch arrays
reused across rows must give each row what an independent evaluation of that state gives, at
random states (end stops included), payloads, a mass error and with spool dynamics."""

from __future__ import annotations

import numpy as np
import pytest

from hydroarm.arm import load_arm
from hydroarm.sim import _rigid, build_plant, load_scenario
from hydroarm.sim._rk4 import sample_terms_rows
from hydroarm.sim.step import plant_terms


def _pinocchio_terms(plant, nominal, x):
    tau = plant.torques(x)
    x3 = plant.actuator_forces(x)
    qdd = plant.arm.forward_dynamics(x[0:3], x[3:6], tau)
    _, ja = plant.actuators.actuator_positions(x[0:3])
    return tau, x3, nominal.inverse_dynamics(x[0:3], x[3:6], qdd) - ja * x3


def _states(rng, plant, n):
    lo, hi = plant.arm.lower_limits, plant.arm.upper_limits
    xs = np.zeros((n, 12))
    xs[:, 0:3] = rng.uniform(lo - 0.05, hi + 0.05, (n, 3))  # end stops included
    xs[:, 3:6] = rng.uniform([-1.5, -0.8, -2.5], [1.2, 1.9, 0.7], (n, 3))
    xs[:, 6:12] = rng.uniform(2e5, 1.0e7, (n, 6))
    return xs


def _check(out, plant, nominal, xs):
    for k, x in enumerate(xs):
        tau, x3, d = _pinocchio_terms(plant, nominal, x)
        np.testing.assert_allclose(out[k, 0], tau, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(out[k, 1], x3, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(out[k, 2], d, rtol=1e-8, atol=1e-6 * max(1.0, np.abs(d).max()))


@pytest.mark.parametrize("overrides", [{}, {"arm.mass_scale": 1.2, "plant.valve_dynamics": True}])
def test_rows_equal_the_pinocchio_path_state_by_state(rng, overrides):
    plant = build_plant(load_scenario("paper-sim-sine", overrides or None))
    nominal = load_arm()
    body_nominal = _rigid.pack_model(nominal.model)
    plant.set_payload(7.5)
    xs = _states(rng, plant, 80)
    out = np.full((len(xs), 3, 3), np.nan)
    sample_terms_rows(xs, plant.prm, plant.fric, plant.body, body_nominal, plant.prm, out)
    _check(out, plant, nominal, xs)


def test_plant_terms_follow_the_payload_of_each_sample(rng):
    plant = build_plant(load_scenario("paper-sim-sine"))
    nominal = load_arm()
    xs = _states(rng, plant, 60)
    payload = np.repeat([0.0, 12.0, 3.0], 20)
    keep = plant.arm.payload_kg
    out = plant_terms(plant, (nominal, None), xs, payload)
    assert plant.arm.payload_kg == keep  # restored
    for m in (0.0, 12.0, 3.0):
        rows = payload == m
        plant.set_payload(m)
        _check(out[rows], plant, nominal, xs[rows])
