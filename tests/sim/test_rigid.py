"""The compiled rigid-body dynamics (hydroarm.sim._rigid) against Pinocchio at random states."""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.urdf import path

from hydroarm.arm import example_robot_urdf, load_arm
from hydroarm.sim import _rigid
from tests.sim.pinocchio_plant import PinocchioPlant

ARMS = {
    "paper+7kg": lambda: load_arm(payload_kg=7.0),
    "realistic": lambda: load_arm(path("hydroarm_realistic.urdf")),
    "ur5-reduced": lambda: load_arm(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"),
                                    joints=["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]),
}


@pytest.mark.parametrize("name", sorted(ARMS))
def test_rnea_and_forward_dynamics_equal_pinocchio(name):
    arm = ARMS[name]()
    body = _rigid.pack_model(arm.model)
    rng = np.random.default_rng(11)
    tau_c, qdd_c = np.empty(3), np.empty(3)
    for _ in range(300):
        q, v, a = rng.uniform(-3, 3, 3), rng.normal(0, 2, 3), rng.normal(0, 5, 3)
        tau = rng.normal(0, 50, 3)
        _rigid.rnea(body, q, v, a, True, tau_c)
        assert np.allclose(tau_c, arm.inverse_dynamics(q, v, a), rtol=1e-12, atol=1e-10)
        _rigid.rnea(body, q, v, np.zeros(3), False, tau_c)  # gravity off: C q̇ only
        assert np.allclose(tau_c, arm.coriolis_matrix(q, v) @ v, rtol=1e-12, atol=1e-10)
        _rigid.forward_dynamics(body, q, v, tau, qdd_c)
        ref = arm.forward_dynamics(q, v, tau)
        assert np.allclose(qdd_c, ref, rtol=1e-10, atol=1e-9 * max(1.0, np.abs(ref).max()))


@pytest.mark.parametrize("name", sorted(ARMS))
def test_mass_columns_equal_pinocchio_crba(name):
    """M column by column from the RNEA's acceleration terms (rotations of the full pass reused)."""
    arm = ARMS[name]()
    body = _rigid.pack_model(arm.model)
    rng = np.random.default_rng(12)
    Rs, f, col, nle = np.empty((3, 3, 3)), np.empty((3, 6)), np.empty(3), np.empty(3)
    for _ in range(200):
        q, v = rng.uniform(-3, 3, 3), rng.normal(0, 2, 3)
        _rigid._rnea(body, q, v, np.zeros(3), True, nle, Rs, f)
        M = np.empty((3, 3))
        for j in range(3):
            _rigid._mass_column(body, j, Rs, col, f)
            M[:, j] = col
        ref = arm.mass_matrix(q)
        assert np.allclose(M, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_payload_changes_are_picked_up_by_the_plant():
    from hydroarm.actuators import ArmActuators

    from hydroarm.sim.plant import Plant

    arm = load_arm(payload_kg=5.0)
    fast = Plant(arm, ArmActuators.paper())
    ref = PinocchioPlant(load_arm(payload_kg=5.0), ArmActuators.paper())
    x = fast.initial_state([0.1, 0.6, 1.2], [0.0, 0.0, 0.0])
    y = x.copy()
    u = np.array([1.0, -0.5, 0.7])
    for k in range(40):
        if k == 20:  # one through the plant, one behind its back on the arm
            fast.arm.set_payload(20.0)
            ref.set_payload(20.0)
        fast.step(x, u, 1e-4, 10)
        ref.step(y, u, 1e-4, 10)
    assert np.allclose(x, y, rtol=1e-10, atol=1e-8)


def test_pack_model_rejects_other_joint_types():
    import pinocchio as pin

    model = pin.Model()
    j = 0
    for k in range(3):
        jm = pin.JointModelPX() if k == 1 else pin.JointModelRZ()
        j = model.addJoint(j, jm, pin.SE3.Identity(), f"j{k}")
        model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(ValueError, match="revolute"):
        _rigid.pack_model(model)


def test_spool_dynamics_plant_compiled_equals_pinocchio_path():
    """With second-order valves (state x = [q, q̇, p, x_v, ẋ_v]) both step paths agree, and the
    spool lags the command: x_v rises toward u at the 80 Hz valve's rate, not at once."""
    from hydroarm.actuators import ArmActuators

    from hydroarm.sim.plant import Plant

    acts = ArmActuators.paper(spool_dynamics=True)
    fast = Plant(load_arm(payload_kg=5.0), acts)
    ref = PinocchioPlant(load_arm(payload_kg=5.0), acts)
    assert fast.n == 18
    x = fast.initial_state([0.1, 0.6, 1.2], [0.0, 0.0, 0.0])
    y = x.copy()
    u = np.array([2.0, -1.0, 1.5])
    fast.step(x, u, 1e-4, 10)  # 1 ms: ω t = 0.5 rad into an 80 Hz, ζ = 0.7 step response
    assert np.all(np.abs(x[12:15]) < 0.3 * np.abs(u)) and np.all(np.sign(x[12:15]) == np.sign(u))
    for _ in range(30):
        fast.step(x, u, 1e-4, 10)
    ref.step(y, u, 1e-4, 310)
    assert np.allclose(x, y, rtol=1e-10, atol=1e-8)
    assert np.allclose(x[12:15], u, rtol=0.02)  # settled after 31 ms
