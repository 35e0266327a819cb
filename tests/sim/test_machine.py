"""Plant and controller machines from the scenario: a user's arm (URDF built with yourdfpy) with its
own hydraulics changes the run; hydraulics that cannot reach the arm's limits exit 2 naming the
joint and range; per-joint overrides act on one machine and one joint; the saved scenario holds
both machines in full; divergence bounds come from the machine."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hydroarm.actuators import kernel as K
from hydroarm.urdf import hydraulics_path
from hydroarm.urdf.generate import ArmGeometry, build_robot

from hydroarm.cli import main
from hydroarm.errors import MachineError, ScenarioError, SimulationDiverged
from hydroarm.sim import build_plant, load_result, load_scenario, simulate
from hydroarm.sim.machine import resolved_scenario
from hydroarm.sim.simulate import build_nominal, divergence_bounds

from .helpers import JointPD, ProfileCommand

SHORT = {"duration": 0.3, "sensors.angle_noise_rad": 0.0, "sensors.pressure_noise_Pa": 0.0,
         "sensors.velocity_noise_rad_s": 0.0}


def _hinge(q, d1=0.30, d2=0.075):
    return math.sqrt(d1 * d1 + d2 * d2 + 2.0 * d1 * d2 * math.cos(q))  # Eq. 3


def _user_arm(tmp_path, name, j2_deg=(-20.0, 110.0), j3_deg=(20.0, 150.0)):
    geom = ArmGeometry(q_lower=(math.radians(-120.0), math.radians(j2_deg[0]), math.radians(j3_deg[0])),
                       q_upper=(math.radians(120.0), math.radians(j2_deg[1]), math.radians(j3_deg[1])))
    f = tmp_path / f"{name}.urdf"
    f.write_bytes(build_robot("paper", geom).write_xml_string())
    return f


def _hydraulics(path, j2_deg, j3_deg):
    """The paper's file with joint 2's stops and joint 3's hinge set to cover the given ranges."""
    text = hydraulics_path().read_text()
    lo, hi = math.radians(j3_deg[0]), math.radians(j3_deg[1])
    subs = {"lower_stop_deg = -30.0": f"lower_stop_deg = {j2_deg[0]!r}",
            "upper_stop_deg = 120.0\nflow_gain = 2.16e-8\nmax_command = 15.0\ntransition_pressure = 5.0e5\n"
            "spool_frequency_hz = 80.0\nspool_damping = 0.7\ndead_volume_1 = 1.2e-4\ndead_volume_2 = 1.2e-4\n"
            "leakage = 5.0e-13\nexternal_leakage_1 = 0.0\nexternal_leakage_2 = 0.0\nviscous_friction = 5.0\n"
            "coulomb_friction = 10.0\ncoulomb_velocity = 0.05\n\n[joint3]":
            f"upper_stop_deg = {j2_deg[1]!r}\nflow_gain = 2.16e-8\n\n[joint3]",
            "stroke = 0.1431353421471134": f"stroke = {_hinge(lo) - _hinge(hi)!r}",
            "d0 = 0.2309520124714962": f"d0 = {_hinge(hi)!r}"}
    for a, b in subs.items():
        assert a in text, a
        text = text.replace(a, b)
    path.write_text(text)
    return path


def _run(args, tmp_path, capsys):
    code = main(["run", "paper-sim-sine", "--no-progress", "--set", "duration=0.4", *args])
    return code, capsys.readouterr()


