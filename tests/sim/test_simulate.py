"""The closed loop: reproducibility, payload timing, divergence handling, results on disk."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydroarm.arm import load_arm
from hydroarm.errors import SimulationDiverged
from hydroarm.sim import load_result, load_scenario, simulate
from tests.actuators import reference as ref_eq

from .helpers import JointPD, ProfileCommand

SHORT = {"duration": 0.5, "reference.type": "joint-sine", "reference.offset_deg": [5.0, 35.0, 45.0],
         "reference.amplitude_deg": [5.0, 5.0, 5.0], "initial.q": [0.0, 0.6, 0.8]}


def short(**extra):
    return load_scenario("paper-sim-sine", overrides={**SHORT, **extra})


def test_same_seed_identical_different_seed_differs():
    sc = short(seed=7)
    a = simulate(sc, progress=False, controller=JointPD(sc.dt_control))
    b = simulate(sc, progress=False, controller=JointPD(sc.dt_control))
    for k in a.series:
        assert np.array_equal(a.series[k], b.series[k]), k
    sc2 = short(seed=8)
    c = simulate(sc2, progress=False, controller=JointPD(sc2.dt_control))
    assert not np.array_equal(a.q_meas, c.q_meas)
    noise = a.q_meas - a.q
    assert 0.5e-4 < noise.std() < 2e-4  # the configured 1e-4 rad


def test_payload_changes_dynamics_at_its_step():
    """At rest under the pressures that hold 5 kg, a step to 20 kg at t = 0.2 s accelerates the arm
    during the very control period after the change by M⁻¹ ΔG, ΔG from the Jacobian closed form."""
    dt = 1e-4
    sc = load_scenario("paper-sim-sine", overrides={
        "duration": 0.21, "dt_control": dt, "payload.times": [0.0, 0.2], "payload.masses": [5.0, 20.0],
        "sensors.angle_noise_rad": 0.0, "sensors.pressure_noise_Pa": 0.0, "sensors.velocity_noise_rad_s": 0.0,
        "initial.q": [0.1, 0.6, 1.2]})
    ctrl = ProfileCommand(dt, lambda t: np.zeros(3), model_arm=load_arm())
    res = simulate(sc, progress=False, controller=ctrl)
    k = int(round(0.2 / dt))
    assert res.payload_kg[k - 1] == 5.0 and res.payload_kg[k] == 20.0
    # before the step: nearly at rest (pressure equilibrium holds 5 kg)
    a_before = (res.qd[k] - res.qd[k - 1]) / dt
    a_after = (res.qd[k + 1] - res.qd[k]) / dt
    arm20 = load_arm(payload_kg=20.0)
    q = res.q[k]
    dG = -arm20.ee_jacobian(q).T @ np.array([0.0, 0.0, -15.0 * 9.81])  # G(20 kg) − G(5 kg)
    predicted = np.linalg.solve(arm20.mass_matrix(q), -dG)
    assert np.allclose(a_after - a_before, predicted, rtol=0.05, atol=0.05), (a_after - a_before, predicted)
    # the controller's nominal model never sees the payload
    assert ctrl.model_arm.payload_kg == 0.0


def test_true_load_torque_is_payload_gravity_at_rest():
    sc = load_scenario("paper-sim-sine", overrides={
        "duration": 0.05, "payload.times": [0.0], "payload.masses": [10.0], "initial.q": [0.1, 0.6, 1.2],
        "sensors.angle_noise_rad": 0.0, "sensors.pressure_noise_Pa": 0.0})
    res = simulate(sc, progress=False, controller=ProfileCommand(sc.dt_control, lambda t: np.zeros(3),
                                                                   model_arm=load_arm()))
    arm = load_arm()
    q = res.q[0]
    expected = arm.ee_jacobian(q).T @ np.array([0.0, 0.0, -10.0 * 9.81])  # τ_load = J0ᵀ f_gravity
    assert np.allclose(res.tau_load[0], expected, rtol=1e-6, atol=1e-6)


def test_divergence_stops_and_keeps_the_result(tmp_path):
    sc = short(dt_plant=5e-3, dt_control=5e-3, duration=1.0)  # RK4 far past the oil column's bound
    with pytest.raises(SimulationDiverged, match=r"t = \d+\.\d+ \[s\]") as info:
        simulate(sc, progress=False, controller=JointPD(sc.dt_control))
    res = info.value.result
    assert res.status == "diverged" and 0 < len(res) < sc.n_control
    assert np.isfinite(res.q).all()
    res.save(tmp_path / "div")
    back = load_result(tmp_path / "div")
    assert back.status == "diverged" and len(back) == len(res)


def test_nan_command_is_a_divergence():
    sc = short(duration=0.1)
    ctrl = ProfileCommand(sc.dt_control, lambda t: [0.0, np.nan if t > 0.05 else 0.0, 0.0])
    with pytest.raises(SimulationDiverged, match="non-finite") as info:
        simulate(sc, progress=False, controller=ctrl)
    assert 40 <= len(info.value.result) <= 60


def test_save_load_export(tmp_path):
    sc = short(duration=0.2)
    res = simulate(sc, progress=False, controller=JointPD(sc.dt_control))
    d = res.save(tmp_path / "run")
    for f in ("result.npz", "scenario.toml", "metrics.json", "meta.json"):
        assert (d / f).is_file()
    back = load_result(d)
    for k in res.series:
        assert np.array_equal(back.series[k], res.series[k])
    from hydroarm.sim.machine import resolved_scenario

    assert back.scenario == resolved_scenario(sc)  # the scenario with both machines written out
    metrics = json.loads((d / "metrics.json").read_text())
    assert len(metrics["rmse_rad"]) == 3 and metrics["samples"] == len(res)
    csv = res.to_csv(tmp_path / "run.csv")
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape[0] == len(res) and np.allclose(data[:, 0], res.t)
    from scipy.io import loadmat

    mat = loadmat(res.to_mat(tmp_path / "run.mat"))
    assert np.allclose(mat["q"], res.q)


def test_rk4_substeps_align_with_control_period():
    """dt_control = 10 dt_plant: the logged time grid is the control grid, every sample."""
    sc = short(duration=0.1)
    res = simulate(sc, progress=False, controller=JointPD(sc.dt_control))
    assert np.allclose(np.diff(res.t), 1e-3)
    assert len(res) == 100


def test_true_load_torque_includes_friction_like_eq2():
    """Moving, without payload or model error: d = M̂ q̈ + Ĉ q̇ + Ĝ − J_a x3 = τ_actuators − J_a x3,
    the (negative of the) friction torque the actuator layer's reference implementation computes."""
    from hydroarm.sim import build_plant

    sc = load_scenario("paper-sim-sine", overrides={
        "duration": 0.3, "payload.masses": [0.0], "payload.times": [0.0], "initial.q": [0.1, 0.6, 1.2],
        "sensors.angle_noise_rad": 0.0, "sensors.pressure_noise_Pa": 0.0, "sensors.velocity_noise_rad_s": 0.0})
    ctrl = ProfileCommand(sc.dt_control, lambda t: np.array([2.0, -1.5, 1.0]), model_arm=load_arm())
    res = simulate(sc, progress=False, controller=ctrl)
    plant = build_plant(sc)
    acts = plant.actuators
    k = len(res) - 1
    x = np.concatenate([res.q[k], res.qd[k], res.p[k]])
    _, ja = acts.actuator_positions(res.q[k])
    friction = ja * res.x3[k] - ref_eq.joint_torques(acts, res.q[k], res.qd[k], res.p[k])
    assert np.abs(res.qd[k]).min() > 0.05 and np.abs(friction).min() > 1.0  # really moving, really rubbing
    assert np.allclose(res.tau_load[k], -friction, rtol=1e-6, atol=1e-6)
    assert np.allclose(plant.torques(x), ja * res.x3[k] - friction, atol=1e-6)
