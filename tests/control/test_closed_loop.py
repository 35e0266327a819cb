"""Each controller closes the loop: behaviour checks, not trajectories.

From the paper's initial state q(0) = [0.1, 0.6, 0.8] [rad] at rest to the Sec. 4 sine
reference, whose start q_d(0) = [−60, 20, 30]° is far from q(0): there is a reaching phase.
Plants (tests/control/loop_helpers.py): the ideal-torque arm, the Eq. 15–16 ideal actuator
(nominal model = plant, no disturbance: the setting of the Lyapunov argument, Eq. 31–33) and the
hydraulic arm (hydroarm.sim.plant.Plant + ArmActuators.paper(), RK4 at 0.1 [ms], 1 [kHz] ZOH).
"""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.actuators import ArmActuators
from hydroarm.control.interface import Reference
from hydroarm.control.registry import make_controller

from hydroarm.arm import load_arm
from hydroarm.sim.plant import Plant

from . import loop_helpers as loops

DEG = np.pi / 180.0
SMC = ["bsmc", "fbsmc", "afbsmc"]


def controller(name, preset="hydroarm", dt=1e-3, **gains):
    """A controller with its own nominal arm and actuators (separate objects from the plant's)."""
    return make_controller(name, arm=load_arm(), actuators=ArmActuators.paper(), dt=dt, preset=preset,
                           gains=gains or None)


def assert_tracks(log, bound, settle, shrink):
    """Bounded error, and after ``settle`` [s] below ``bound`` [rad] and ``shrink`` × the start."""
    e = np.abs(log.e)
    e0 = e[0]
    assert np.all(e.max(axis=0) <= e0 + 2.0 * DEG), f"overshoot: max |e| {e.max(axis=0)} vs start {e0} [rad]"
    late = e[log.t >= settle].max(axis=0)
    assert np.all(late < bound), f"late max |e| {late} [rad] >= {bound} [rad]"
    assert np.all(late < shrink * e0), f"late max |e| {late} not below {shrink} × start {e0} [rad]"


# ---- ideal-torque arm --------------------------------------------------------------------------

@pytest.mark.parametrize("name", SMC)
def test_ideal_torque_tracks_and_v_is_non_increasing_outside_the_boundary_layer(arm, acts, name):
    """τ = J_a x3d on the nominal arm: V1 = ½ s1ᵀ M s1 (= V2 here: the torque is exact) decreases
    at every sample where it is above the boundary layer ½ φ1ᵀ M φ1, after the reaching phase."""
    ctrl = controller(name)
    log = loops.ideal_torque(ctrl, arm, acts, 2.5)
    assert_tracks(log, bound=1e-4, settle=1.0, shrink=1e-3)
    phi1 = np.array(ctrl.gains.phi1)
    layer = max(0.5 * phi1 @ arm.mass_matrix(q) @ phi1 for q in log.q)
    V, t = log.V1, log.t
    after = t[:-1] >= 0.05  # the reaching phase: the torque source saturates for ~30 [ms]
    outside = V[:-1] > layer
    assert np.any(after & outside)  # the check below is not vacuous
    dV = np.diff(V)
    assert np.all(dV[after & outside] < 0.0), f"V1 increased outside the layer: {dV[after & outside].max()}"
    assert V[t >= 0.5].max() < layer  # and it enters the layer and stays there
    assert V[t >= 1.0].max() < 1e-5 * layer


# ---- ideal actuator (Eq. 15–16 as the plant): the full V2 of Eq. 31 ----------------------------

@pytest.mark.parametrize("name", SMC)
def test_v2_is_non_increasing_after_the_reaching_phase_on_a_hold(arm, acts, name):
    """Disturbance-free regulation: after reaching, V2 = V1 + ½ s2ᵀ s2 + ½ υ2ᵀ Γ υ2 never rises
    (to round-off) and decays by 25 orders of magnitude."""
    q_hold = np.radians([-20.0, 40.0, 60.0])
    log = loops.ideal_actuator(controller(name), arm, acts, 1.5, substeps=4,
                               reference=lambda t: Reference.hold(q_hold))
    V, t = log.V2, log.t
    after = t[:-1] >= 0.2
    assert not np.any(log.sat[t >= 0.2])
    dV = np.diff(V)
    assert np.all(dV[after] <= 1e-12 * V[0]), f"V2 rose by {dV[after].max()} after the reaching phase"
    assert V[-1] < 1e-15 * V[0]
    assert np.abs(log.e[-1]).max() < 1e-9