def test_user_arm_with_its_hydraulics_gives_a_different_run_and_short_hydraulics_exit_2(tmp_path, capsys):
    """Must show 1: a yourdfpy arm whose joint 2 is limited to −20 … 110° and joint 3 to 20 … 150°,
    with hydraulics beside it that cover exactly those limits, runs differently from the paper's
    arm (other chamber volumes and hinge); the same arm with a cylinder that covers only
    30 … 140° exits 2 with one line naming joint 3 and the uncovered ranges."""
    user = _user_arm(tmp_path, "user")
    _hydraulics(tmp_path / "user.hydraulics.toml", (-20.0, 110.0), (20.0, 150.0))
    code, cap = _run(["--urdf", str(user), "--out", str(tmp_path / "user-run")], tmp_path, capsys)
    assert code == 0, cap.err
    code, cap = _run(["--out", str(tmp_path / "paper-run")], tmp_path, capsys)
    assert code == 0, cap.err
    mine, paper = load_result(tmp_path / "user-run"), load_result(tmp_path / "paper-run")
    assert not np.allclose(mine.p, paper.p, rtol=1e-3) and not np.array_equal(mine.q, paper.q)
    saved = mine.scenario
    assert saved.plant.urdf == str(user) and saved.plant.hydraulics == str(tmp_path / "user.hydraulics.toml")
    assert saved.plant.joint2["lower_stop_deg"] == -20.0 and saved.controller.joint2["upper_stop_deg"] == 110.0

    _hydraulics(tmp_path / "user.hydraulics.toml", (-20.0, 110.0), (30.0, 140.0))
    code, cap = _run(["--urdf", str(user), "--out", str(tmp_path / "short")], tmp_path, capsys)
    assert code == 2
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert "joint 3:" in lines[0] and "covers 30.00° … 140.00°" in lines[0]
    assert "20.00° … 30.00° and 140.00° … 150.00° uncovered" in lines[0]


def test_urdf_without_hydraulics_gets_the_papers_and_says_so_once(tmp_path, capsys):
    user = _user_arm(tmp_path, "bare")
    for _ in range(2):
        sc = load_scenario("paper-sim-sine", overrides={"plant.urdf": str(user), "controller.urdf": str(user)})
    err = capsys.readouterr().err
    assert err.count("has no hydraulics file") == 1 and "hydroarm.hydraulics.toml" in err
    assert np.array_equal(build_plant(sc).prm, build_plant(load_scenario("paper-sim-sine")).prm)


def test_urdf_limits_past_the_papers_strokes_are_a_machine_error(tmp_path):
    wide = _user_arm(tmp_path, "wide", j2_deg=(-40.0, 110.0))
    with pytest.raises(MachineError, match=r"^plant: .*|joint 2: the actuator's stops cover -30.00° … 120.00°"):
        load_scenario("paper-sim-sine", overrides={"plant.urdf": str(wide)})
    with pytest.raises(MachineError, match=r"joint 2: .*-40.00° … -30.00° uncovered \(controller: URDF"):
        load_scenario("paper-sim-sine", overrides={"controller.urdf": str(wide)})


def _valve_gains(prm):
    return [prm[i * K.NA + K.I_KQ] for i in range(3)]


def test_joint_override_changes_that_joint_of_that_machine_only(tmp_path, capsys):
    """Must show 3: plant.joint3.flow_gain_scale = 1.3 changes joint 3's valve of the plant only;
    controller.joint2.leakage changes the controller's joint 2 only; the run's saved scenario holds
    the resolved plant and controller machines."""
    base = load_scenario("paper-sim-sine")
    sc = load_scenario("paper-sim-sine", overrides={"plant.joint3.flow_gain_scale": 1.3,
                                                    "controller.joint2.leakage": 2e-12})
    p0, p1 = build_plant(base).prm, build_plant(sc).prm
    assert np.nonzero(p0 != p1)[0].tolist() == [2 * K.NA + K.I_KQ]
    assert p1[2 * K.NA + K.I_KQ] == pytest.approx(3.5e-8 * 1.3, rel=1e-15)
    c0, c1 = build_nominal(base)[1].packed_params, build_nominal(sc)[1].packed_params
    assert np.nonzero(c0 != c1)[0].tolist() == [1 * K.NA + K.I_CIN] and c1[K.NA + K.I_CIN] == 2e-12

    code = main(["run", "paper-sim-sine", "--no-progress", "--set", "duration=0.1", "--set",
                 "plant.joint3.flow_gain_scale=1.3", "--out", str(tmp_path / "run")])
    assert code == 0, capsys.readouterr().err
    saved = load_result(tmp_path / "run").scenario
    assert saved.plant.joint3["flow_gain"] == pytest.approx(3.5e-8 * 1.3, rel=1e-15)
    assert saved.plant.joint1["flow_gain"] == 2.16e-8 and saved.controller.joint3["flow_gain"] == 3.5e-8
    assert saved.plant.fluid["bulk_modulus"] == 1.25e9 and saved.plant.hydraulics == "hydroarm.hydraulics.toml"
    assert np.array_equal(build_plant(saved).prm, p1)


