"""A user's controller as a first-class citizen: registered names and ``module:Class`` names
wherever a controller name is taken, objects to simulate() and run_rig(), the period checked,
and the true load torque logged for a controller without a model."""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.control.registry import _REGISTERED

from hydroarm import control
from hydroarm.errors import ParameterError, ScenarioError
from hydroarm.sim import build_controller, load_scenario, simulate

from ..sim.helpers import JointPD, ProfileCommand


class Recorder(control.Controller):
    """Keeps the keyword arguments its factory was given."""

    name = "test-recorder"

    def __init__(self, dt, gains, voltage_limit):
        super().__init__(dt)
        self.gains, self.voltage_limit = gains, voltage_limit

    def reset(self):
        pass

    def update(self, t, m, r):
        return control.Command(np.zeros(3))


@pytest.fixture
def registry():
    before = dict(_REGISTERED)
    yield
    _REGISTERED.clear()
    _REGISTERED.update(before)


def test_a_registered_name_builds_with_the_arguments_it_takes(registry):
    control.register("rec", Recorder)
    assert "rec" in control.controller_names()
    sc = load_scenario("paper-sim-sine", {"controller.name": "rec", "controller.gains": {"kp": [1, 2, 3]},
                                          "controller.voltage_limit": 9.0, "duration": 0.05})
    ctrl = build_controller(sc)
    assert isinstance(ctrl, Recorder) and ctrl.dt == sc.dt_control
    assert ctrl.gains == {"kp": [1, 2, 3]} and ctrl.voltage_limit == 9.0  # the table as given
    assert simulate(sc, progress=False).meta["controller"] == "test-recorder"


def test_register_refuses_builtin_duplicate_and_bad_names(registry):
    with pytest.raises(ParameterError, match="built-in"):
        control.register("afbsmc", Recorder)
    control.register("rec", Recorder)
    with pytest.raises(ParameterError, match="already registered"):
        control.register("rec", JointPD)
    control.register("rec", JointPD, replace=True)
    for bad in ("", "a:b", " x"):
        with pytest.raises(ParameterError, match="controller name"):
            control.register(bad, Recorder)
    with pytest.raises(ParameterError, match="callable"):
        control.register("x", 3)


def test_module_class_names_resolve_and_fail_in_one_line():
    assert control.resolve_controller("tests.sim.helpers:JointPD") is JointPD
    sc = load_scenario("paper-sim-sine", {"controller.name": "tests.sim.helpers:JointPD"})
    assert isinstance(build_controller(sc), JointPD)  # JointPD(dt): the other arguments are not asked for
    for name, msg in (("no_such_mod:X", "cannot import module 'no_such_mod'"),
                      ("tests.sim.helpers:Nope", "has no 'Nope'"), ("tests.sim.helpers:", "expected module:Class"),
                      ("nothing", "unknown controller 'nothing'; valid: pid, bsmc, fbsmc, afbsmc")):
        with pytest.raises(ScenarioError, match=msg) as err:
            load_scenario("paper-sim-sine", {"controller.name": name})
        assert str(err.value).startswith("controller.name: ") and "\n" not in str(err.value)


def test_a_factory_needing_more_than_the_loop_gives_is_named(registry):
    def needs(dt, stiffness):
        raise AssertionError("not called")

    control.register("needs", needs)
    sc = load_scenario("paper-sim-sine", {"controller.name": "needs"})
    with pytest.raises(ScenarioError, match="needs stiffness"):
        build_controller(sc)


def test_simulate_checks_the_controller_period():
    sc = load_scenario("paper-sim-sine", {"duration": 0.05})
    with pytest.raises(ScenarioError, match=r"period dt = 0.002 \[s\] differs from the scenario's dt_control "
                                            r"= 0.001 \[s\]"):
        simulate(sc, progress=False, controller=JointPD(2e-3))


def test_load_torque_is_logged_without_a_model_arm():
    """A controller without ``model_arm`` gets the scenario's nominal model for the logged d."""
    from hydroarm.arm import load_arm
    from hydroarm.sim.simulate import resolve_urdf

    sc = load_scenario("paper-sim-sine", {"duration": 0.1, "payload.times": [0.0], "payload.masses": [12.0]})
    u = lambda t: [0.5, -0.3, 0.2]  # noqa: E731
    bare = simulate(sc, progress=False, controller=ProfileCommand(sc.dt_control, u))
    model = load_arm(resolve_urdf(sc.controller.urdf))
    with_model = simulate(sc, progress=False, controller=ProfileCommand(sc.dt_control, u, model_arm=model))
    assert np.array_equal(bare.tau_load, with_model.tau_load)
    assert np.abs(bare.tau_load).max() > 10.0  # 12 kg at the end effector


def test_run_rig_takes_a_controller_object(tmp_path):
    from hydroarm.rig import run_rig

    rep = run_rig("sim", "paper-exp-sine-noload", JointPD(1e-3, kp=(30.0, 30.0, -20.0), kd=(0.3, 0.3, -0.2)),
                  duration=0.2, approach_s=0.0, out=tmp_path / "log", realtime=False, announce=lambda s: None)
    assert rep.status == "completed", rep.reason
    with pytest.raises(ParameterError, match="differs from the loop period"):
        run_rig("sim", "paper-exp-sine-noload", JointPD(2e-3), duration=0.1, out=tmp_path / "log2",
                realtime=False, announce=lambda s: None)
