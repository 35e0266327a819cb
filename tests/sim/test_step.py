"""Pieces of the closed-loop step: the compiled end-effector positions against Pinocchio, the row
layout's blocks, and the command check for controllers that do not build a Command."""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.control.interface import DIAGNOSTIC_FIELDS, RECORD_ROWS
from hydroarm.urdf import path

from hydroarm.arm import example_robot_urdf, load_arm
from hydroarm.errors import SimulationDiverged
from hydroarm.sim.step import LOG_COLUMNS, SIM_COLUMNS, ControlStep, Layout, ee_positions

ARMS = {
    "paper+7kg": lambda: load_arm(payload_kg=7.0),
    "realistic": lambda: load_arm(path("hydroarm_realistic.urdf")),
    # rotated joint placements and another end-effector frame: the general case of the formula
    "ur5-reduced": lambda: load_arm(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"),
                                    joints=["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]),
}


@pytest.mark.parametrize("name", sorted(ARMS))
def test_end_effector_positions_equal_pinocchio(name):
    arm = ARMS[name]()
    q = np.random.default_rng(4).uniform(-3.0, 3.0, (300, 3))
    ref = np.array([arm.ee_position(x) for x in q])
    assert np.allclose(ee_positions(arm, q), ref, rtol=0, atol=1e-12)


def test_blocks_are_contiguous_in_both_layouts():
    for cols in (SIM_COLUMNS, LOG_COLUMNS):
        lay = Layout(cols)
        assert lay.block("CMD").stop - lay.block("CMD").start == 3 * len(RECORD_ROWS)
        assert lay["u"].start == lay.block("CMD").start and RECORD_ROWS[1:] == DIAGNOSTIC_FIELDS
        assert lay.block("STATE") == slice(lay["q"].start, lay["p"].stop)


class _Duck:
    """Not a Controller and returns no Command: what the step accepts and what it refuses."""

    dt = 1e-3

    def __init__(self, u):
        self.u = u

    def reset(self):
        pass

    def update(self, t, m, r):
        class C:
            pass

        c = C()
        c.u = self.u
        return c


def test_a_duck_typed_command_is_checked_and_logged():
    lay = Layout(SIM_COLUMNS)
    row = np.full(lay.width, 7.0)
    u = ControlStep(_Duck([1.0, -2.0, 3.0]), lay)(row, 0.0, None, None)
    assert np.array_equal(u, [1.0, -2.0, 3.0]) and np.array_equal(row[lay["u"]], u)
    assert np.all(row[lay["d_hat"]] == 0.0) and np.all(row[lay["saturated"]] == 0.0)  # no diagnostics: zeros
    for bad, msg in (([1.0, np.nan, 0.0], "non-finite command"), ([1.0, 2.0], r"shape \(3,\)")):
        with pytest.raises(SimulationDiverged, match=msg):
            ControlStep(_Duck(bad), lay)(row, 0.0, None, None)


def test_a_subclass_overriding_update_alone_runs_its_update():
    """A user's subclass of a built-in that changes ``update`` is run through that ``update``,
    not through the parent's compiled record."""
    from hydroarm.actuators import ArmActuators
    from hydroarm.control import BSMC, Command, Measurement, Reference

    arm, acts = load_arm(), ArmActuators.paper()
    class Halved(BSMC):
        name = "halved"

        def update(self, t, m, r):
            return Command(0.5 * super().update(t, m, r).u)

    lay = Layout(SIM_COLUMNS)
    q = np.array([0.1, 0.6, 0.8])
    m = Measurement(0.0, q, np.zeros(3), acts.initial_pressures(q, arm.gravity(q)))
    r = Reference.hold(q + 0.01)
    full = BSMC(arm, acts, 1e-3)
    half = Halved(arm, acts, 1e-3)
    u_full = np.array(ControlStep(full, lay)(np.zeros(lay.width), 0.0, m, r))
    u_half = ControlStep(half, lay)(np.zeros(lay.width), 0.0, m, r)
    assert np.abs(u_full).max() > 0.1 and np.allclose(u_half, 0.5 * u_full, rtol=1e-12)