def test_older_plant_keys_equal_their_per_joint_spelling():
    old = load_scenario("paper-sim-sine", overrides={"plant.flow_gain_scale": 1.1, "plant.bulk_modulus_scale": 0.7,
                                                     "plant.valve_dynamics": True, "plant.supply_bar": 120.0})
    new = load_scenario("paper-sim-sine", overrides={
        "plant.joint1.flow_gain_scale": 1.1, "plant.joint2.flow_gain_scale": 1.1, "plant.joint3.flow_gain_scale": 1.1,
        "plant.fluid.bulk_modulus_scale": 0.7, "plant.valve_dynamics": True,
        "plant.supply.supply_pressure": 120e5, "plant.relief.cracking_pressure": 132e5})
    np.testing.assert_allclose(build_plant(old).prm, build_plant(new).prm, rtol=1e-15, atol=0.0)
    assert build_plant(old).spool


def test_saved_scenario_reruns_the_same_machines(tmp_path):
    """The resolved scenario (every hydraulic value written out, older keys folded in) rebuilds the
    same plant and controller model and the same run, bit for bit."""
    sc = load_scenario("paper-sim-sine", overrides={**SHORT, "plant.flow_gain_scale": 0.9, "arm.mass_scale": 1.1,
                                                    "plant.fluid.bulk_modulus_scale": 0.8,
                                                    "controller.joint3.coulomb_friction": 200.0})
    a = simulate(sc, progress=False)
    a.save(tmp_path / "a")
    back = load_result(tmp_path / "a").scenario
    assert back == resolved_scenario(sc) and back.plant.flow_gain_scale == 1.0
    assert back.plant.joint1["flow_gain"] == pytest.approx(2.16e-8 * 0.9, rel=1e-15)
    b = simulate(back, progress=False)
    for key in ("q", "p", "u", "d_hat", "tau_load"):
        assert np.array_equal(a.series[key], b.series[key]), key
    assert json.loads((tmp_path / "a" / "metrics.json").read_text())["samples"] == len(a)


def test_logged_load_torque_uses_the_controllers_hydraulics(rng):
    """d = M̂ q̈ + Ĉ q̇ + Ĝ − Ĵ_a x̂3 with the controller's hinge and areas: a controller whose
    cylinder is wider and whose hinge arm is longer logs d from its own Ĵ_a and Â1, Â2."""
    from hydroarm.sim.step import plant_terms

    lo, hi = math.radians(10.0), math.radians(160.0)
    d0, stroke = _hinge(hi, 0.32, 0.08), _hinge(lo, 0.32, 0.08) - _hinge(hi, 0.32, 0.08)
    sc = load_scenario("paper-sim-sine", overrides={
        "controller.joint3.bore_diameter": 0.05, "controller.joint3.d1": 0.32, "controller.joint3.d2": 0.08,
        "controller.joint3.d0": d0, "controller.joint3.stroke": stroke})
    plant = build_plant(sc)
    nominal, acts = build_nominal(sc)
    states = np.empty((20, 12))
    for k in range(20):
        x = plant.initial_state(rng.uniform([-1.0, 0.0, 0.5], [1.0, 1.5, 2.5]), np.zeros(3))
        x[3:6] = rng.uniform(-1.0, 1.0, 3)
        x[6:12] += rng.uniform(-1e6, 1e6, 6)
        states[k] = x
    terms = plant_terms(plant, (nominal, acts), states, np.full(20, plant.arm.payload_kg))
    for k, x in enumerate(states):
        qdd = plant.arm.forward_dynamics(x[0:3], x[3:6], plant.torques(x))
        _, ja = acts.actuator_positions(x[0:3])
        expected = nominal.inverse_dynamics(x[0:3], x[3:6], qdd) - ja * acts.actuator_forces(x[6:12])
        np.testing.assert_allclose(terms[k, 2], expected, rtol=1e-8, atol=1e-6)
        _, ja_plant = plant.actuators.actuator_positions(x[0:3])
        assert abs(ja[2] - ja_plant[2]) > 1e-4


