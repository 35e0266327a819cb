"""The simulator's divergence bounds with finite states: a state just past a bound stops the run
and the message names the bound; a state on it does not.

The other divergence tests reach the bounds only through a run that goes NaN, where any check
fires. These put one entry of an otherwise ordinary, finite state just past its bound.

Catches: a velocity or pressure entry the compiled check skips (``range(3, 5)`` for the
velocities, ``range(6, 11)`` for the pressures), a bound compared on one side only, the run
loop passing the wrong bound to ``state_within`` (say ``PRESSURE_BOUND`` for the velocity: the
direct check still agrees with ``_check``, the run goes on at 30 rad/s), and a message that does
not say which bound was passed.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from hydroarm.errors import SimulationDiverged
from hydroarm.sim import load_scenario, simulate
from hydroarm.sim._rk4 import state_within
from hydroarm.sim.plant import Plant
from hydroarm.sim.simulate import PRESSURE_BOUND, VELOCITY_BOUND, _check

from .helpers import ProfileCommand

NAMES = ["q1", "q2", "q3", "qd1", "qd2", "qd3", "P1_1", "P2_1", "P1_2", "P2_2", "P1_3", "P2_3"]


def _ordinary_state():
    return np.array([0.1, 0.6, 1.2, 0.3, -0.2, 0.5, 6e6, 4e6, 5e6, 5.5e6, 7e6, 3e6])


def _past(j, side, factor=1.0 + 1e-9):
    """The ordinary state with entry j just past (factor > 1) or on (factor = 1) its bound."""
    x = _ordinary_state()
    bound = VELOCITY_BOUND if j < 6 else PRESSURE_BOUND
    x[j] = side * bound * factor
    return x


def _message(j, side):
    if j < 6:
        return rf"joint {j - 2} velocity {'-' if side < 0 else ''}20 \[rad/s\] is past the bound ±20 \[rad/s\]"
    return rf"chamber pressure {NAMES[j]} = {'-' if side < 0 else ''}1e\+08 \[Pa\] is past the bound ±1e\+08 \[Pa\]"


@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("j", range(3, 12))
def test_a_finite_state_past_a_bound_is_caught_and_named(j, side):
    assert state_within(_ordinary_state(), VELOCITY_BOUND, PRESSURE_BOUND)
    on = _past(j, side, 1.0)
    assert state_within(on, VELOCITY_BOUND, PRESSURE_BOUND)  # on the bound: still within
    _check(on, 0.0)
    x = _past(j, side)
    assert np.isfinite(x).all() and not state_within(x, VELOCITY_BOUND, PRESSURE_BOUND)
    with pytest.raises(SimulationDiverged, match=_message(j, side)):
        _check(x, 0.25)


@pytest.mark.parametrize(("j", "value", "what"), [
    (5, 30.0, "joint 3 velocity 30 [rad/s] is past the bound ±20 [rad/s]"),
    (10, -1.5e8, "chamber pressure P1_3 = -1.5e+08 [Pa] is past the bound ±1e+08 [Pa]"),
])
def test_a_finite_state_past_a_bound_stops_the_run(monkeypatch, j, value, what):
    """The run loop checks every sample with the right bounds: the plant is made to land one
    state entry past its bound after the step of sample 10; the run stops there, naming it."""
    sc = load_scenario("paper-sim-sine", overrides={"duration": 0.05, "initial.q": [0.1, 0.6, 1.2]})
    step = Plant.step
    calls = []

    def step_then_jump(self, x, u, dt, substeps):
        step(self, x, u, dt, substeps)
        calls.append(1)
        if len(calls) == 11:
            x[j] = value

    monkeypatch.setattr(Plant, "step", step_then_jump)
    ctrl = ProfileCommand(sc.dt_control, lambda t: np.zeros(3))
    with pytest.raises(SimulationDiverged, match=re.escape(what)) as info:
        simulate(sc, progress=False, controller=ctrl)
    res = info.value.result
    assert res.status == "diverged" and len(res) == 11 and len(calls) == 11
    assert f"t = {11 * sc.dt_control:.4f} [s]" in res.message
