"""The controller's actuator terms of Eq. 15–16 against the numpy derivation of
tests/actuators/reference.py (``control_terms``), through every path that computes them:
``ArmActuators.control_terms``, the compiled ``actuator_terms`` and the BSMC kernel.

The package computes x3, F1, F2 and J_a once (``hydroarm.actuators.kernel.control_terms`` on
the scalars of ``base_actuator``); the reference derives them from ẋ3 = A1 Ṗ1 − A2 Ṗ2 with β
factored out (F1 = −β (A1²/V1 + A2²/V2) J_a, F2 = β (A1 ξ1/V1 + A2 ξ2/V2)), reading every
parameter from the component dataclasses. Tolerances: the two forms differ only in the order of
a few roundings (about 1e-16 relative each); F1's and F2's two terms have the same sign, so
rtol 1e-12 holds with room. x3 = A1 P1 − A2 P2 can cancel, so it gets an absolute part of
1e-12 (|A1 P1| + |A2 P2|).

Catches: κ1 and κ2 taken from the other chamber's volume or area, a dead volume or stop read
from the wrong chamber (the asymmetric plant has V01 ≠ V02 and different joints), the floor
of Remark 2 applied on one branch or chamber only, ξ's branches swapped, and an F1 or F2 that
drops a chamber; through the BSMC kernel as well as through the class.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydroarm.actuators import ArmActuators, kernel
from hydroarm.actuators.arm_actuators import ControlTerms
from hydroarm.control.bsmc import BSMC
from hydroarm.control.gains import Gains

from hydroarm.arm import load_arm
from tests.actuators import reference as ref_eq
from tests.actuators.actuator_helpers import PR, PS
from tests.actuators.test_kernel import asymmetric_plant
from tests.control.law_reference import DT, random_case, reference_law


def _plants():
    asym = asymmetric_plant()
    return {"paper": ArmActuators.paper(), "asymmetric": asym,
            "asymmetric, high floor": asym.replace(xi_floor_pressure=4e5)}


def _states(acts, rng, n):
    """Angles a little past the stops too, pressures over and beyond [Pr, Ps] (with the values
    at which a metering edge's drop is zero or below the floor), both command signs and zero."""
    lim = acts.joint_limits
    special = np.array([PR, PS, PR + 1e3, PS - 1e3, PS + 2e5, 1e5, 0.5 * (PS + PR)])
    for _ in range(n):
        q = rng.uniform(lim[:, 0] - 0.05, lim[:, 1] + 0.05)
        p = rng.uniform(-0.5e5, PS + 15e5, 6)
        mask = rng.random(6) < 0.3
        p[mask] = rng.choice(special, mask.sum())
        yield q, p, rng.choice([-1.0, 0.0, 1.0], 3)


def _close(got, want, p, acts):
    x3, f1, f2, ja = want
    scale = np.array([abs(a.area_1 * p[2 * i]) + abs(a.area_2 * p[2 * i + 1]) for i, a in enumerate(acts.actuators)])
    np.testing.assert_allclose(got[0], x3, rtol=1e-12, atol=1e-12 * scale.max())
    np.testing.assert_allclose(got[1], f1, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(got[2], f2, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(got[3], ja, rtol=1e-14, atol=0.0)


@pytest.mark.parametrize("name", sorted(_plants()))
def test_class_and_kernel_equal_the_numpy_reference(name, rng):
    acts = _plants()[name]
    out = np.empty((4, 3))
    for q, p, sign in _states(acts, rng, 1500):
        want = ref_eq.control_terms(acts, q, p, sign)
        _close(acts.control_terms(q, rng.uniform(-2, 2, 3), p, sign), want, p, acts)
        kernel.actuator_terms(q, p, acts.packed_params, acts.xi_floor_pressure, sign, out)
        _close(out, want, p, acts)
        assert np.all(out[2] > 0.0)  # Remark 2


@pytest.mark.parametrize("name", sorted(_plants()))
def test_stiffness_and_leakage_use_the_same_kappas(name, rng):
    """hydraulic_stiffness = β (A1²/V1 + A2²/V2) J_a² = −F1 J_a, and Δ_leak with κ_i = β A_i / V_i,
    from the reference's volumes."""
    acts = _plants()[name]
    beta, pr = acts.fluid.bulk_modulus, acts.supply.return_pressure
    for q, p, sign in _states(acts, rng, 300):
        _, f1, _, ja = ref_eq.control_terms(acts, q, p, sign)
        np.testing.assert_allclose(acts.hydraulic_stiffness(q), -f1 * ja, rtol=1e-12, atol=0.0)
        y, _ = ref_eq.positions(acts, q)
        leak = np.empty(3)
        for i, a in enumerate(acts.actuators):
            v1 = a.dead_volume_1 + a.area_1 * max(y[i] - a.position_min, 0.0)
            v2 = a.dead_volume_2 + a.area_2 * max(a.position_max - y[i], 0.0)
            p1, p2 = p[2 * i], p[2 * i + 1]
            cross = a.internal_leakage * (p1 - p2)
            # ẋ3's leakage part: κ1 (−C_in ΔP − C_ex1 (P1 − Pr)) − κ2 (C_in ΔP − C_ex2 (P2 − Pr))
            leak[i] = (beta * a.area_1 / v1 * (-cross - a.external_leakage_1 * (p1 - pr))
                       - beta * a.area_2 / v2 * (cross - a.external_leakage_2 * (p2 - pr)))
        np.testing.assert_allclose(acts.force_rate_leakage(q, p), leak, rtol=1e-9, atol=1e-12 * np.abs(leak).max())


class _NumpyTerms:
    """The actuator methods reference_law reads, answered by the numpy reference."""

    def __init__(self, acts):
        self._acts = acts

    def actuator_positions(self, q):
        return ref_eq.positions(self._acts, q)

    def actuator_forces(self, p):
        return ref_eq.control_terms(self._acts, np.zeros(3), p, np.ones(3))[0]

    def control_terms(self, q, qd, p, u_sign):
        return ControlTerms(*ref_eq.control_terms(self._acts, q, p, u_sign))


@pytest.fixture(scope="module")
def arm():
    return load_arm()


@pytest.mark.parametrize("name", ["asymmetric", "asymmetric, high floor"])
def test_the_bsmc_kernel_takes_the_same_terms(arm, name, rng):
    """The BSMC kernel's U, s2, x3d on its first sample against Eq. 17–29 in numpy with the
    reference's Eq. 15–16 terms (no saturation: the raw law; both signs of U occur)."""
    acts = _plants()[name]
    g = Gains.preset("hydroarm", {"xd_cutoff_hz": math.inf})
    umax = 1e6
    ctrl = BSMC(arm, acts, DT, g, voltage_limit=umax)
    signs = set()
    for _ in range(200):
        ctrl.reset()
        m, r = random_case(rng, arm, acts)
        cmd = ctrl.update(0.0, m, r)
        want = reference_law(arm, _NumpyTerms(acts), g, m, r, np.array(g.K1), np.array(g.eta), np.zeros(3),
                             np.zeros(3), umax)
        d = cmd.diagnostics
        for key in ("s2", "x3d"):
            np.testing.assert_allclose(getattr(d, key), want[key], rtol=1e-9, atol=1e-9, err_msg=key)
        np.testing.assert_allclose(cmd.u, want["u"], rtol=1e-9, atol=1e-12)
        signs.update(np.sign(cmd.u).tolist())
    assert {-1.0, 1.0} <= signs