def test_ten_volt_step_on_joint_3_completes():
    """Must show 4: 10 V on joint 3 from q = (0, 0.6, 0.5), no payload, reaches about 21 rad/s near
    the 10° stop: physics (the bound is 3 × the valve's unloaded speed, 269 rad/s at 10°)."""
    sc = load_scenario("paper-sim-sine", overrides={**SHORT, "initial.q": [0.0, 0.6, 0.5], "payload.masses": [0.0],
                                                    "payload.times": [0.0]})
    res = simulate(sc, progress=False, controller=ProfileCommand(sc.dt_control, lambda t: [0.0, 0.0, 10.0]))
    assert res.status == "completed" and np.abs(res.qd[:, 2]).max() > 20.0
    assert res.q[:, 2].min() < math.radians(10.0)  # it hit the stop
    v_bound, p_bound = divergence_bounds(build_plant(sc))
    assert v_bound[2] > 10 * v_bound[0] and p_bound == pytest.approx(1.1e8)


def test_diverging_run_is_stopped_naming_the_bound_it_crossed():
    """RK4 at 5 ms, far past the oil column's stability limit: stopped, and the message gives the
    joint, its speed and the machine's bound."""
    sc = load_scenario("paper-sim-sine", overrides={"dt_plant": 5e-3, "dt_control": 5e-3, "duration": 1.0})
    v_bound, _ = divergence_bounds(build_plant(sc))
    with pytest.raises(SimulationDiverged, match=r"velocity .* is past the bound") as info:
        simulate(sc, progress=False, controller=JointPD(sc.dt_control))
    msg = str(info.value)
    j = int(msg.split("joint ")[1].split()[0])
    assert f"±{v_bound[j - 1]:.4g} [rad/s]" in msg and "unloaded speed" in msg


def test_bad_override_is_one_line_naming_the_field_value_and_unit(capsys):
    code = main(["run", "paper-sim-sine", "--no-progress", "--set", "plant.joint3.flow_gain=-1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "plant.joint3.flow_gain: must be > 0 [m³/(s·V·√Pa)], got -1" in err[0]
    with pytest.raises(ScenarioError, match=r"unknown field controller.joint2.leak;"):
        load_scenario("paper-sim-sine", overrides={"controller.joint2.leak": 1e-12})


def test_urdf_option_sets_plant_and_controller_and_old_key_conflicts_are_named(tmp_path):
    from argparse import Namespace

    from hydroarm.commands._common import overrides_from

    user = _user_arm(tmp_path, "opt")
    ov = overrides_from(Namespace(sets=[], urdf=str(user)))
    assert ov["plant.urdf"] == ov["arm.urdf"] == ov["controller.urdf"] == str(user)
    with pytest.raises(ScenarioError, match="arm.urdf = .* and plant.urdf = .* disagree"):
        load_scenario("paper-sim-sine", overrides={"arm.urdf": "hydroarm_realistic.urdf", "plant.urdf": str(user)})
    sc = load_scenario("paper-sim-sine", overrides={"arm.urdf": "hydroarm_realistic.urdf"})  # the older spelling
    assert build_plant(sc).arm.urdf_path.name == "hydroarm_realistic.urdf"
    assert build_nominal(sc)[0].urdf_path.name == "hydroarm.urdf"  # the controller keeps its own model
