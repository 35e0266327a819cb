"""The compiled kernel against the plain-numpy transcription of the equations (tests/actuators/reference.py)."""

from __future__ import annotations

import numpy as np
from hydroarm.actuators import ArmActuators, kernel
from numba import njit

from tests.actuators import reference as ref_eq
from tests.actuators.actuator_helpers import PR, PS


def _random_states(acts, rng, n):
    lim = acts.joint_limits
    special = np.array([0.0, PR, PS, 0.5 * (PS + PR), PS + 12e5, 1e5, PR + 1e5, PS - 2e5])
    for k in range(n):
        q = rng.uniform(lim[:, 0] - 0.05, lim[:, 1] + 0.05)  # a little past the stops too
        qd = rng.uniform(-3, 3, 3)
        p = rng.uniform(-0.5e5, PS + 15e5, 6)
        mask = rng.random(6) < 0.3
        p[mask] = rng.choice(special, mask.sum())
        if k % 5 == 0:
            p[1::2] = p[0::2]  # ΔP = 0 across the actuators
        u = rng.uniform(-20, 20, 3)
        u[rng.random(3) < 0.1] = 0.0
        yield q, qd, p, u


def test_kernel_equals_numpy_reference(acts, rng):
    for q, qd, p, u in _random_states(acts, rng, 3000):
        ref = ref_eq.pressure_derivatives(acts, q, qd, p, u)
        got = acts.pressure_derivatives(q, qd, p, u)
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max() + 1e-9)
        np.testing.assert_allclose(
            acts.joint_torques(q, qd, p), ref_eq.joint_torques(acts, q, qd, p), rtol=1e-12, atol=1e-9
        )


def test_kernel_equals_reference_for_a_modified_plant(rng):
    plant = ArmActuators.paper().replace(
        joint_1__external_leakage_1=3e-13,
        joint_3__external_leakage_2=2e-13,
        bulk_modulus=0.9e9,
        valve_2__transition_pressure=2e5,
        cavitation_band=1e5,
    )
    for q, qd, p, u in _random_states(plant, rng, 500):
        np.testing.assert_allclose(
            plant.pressure_derivatives(q, qd, p, u),
            ref_eq.pressure_derivatives(plant, q, qd, p, u),
            rtol=1e-12, atol=1e-3,
        )


@njit(cache=True)
def _simulator_like_loop(q, qd, p, u, prm, n):
    """What the simulator will do: call the kernel from its own compiled code."""
    dp = np.empty(6)
    tau = np.empty(3)
    acc = 0.0
    for _ in range(n):
        kernel.pressure_rates(q, qd, p, u, prm, dp)
        kernel.actuator_torques(q, qd, p, prm, tau)
        acc += dp[0] + tau[2]
    return dp, tau, acc


def test_kernel_is_callable_from_compiled_code(acts):
    q, qd = np.array([0.1, 0.6, 0.8]), np.array([0.3, -0.2, 0.1])
    p = acts.initial_pressures(q)
    u = np.array([1.0, -2.0, 0.5])
    dp, tau, acc = _simulator_like_loop(q, qd, p, u, acts.packed_params, 3)
    np.testing.assert_allclose(dp, ref_eq.pressure_derivatives(acts, q, qd, p, u), rtol=1e-12)
    np.testing.assert_allclose(tau, ref_eq.joint_torques(acts, q, qd, p), rtol=1e-12)
    assert np.isclose(acc, 3 * (dp[0] + tau[2]))


def test_packed_params_layout_and_read_only(acts):
    prm = acts.packed_params
    assert prm.shape == (kernel.N_PARAMS,) and not prm.flags.writeable
    assert prm[kernel.G_PS] == PS and prm[kernel.G_PR] == PR
    assert prm[2 * kernel.NA + kernel.I_KIND] == 1.0 and prm[kernel.I_KIND] == 0.0
    assert prm[2 * kernel.NA + kernel.I_D0] == acts.linkage.d0
    y = np.empty(3)
    ja = np.empty(3)
    kernel.actuator_positions(np.array([0.3, 0.2, 1.0]), prm, y, ja)
    np.testing.assert_allclose(y, [0.3, 0.2, acts.linkage.position(1.0)], rtol=1e-14)
    np.testing.assert_allclose(ja, [1.0, 1.0, acts.linkage.jacobian(1.0)], rtol=1e-14)


def test_spool_kernel_equals_the_valve_class(rng):
    acts = ArmActuators.paper(spool_dynamics=True)
    for _ in range(100):
        xs, u = rng.uniform(-20, 20, 6), rng.uniform(-30, 30, 3)
        got = acts.spool_derivatives(xs, u)
        for i, valve in enumerate(acts.valves):
            dx, dv = valve.spool_rates(xs[i], xs[3 + i], u[i])
            assert got[i] == dx and np.isclose(got[3 + i], dv, rtol=1e-14, atol=1e-9)


def test_public_names_are_sorted_and_importable():
    import hydroarm.actuators as pkg

    assert pkg.__all__ == sorted(pkg.__all__)
    for name in pkg.__all__:
        assert getattr(pkg, name) is not None


