"""The factory: names, presets, gain overrides and errors that list the valid choices."""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.control.interface import Controller, Measurement, Reference
from hydroarm.control.registry import CONTROLLERS, PRESETS, make_controller

from hydroarm.errors import ParameterError, ScenarioError


def test_names_and_presets():
    assert list(CONTROLLERS) == ["pid", "bsmc", "fbsmc", "afbsmc"]
    assert PRESETS == ("paper-sim", "paper-exp", "hydroarm")
    for name, cls in CONTROLLERS.items():
        assert issubclass(cls, Controller) and cls.name == name


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("preset", PRESETS)
def test_every_controller_builds_with_its_own_model_and_runs(arm, acts, name, preset):
    ctrl = make_controller(name, arm=arm, actuators=acts, dt=1e-3, preset=preset, voltage_limit=4.0)
    assert ctrl.name == name and ctrl.model_arm is arm and ctrl.dt == 1e-3
    q = np.array([0.1, 0.6, 0.8])
    p = acts.initial_pressures(q, arm.gravity(q))
    ctrl.reset()
    cmd = ctrl.update(0.0, Measurement(0.0, q, np.zeros(3), p), Reference.hold(q + 1.0))
    assert np.all(np.isfinite(cmd.u)) and np.all(np.abs(cmd.u) <= 4.0)
    assert np.any(cmd.diagnostics.saturated)


def test_gain_overrides_reach_the_controller(arm, acts):
    ctrl = make_controller("bsmc", arm=arm, actuators=acts, dt=1e-3, preset="paper-sim",
                           gains={"lambda": [30, 30, 20], "K2": 200})
    assert ctrl.gains.lambda_ == (30.0, 30.0, 20.0) and ctrl.gains.K2 == (200.0, 200.0, 200.0)
    assert ctrl.gains.Gamma == (2e6, 2e6, 2e7)  # the rest stays the preset's


def test_unknown_name_lists_the_valid_names(arm, acts):
    with pytest.raises(ScenarioError, match="'smc'.*pid, bsmc, fbsmc, afbsmc"):
        make_controller("smc", arm=arm, actuators=acts, dt=1e-3)


def test_unknown_preset_lists_the_presets(arm, acts):
    with pytest.raises(ScenarioError, match="'paper'.*paper-sim, paper-exp, hydroarm"):
        make_controller("bsmc", arm=arm, actuators=acts, dt=1e-3, preset="paper")


def test_bad_gain_names_the_gain(arm, acts):
    with pytest.raises(ParameterError, match="gains.K2"):
        make_controller("afbsmc", arm=arm, actuators=acts, dt=1e-3, gains={"K2": -1})
    with pytest.raises(ParameterError, match="unknown gain.*'k3'"):
        make_controller("afbsmc", arm=arm, actuators=acts, dt=1e-3, gains={"k3": 1})
    with pytest.raises(ParameterError, match="voltage_limit"):
        make_controller("pid", arm=arm, actuators=acts, dt=1e-3, voltage_limit=-1.0)


def test_factory_is_keyword_only(arm, acts):
    with pytest.raises(TypeError):
        make_controller("bsmc", arm, acts, 1e-3)  # type: ignore[misc]
