"""Hinge linkage of joint 3 (Eq. 3–6): Jacobian, inverse, virtual work and the chosen geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydroarm.actuators import HingeLinkage

Q3_MIN, Q3_MAX = math.radians(10.0), math.radians(160.0)


def test_jacobian_equals_finite_differences_to_1e_8(acts):
    lk = acts.linkage
    q = np.linspace(0.05, math.pi - 0.05, 301)
    h = 1e-5
    fd = (lk.position(q + h) - lk.position(q - h)) / (2 * h)
    np.testing.assert_allclose(lk.jacobian(q), fd, rtol=0, atol=1e-8)
    fd2 = (lk.jacobian(q + h) - lk.jacobian(q - h)) / (2 * h)
    np.testing.assert_allclose(lk.jacobian_derivative(q), fd2, rtol=0, atol=1e-8)


def test_law_of_cosines_at_hand_checked_angles(acts):
    lk = acts.linkage
    d1, d2 = 0.30, 0.075
    assert math.isclose(lk.length(math.pi / 2), math.hypot(d1, d2), rel_tol=1e-14)
    assert math.isclose(lk.length(1e-9), d1 + d2, rel_tol=1e-12)
    assert math.isclose(lk.length(math.pi), d1 - d2, rel_tol=1e-12)
    # J_a3 at 90°: −d1 d2 / hypot(d1, d2)
    assert math.isclose(lk.jacobian(math.pi / 2), -d1 * d2 / math.hypot(d1, d2), rel_tol=1e-14)


def test_inverse_returns_the_angle(acts, rng):
    lk = acts.linkage
    q = rng.uniform(0.01, math.pi - 0.01, 1000)
    np.testing.assert_allclose(lk.joint_angle(lk.position(q)), q, rtol=0, atol=1e-9)


def test_virtual_work_torque_times_joint_speed_equals_force_times_stroke_speed(acts):
    lk = acts.linkage
    t = np.linspace(0.0, 5.0, 501)
    q3 = math.radians(90.0) + math.radians(60.0) * np.sin(math.pi * t / 5)  # Case 2 shape
    q3d = math.radians(60.0) * math.pi / 5 * np.cos(math.pi * t / 5)
    h = 1e-6
    yd = (lk.position(q3 + h * q3d) - lk.position(q3 - h * q3d)) / (2 * h)  # d/dt along q3(t)
    force = 5e3 * np.cos(3 * t)
    np.testing.assert_allclose(lk.joint_torque(q3, force) * q3d, force * yd, rtol=0, atol=1e-6)


def test_chosen_geometry_covers_joint_3_limits_exactly_with_negative_jacobian(acts):
    lk, cyl = acts.linkage, acts.joint_3
    assert lk.position(Q3_MAX) == pytest.approx(0.0, abs=1e-15)
    assert lk.position(Q3_MIN) == pytest.approx(cyl.stroke, abs=1e-15)
    np.testing.assert_allclose(acts.joint_limits[2], [Q3_MIN, Q3_MAX], rtol=0, atol=1e-12)
    q = np.linspace(Q3_MIN, Q3_MAX, 2001)
    J = lk.jacobian(q)
    assert np.all(J < 0.0)
    # |J_a3| is smallest at the 10° end: d1 d2 sin 10° / (d1 + d2 cos-law length) ≈ 0.0104 m/rad
    L10 = math.sqrt(0.3**2 + 0.075**2 + 2 * 0.3 * 0.075 * math.cos(Q3_MIN))
    assert np.min(np.abs(J)) == pytest.approx(0.3 * 0.075 * math.sin(Q3_MIN) / L10, rel=1e-9)
    assert np.min(np.abs(J)) > 0.01
    # the paper's simulated range 30°…150° and experiments 20°…60° lie inside the stroke
    for deg in (20, 30, 60, 150):
        assert 0.0 < lk.position(math.radians(deg)) < cyl.stroke


def test_eq4_as_printed_has_the_wrong_sign(acts):
    """Erratum (docs/paper-notes.md): the seed prints J_a3 = d1 d2 sin(π − q3) / L without the
    minus sign that d/dq3 of Eq. 3 gives (possibly lost in the PDF extraction)."""
    lk = acts.linkage
    q = np.linspace(0.2, 3.0, 50)
    h = 1e-6
    fd = (lk.position(q + h) - lk.position(q - h)) / (2 * h)
    printed = lk.d1 * lk.d2 * np.sin(np.pi - q) / lk.length(q)
    assert np.all(np.sign(printed) == -np.sign(fd))
    np.testing.assert_allclose(-printed, fd, atol=1e-8)


def test_covering_rejects_angles_outside_zero_pi():
    from hydroarm.errors import ParameterError

    with pytest.raises(ParameterError, match="q3_max"):
        HingeLinkage.covering(0.1, 3.5, 0.3, 0.075)