def test_v2_on_the_sine_reference_rises_only_at_the_sampling_residual(arm, acts):
    """On the moving reference the sampled ẋ3d (a backward difference) leaves a residual that υ2
    holds: V2 settles near 1 (from 7e7) and its rises after reaching stay below 1e-2."""
    log = loops.ideal_actuator(controller("bsmc"), arm, acts, 1.5, substeps=4)
    V, t = log.V2, log.t
    dV = np.diff(V)
    assert V[0] > 1e7
    assert np.all(dV[t[:-1] >= 0.3] < 1e-2), dV[t[:-1] >= 0.3].max()
    assert V[t >= 0.5].max() < 1e-7 * V[0]
    assert_tracks(log, bound=1e-5, settle=1.0, shrink=1e-4)


# ---- hydraulic arm -----------------------------------------------------------------------------

@pytest.mark.parametrize("name, bound, shrink", [("pid", 3.0 * DEG, 0.2), ("bsmc", 1.0 * DEG, 0.05),
                                                 ("fbsmc", 1.0 * DEG, 0.05), ("afbsmc", 1.0 * DEG, 0.05)])
def test_hydraulic_arm_tracks_the_sine(name, bound, shrink):
    plant = Plant(load_arm(), ArmActuators.paper())
    log = loops.hydraulic(controller(name), plant, 3.0)
    assert_tracks(log, bound=bound, settle=1.5, shrink=shrink)
    assert not np.any(log.sat[log.t >= 1.0])
    du = np.abs(np.diff(log.u[log.t >= 1.0], axis=0)).max()
    assert du < 0.5, f"command jumps by {du} [V] per sample: chattering"


def test_paper_sim_gains_chatter_on_joint_3_at_1_khz_and_0_1_ms():
    """The evidence for docs/parameters.md: with K2_3 = 5e4, Γ3 = 2e7 the sampled inner loop of
    the cylinder is unstable (K2 dt = 50 at 1 [ms], 5 at 0.1 [ms]): its valve command bangs between
    the limits; the retuned "hydroarm" gains track on the same plant."""
    for dt, h, T in ((1e-3, 1e-4, 2.0), (1e-4, 1e-4, 1.2)):
        plant = Plant(load_arm(), ArmActuators.paper())
        log = loops.hydraulic(controller("bsmc", "paper-sim", dt=dt), plant, T, dt=dt, h=h)
        late = log.t >= 0.6
        assert log.sat[late, 2].mean() > 0.4, log.sat[late, 2].mean()
        u3 = log.u[late, 2]
        assert np.mean(np.abs(np.diff(u3))) > 10.0  # [V] per sample: bang-bang
        assert np.abs(log.e[late, :2]).max() < 0.5 * DEG  # joints 1–2 still follow
    plant = Plant(load_arm(), ArmActuators.paper())
    log = loops.hydraulic(controller("bsmc", "hydroarm"), plant, 2.0)
    late = log.t >= 0.6
    assert not np.any(log.sat[late])
    assert np.abs(log.e[late]).max() < 1.0 * DEG


@pytest.mark.parametrize("name, bound", [("pid", 5.0 * DEG), ("bsmc", 1.0 * DEG), ("afbsmc", 1.0 * DEG)])
def test_recovery_after_two_seconds_blocked(name, bound):
    """The arm is held at q(0) for 2 [s] while the reference moves away: the valves saturate and the
    pressures reach Ps and Pr (ξ → its floor, Remark 2). After release the error recovers within
    0.7 [s] (to 5° for the PID, whose integral action is slower); υ2 stays bounded (without the
    anti-windup it reaches ~1e4 on joint 1)."""
    plant = Plant(load_arm(), ArmActuators.paper())
    log = loops.hydraulic(controller(name), plant, 3.5, block=(0.0, 2.0))
    t = log.t
    blocked = t < 2.0
    assert np.all(log.sat[(t > 0.5) & (t < 1.2), 0])  # joint 1 pinned at its limit
    p = log.p[blocked]
    assert p.max() > 0.99 * loops.PS and p.min() < 1.05 * loops.PR
    assert np.all(np.isfinite(log.u))
    if name != "pid":
        assert np.abs(log.ups[blocked]).max() < 500.0
        assert np.abs(log.ups[t >= 2.7]).max() < 1.0
    late = np.abs(log.e[t >= 2.7]).max(axis=0)
    assert np.all(late < bound), f"error {late} [rad] 0.7 [s] after release"
