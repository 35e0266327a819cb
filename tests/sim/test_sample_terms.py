"""The simulator's compiled per-sample terms (hydroarm.sim._rk4.sample_terms, state_within)
against the Pinocchio path they replace in the log: τ, x3 and the true load torque of Eq. 2 at
random states, payloads, mass errors and with spool dynamics; the divergence check against
the one that names the fault."""

from __future__ import annotations

import numpy as np
import pytest

from hydroarm.arm import load_arm
from hydroarm.errors import SimulationDiverged
from hydroarm.sim import _rigid, build_plant, load_scenario
from hydroarm.sim._rk4 import sample_terms, state_within
from hydroarm.sim.simulate import _check


def _pinocchio_terms(plant, nominal, x):
    tau = plant.torques(x)
    x3 = plant.actuator_forces(x)
    qdd = plant.arm.forward_dynamics(x[0:3], x[3:6], tau)
    _, ja = plant.actuators.actuator_positions(x[0:3])
    return tau, x3, nominal.inverse_dynamics(x[0:3], x[3:6], qdd) - ja * x3


@pytest.mark.parametrize("overrides", [{}, {"arm.mass_scale": 1.2, "plant.valve_dynamics": True}])
def test_sample_terms_equal_the_pinocchio_path(rng, overrides):
    plant = build_plant(load_scenario("paper-sim-sine", overrides or None))
    assert plant.spool == bool(overrides) and plant.body is not None
    nominal = load_arm()
    body_nominal = _rigid.pack_model(nominal.model)
    lo, hi = plant.arm.lower_limits, plant.arm.upper_limits
    out = np.empty((3, 3))
    for k in range(60):
        if k % 10 == 0:
            plant.set_payload(float(rng.uniform(0.0, 25.0)))
        x = np.zeros(plant.n)
        x[0:3] = rng.uniform(lo - 0.05, hi + 0.05)  # end stops included
        x[3:6] = rng.uniform(-1.5, 1.5, 3)
        x[6:12] = rng.uniform(2e5, 1.0e7, 6)
        x[12:] = rng.uniform(-1.0, 1.0, plant.n - 12)
        sample_terms(x, plant.prm, plant.fric, plant.spool, plant.body, body_nominal, plant.prm, out)
        tau, x3, d = _pinocchio_terms(plant, nominal, x)
        # the two RNEA/ABA implementations agree to round-off on torques of 1e2–1e4 [N·m]
        np.testing.assert_allclose(out[0], tau, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(out[1], x3, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(out[2], d, rtol=1e-8, atol=1e-6 * max(1.0, np.abs(d).max()))


def test_state_within_is_false_exactly_where_check_raises(rng):
    v_bound, p_bound = np.array([18.0, 12.0, 25.0]), 1.1e8  # different per joint
    for _ in range(300):
        x = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-30, 30, 3), rng.uniform(-1.3e8, 1.3e8, 6)])
        if rng.random() < 0.2:
            x[rng.integers(0, 12)] = rng.choice([np.nan, np.inf, -np.inf])
        ok = state_within(x, v_bound, p_bound)
        if ok:
            _check(x, 0.0, v_bound, p_bound)  # no exception
        else:
            with pytest.raises(SimulationDiverged, match="not finite|past the bound"):
                _check(x, 0.0, v_bound, p_bound)