def asymmetric_plant():
    """Every per-chamber parameter different between the two chambers of each actuator, and
    every per-actuator one different between the joints (dead volumes, external and internal
    leakages, valve gains, transition pressures, friction)."""
    return ArmActuators.paper().replace(
        joint_1__dead_volume_1=0.6e-4, joint_1__dead_volume_2=2.1e-4,
        joint_2__dead_volume_1=1.7e-4, joint_2__dead_volume_2=0.8e-4,
        joint_3__dead_volume_1=0.5e-4, joint_3__dead_volume_2=1.9e-4,
        joint_1__external_leakage_1=4e-12, joint_1__external_leakage_2=0.5e-12,
        joint_2__external_leakage_1=0.0, joint_2__external_leakage_2=3e-12,
        joint_3__external_leakage_1=2e-12, joint_3__external_leakage_2=6e-12,
        joint_1__internal_leakage=2e-12, joint_2__internal_leakage=7e-13, joint_3__internal_leakage=4e-12,
        valve_1__flow_gain=1.9e-8, valve_2__flow_gain=2.4e-8, valve_3__flow_gain=3.1e-8,
        valve_1__transition_pressure=3e5, valve_2__transition_pressure=7e5,
        joint_1__viscous_friction=3.0, joint_2__viscous_friction=8.0, joint_3__coulomb_friction=90.0,
    )


def test_asymmetric_chambers_reach_the_kernel(rng):
    """Parameters that differ between the two chambers of one actuator, and between joints,
    through the compiled kernel against the numpy transcription that reads them from the
    component dataclasses.

    Catches a kernel (or ``pack``) that reads the other chamber's dead volume or external
    leakage (V02 for V01, C_ex1 for C_ex2), one joint's value for another's, or packs a field in
    the wrong slot: with the paper's equal dead volumes and zero external leakages every such
    swap gives the same numbers, so the other kernel tests pass with it.
    """
    plant = asymmetric_plant()
    a = plant.actuators
    assert all(x.dead_volume_1 != x.dead_volume_2 and x.external_leakage_1 != x.external_leakage_2 for x in a)
    assert len({x.dead_volume_1 for x in a}) == 3 and len({x.external_leakage_2 for x in a}) == 3
    for q, qd, p, u in _random_states(plant, rng, 1000):
        ref = ref_eq.pressure_derivatives(plant, q, qd, p, u)
        got = plant.pressure_derivatives(q, qd, p, u)
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max() + 1e-9)
        np.testing.assert_allclose(plant.joint_torques(q, qd, p), ref_eq.joint_torques(plant, q, qd, p),
                                   rtol=1e-12, atol=1e-9)


def test_asymmetric_chambers_reach_the_controllers_kernel(rng):
    """κ_i = β A_i / V_i of Eq. 15–16 in the controllers' kernel with V01 ≠ V02 per joint, against
    the volumes written out here: F1 = −(κ1 A1 + κ2 A2) J_a and, for a pressure pair where both
    square roots are above Remark 2's floor, F2 = κ1 ξ1 + κ2 ξ2 with ξ from Eq. 11–12 as printed.

    Catches a controller kernel that takes chamber 2's dead volume for chamber 1's (or the
    stops the other way round), which the paper's equal dead volumes hide.
    """
    from hydroarm.control._bsmc_kernel import actuator_terms

    plant = asymmetric_plant()
    prm = plant.packed_params
    ps, pr, beta = PS, PR, plant.fluid.bulk_modulus
    out = np.empty((4, 3))
    for _ in range(200):
        q = rng.uniform([-1.5, -0.3, 0.3], [1.5, 1.8, 2.6])
        p = rng.uniform(PR + 5e5, PS - 5e5, 6)
        sign = rng.choice([-1.0, 1.0], 3)
        actuator_terms(q, p, prm, plant.xi_floor_pressure, sign, out)
        y, ja = ref_eq.positions(plant, q)
        for i, (act, valve) in enumerate(zip(plant.actuators, plant.valves, strict=True)):
            v1 = act.dead_volume_1 + act.area_1 * (y[i] - act.position_min)
            v2 = act.dead_volume_2 + act.area_2 * (act.position_max - y[i])
            k1, k2 = beta * act.area_1 / v1, beta * act.area_2 / v2
            p1, p2 = p[2 * i], p[2 * i + 1]
            d1, d2 = (ps - p1, p2 - pr) if sign[i] > 0 else (p1 - pr, ps - p2)
            np.testing.assert_allclose(out[1, i], -(k1 * act.area_1 + k2 * act.area_2) * ja[i], rtol=1e-12)
            np.testing.assert_allclose(out[2, i], valve.flow_gain * (k1 * np.sqrt(d1) + k2 * np.sqrt(d2)),
                                       rtol=1e-12)
            np.testing.assert_allclose(out[0, i], act.area_1 * p1 - act.area_2 * p2, rtol=1e-12, atol=1e-9)
