"""Appendix A/B (hydroarm.analytic) against Pinocchio on the point-mass URDF, term by term.

Each test backs a finding in docs/paper-notes.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from hydroarm.analytic import PaperModel, horizontal_from_vertical
from hydroarm.errors import ParameterError

from .conftest import random_states

N_STATES = 150
H = 1e-6


def worst(fn, arm, rng):
    return max(np.abs(fn(q, v)).max() for q, v, _ in random_states(arm, rng, N_STATES))


@pytest.mark.parametrize("term", ["M", "C", "G", "FK", "J0"])
def test_corrected_equals_pinocchio(term, point_mass_arm, rng):
    pm = PaperModel("corrected")
    a = point_mass_arm
    fns = {
        "M": lambda q, v: pm.mass_matrix(q) - a.mass_matrix(q),
        "C": lambda q, v: pm.coriolis_matrix(q, v) - a.coriolis_matrix(q, v),
        "G": lambda q, v: pm.gravity(q) - a.gravity(q),
        "FK": lambda q, v: pm.ee_position(q) - a.ee_position(q),
        "J0": lambda q, v: pm.ee_jacobian(q) - a.ee_jacobian(q),
    }
    assert worst(fns[term], a, rng) <= 1e-9


def test_printed_mass_matrix_only_m11_disagrees(point_mass_arm, rng):
    """Finding 1: m22, m23, m33 agree; m11 is written for q2 measured from the horizontal."""
    pm = PaperModel("printed")
    d = np.zeros((3, 3))
    for q, _, _ in random_states(point_mass_arm, rng, N_STATES):
        d = np.maximum(d, np.abs(pm.mass_matrix(q) - point_mass_arm.mass_matrix(q)))
    mask = np.zeros((3, 3), bool)
    mask[0, 0] = True
    assert d[mask].min() > 0.5
    assert d[~mask].max() <= 1e-12


def test_printed_model_is_the_horizontal_convention(point_mass_arm, rng):
    """Finding 1 (evidence): with the lost signs restored, the printed M, C and a G of the same
    convention equal Pinocchio under q2 → π/2 − q2, q3 → −q3."""
    pm = PaperModel("printed-signs")
    for q, v, _ in random_states(point_mass_arm, rng, N_STATES):
        qh, T = horizontal_from_vertical(q)
        vh = T @ v
        assert np.allclose(T @ pm.mass_matrix(qh) @ T, point_mass_arm.mass_matrix(q), atol=1e-12)
        assert np.allclose(T @ pm.coriolis_matrix(qh, vh) @ T, point_mass_arm.coriolis_matrix(q, v), atol=1e-12)
        assert np.allclose(T @ pm.gravity(qh), point_mass_arm.gravity(q), atol=1e-11)


def test_printed_coriolis_lost_signs(point_mass_arm, rng):
    """Finding 2: as printed (lost operators read as '+') C is not the Christoffel matrix of M:
    Ṁ − 2C is not skew; restoring the minus signs of C11, C12, C13, C22, C23 makes it skew."""
    for variant, skew in (("printed", False), ("printed-signs", True)):
        pm = PaperModel(variant)
        worst_sym = 0.0
        for q, v, _ in random_states(point_mass_arm, rng, N_STATES):
            mdot = (pm.mass_matrix(q + H * v) - pm.mass_matrix(q - H * v)) / (2 * H)
            n = mdot - 2 * pm.coriolis_matrix(q, v)
            worst_sym = max(worst_sym, np.abs(n + n.T).max())
        assert (worst_sym < 1e-7) == skew, (variant, worst_sym)


def test_c31_is_minus_c13(rng):
    """Finding 3: the text says C13 = C31; Christoffel symbols give C31 = −C13."""
    pm = PaperModel("corrected")
    for _ in range(50):
        q, v = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        C = pm.coriolis_matrix(q, v)
        assert np.isclose(C[2, 0], -C[0, 2], atol=1e-14)
        assert abs(C[0, 2]) > 0 or abs(v[0]) < 1e-12


def test_printed_gravity_lost_sign(point_mass_arm, rng):
    """Finding 4: printed G has the magnitude of the true gravity torque and the opposite sign."""
    pm = PaperModel("printed")
    for q, _, _ in random_states(point_mass_arm, rng, N_STATES):
        assert np.allclose(pm.gravity(q), -point_mass_arm.gravity(q), atol=1e-11)


def test_printed_fk_measures_z_from_the_shoulder(point_mass_arm, rng):
    """Finding 5: Appendix B's position has no l1: it equals Pinocchio's minus (0, 0, l1)."""
    pm = PaperModel("printed")
    for q, _, _ in random_states(point_mass_arm, rng, N_STATES):
        assert np.allclose(pm.ee_position(q), point_mass_arm.ee_position(q) - [0, 0, 0.3], atol=1e-12)


def test_printed_jacobian_lost_signs(point_mass_arm, rng):
    """Finding 6: J0 as printed differs only in J11, J32, J33, each by its sign."""
    pm = PaperModel("printed")
    flips = np.ones((3, 3))
    flips[0, 0] = flips[2, 1] = flips[2, 2] = -1
    for q, _, _ in random_states(point_mass_arm, rng, N_STATES):
        J = point_mass_arm.ee_jacobian(q)
        assert np.allclose(pm.ee_jacobian(q), flips * J, atol=1e-12)
        assert not np.allclose(pm.ee_jacobian(q), J)


def test_corrected_skew_symmetry(rng):
    pm = PaperModel("corrected")
    for _ in range(N_STATES):
        q, v = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
        mdot = (pm.mass_matrix(q + H * v) - pm.mass_matrix(q - H * v)) / (2 * H)
        n = mdot - 2 * pm.coriolis_matrix(q, v)
        assert np.abs(n + n.T).max() < 1e-7


def test_parameters_are_validated():
    with pytest.raises(ParameterError, match="variant"):
        PaperModel("typo")
    with pytest.raises(ParameterError, match="m2"):
        PaperModel(m2=-1.0)
