"""The simulator's divergence bounds with finite states: a state just past a bound stops the run
and the message names the bound; a state on it does not.

The other divergence tests reach the bounds only through a run that goes NaN, where any check
fires. These put one entry of an otherwise ordinary, finite state just past its bound.

Catches: a velocity or pressure entry the compiled check skips (``range(3, 5)`` for the
velocities, ``range(6, 11)`` for the pressures), a bound compared on one side only, the run
loop passing the wrong bound to ``state_within`` (say the pressure bound for the velocities: the
direct check still agrees with ``_check``, the run goes on past the joint's speed bound), a bound
read for the wrong joint, and a message that does not say which bound was passed. The bounds
differ per joint (as the machine's do: hydroarm.sim.simulate.divergence_bounds).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from hydroarm.errors import SimulationDiverged
from hydroarm.sim import load_scenario, simulate
from hydroarm.sim._rk4 import state_within
from hydroarm.sim.plant import Plant
from hydroarm.sim.simulate import _check, build_plant

from .helpers import ProfileCommand

NAMES = ["q1", "q2", "q3", "qd1", "qd2", "qd3", "P1_1", "P2_1", "P1_2", "P2_2", "P1_3", "P2_3"]
V_BOUND = np.array([5.0, 7.0, 11.0])  # [rad/s] per joint, all different
P_BOUND = 9.0e7  # [Pa]


def _ordinary_state():
    return np.array([0.1, 0.6, 1.2, 0.3, -0.2, 0.5, 6e6, 4e6, 5e6, 5.5e6, 7e6, 3e6])


def _past(j, side, factor=1.0 + 1e-9):
    """The ordinary state with entry j just past (factor > 1) or on (factor = 1) its bound."""
    x = _ordinary_state()
    bound = V_BOUND[j - 3] if j < 6 else P_BOUND
    x[j] = side * bound * factor
    return x


def _message(j, side):
    sign = "-" if side < 0 else ""
    if j < 6:
        b = f"{V_BOUND[j - 3]:g}"
        return rf"joint {j - 2} velocity {sign}{b} \[rad/s\] is past the bound ±{b} \[rad/s\]"
    return rf"chamber pressure {NAMES[j]} = {sign}9e\+07 \[Pa\] is past the bound ±9e\+07 \[Pa\]"


@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("j", range(3, 12))
def test_a_finite_state_past_a_bound_is_caught_and_named(j, side):
    assert state_within(_ordinary_state(), V_BOUND, P_BOUND)
    on = _past(j, side, 1.0)
    assert state_within(on, V_BOUND, P_BOUND)  # on the bound: still within
    _check(on, 0.0, V_BOUND, P_BOUND)
    x = _past(j, side)
    assert np.isfinite(x).all() and not state_within(x, V_BOUND, P_BOUND)
    with pytest.raises(SimulationDiverged, match=_message(j, side)):
        _check(x, 0.25, V_BOUND, P_BOUND)


@pytest.mark.parametrize("j", [3, 5, 10])
def test_a_finite_state_past_a_bound_stops_the_run(monkeypatch, j):
    """The run loop checks every sample with the machine's bounds: the plant is made to land one
    state entry 1 % past its bound after the step of sample 10; the run stops there, naming it."""
    sc = load_scenario("paper-sim-sine", overrides={"duration": 0.05, "initial.q": [0.1, 0.6, 1.2]})
    v_bound, p_bound = build_plant(sc).bounds
    value = 1.01 * v_bound[j - 3] if j < 6 else -1.01 * p_bound
    what = (f"joint {j - 2} velocity {value:.4g} [rad/s] is past the bound ±{v_bound[j - 3]:.4g} [rad/s]" if j < 6
            else f"chamber pressure {NAMES[j]} = {value:.4g} [Pa] is past the bound ±{p_bound:.4g} [Pa]")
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
