"""Arm (Pinocchio) checked against independent computations: finite differences, energy, closed forms."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hydroarm.urdf import path

from hydroarm.arm import example_robot_urdf, load_arm
from hydroarm.errors import ParameterError, ReachabilityError, UrdfError

from .conftest import random_states

H = 1e-6  # central-difference step: truncation O(h²) ≈ 1e-12, round-off O(eps/h) ≈ 1e-10


def mdot_fd(arm, q, v):
    return (arm.mass_matrix(q + H * v) - arm.mass_matrix(q - H * v)) / (2 * H)


@pytest.mark.parametrize("name", ["hydroarm.urdf", "hydroarm_realistic.urdf"])
def test_mass_matrix_symmetric_positive_definite(name, rng):
    arm = load_arm(path(name))
    for q, _, _ in random_states(arm, rng, 100):
        M = arm.mass_matrix(q)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0


def test_coriolis_is_christoffel_form(paper_arm, rng):
    """Ṁ − 2C is skew and C q̇ + G equals RNEA's nonlinear effects (finite-difference Ṁ)."""
    for q, v, _ in random_states(paper_arm, rng, 100):
        C = paper_arm.coriolis_matrix(q, v)
        N = mdot_fd(paper_arm, q, v) - 2 * C
        assert np.abs(N + N.T).max() < 1e-7
        assert np.allclose(C @ v + paper_arm.gravity(q), paper_arm.nonlinear_effects(q, v), atol=1e-10)


def test_gravity_is_gradient_of_potential_energy(paper_arm, rng):
    for q, _, _ in random_states(paper_arm, rng, 50):
        U = lambda x: pin.computePotentialEnergy(paper_arm.model, paper_arm.data, x)  # noqa: E731
        grad = np.array([(U(q + H * e) - U(q - H * e)) / (2 * H) for e in np.eye(3)])
        assert np.allclose(paper_arm.gravity(q), grad, atol=1e-6)


def test_inverse_forward_dynamics_round_trip(paper_arm, rng):
    for q, v, a in random_states(paper_arm, rng, 100):
        tau = paper_arm.inverse_dynamics(q, v, a)
        assert np.allclose(tau, paper_arm.mass_matrix(q) @ a + paper_arm.nonlinear_effects(q, v), atol=1e-9)
        assert np.allclose(paper_arm.forward_dynamics(q, v, tau), a, atol=1e-9)


def test_ee_jacobian_matches_finite_differences(paper_arm, rng):
    for q, _, _ in random_states(paper_arm, rng, 100):
        fd = np.column_stack([(paper_arm.ee_position(q + H * e) - paper_arm.ee_position(q - H * e)) / (2 * H)
                              for e in np.eye(3)])
        assert np.allclose(paper_arm.ee_jacobian(q), fd, atol=1e-8)


def test_ik_round_trip_over_the_workspace(paper_arm, rng):
    lo, hi = paper_arm.lower_limits, paper_arm.upper_limits
    for _ in range(150):
        q_true = rng.uniform(lo, hi)
        p = paper_arm.ee_position(q_true)
        q = paper_arm.ik(p)
        assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)
        assert np.linalg.norm(paper_arm.ee_position(q) - p) <= 1e-9


def test_ik_reports_unreachable_points(paper_arm):
    with pytest.raises(ReachabilityError, match="not reachable"):
        paper_arm.ik([1.5, 0.0, 0.3])  # beyond l2 + l3 = 0.7 m from the shoulder
    with pytest.raises(ReachabilityError, match="not reachable"):
        paper_arm.ik([0.0, 0.0, 1.2])  # straight up needs q3 = 0, below its 10° limit
    with pytest.raises(ReachabilityError, match="finite"):
        paper_arm.ik([np.nan, 0.0, 0.3])


def test_payload_adds_its_gravity_torque(rng):
    """G(q; m) − G(q; 0) = −J0ᵀ (0, 0, −m g) for a point mass at the end effector."""
    arm = load_arm()
    for q, _, _ in random_states(arm, rng, 30):
        g0 = arm.gravity(q)
        arm.set_payload(20.0)
        g20 = arm.gravity(q)
        expected = -arm.ee_jacobian(q).T @ np.array([0.0, 0.0, -20.0 * 9.81])
        assert np.allclose(g20 - g0, expected, atol=1e-9)
        arm.set_payload(0.0)
        assert np.allclose(arm.gravity(q), g0, atol=1e-12)  # replaced, not accumulated
    with pytest.raises(ParameterError, match="payload"):
        arm.set_payload(-1.0)
    with pytest.raises(ParameterError, match="payload"):
        arm.set_payload(float("nan"))


def test_load_arm_payload_argument():
    assert load_arm(payload_kg=5.0).payload_kg == 5.0


def test_example_robot_data_ur5_reduced_to_three_joints(rng):
    urdf = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    assert urdf.is_file()
    arm = load_arm(urdf, joints=["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"])
    assert arm.joint_names == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]
    for q, v, a in random_states(arm, rng, 50):
        tau = arm.inverse_dynamics(q, v, a)
        assert np.allclose(arm.forward_dynamics(q, v, tau), a, atol=1e-8)
        N = mdot_fd(arm, q, v) - 2 * arm.coriolis_matrix(q, v)
        assert np.abs(N + N.T).max() < 1e-6
    # locking the wrist elsewhere changes the dynamics of the remaining joints
    bent = load_arm(urdf, lock={"wrist_1_joint": 1.0, "wrist_2_joint": 0.5, "wrist_3_joint": 0.0})
    q = np.array([0.1, -0.5, 0.7])
    assert not np.allclose(bent.gravity(q), arm.gravity(q))


def test_example_robot_data_with_too_few_joints():
    with pytest.raises(UrdfError, match="exactly 3 movable"):
        load_arm(example_robot_urdf("double_pendulum_description/urdf/double_pendulum.urdf"))


def test_unknown_example_robot_file():
    with pytest.raises(UrdfError, match="ships no file"):
        example_robot_urdf("nothing/here.urdf")
