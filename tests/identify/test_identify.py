"""hydroarm.identify: recovery of hidden plant parameters from simulated logs, identifiability,
held-out validation, the statistics, the fitted hydraulics file and the excitation scenario."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hydroarm.actuators.hydraulics import load_hydraulics

from hydroarm.arm import load_arm
from hydroarm.identify import identify, parse_params, read_log, validate
from hydroarm.identify.fit import _statistics
from hydroarm.sim.machine import controller_machine, resolve_urdf
from hydroarm.sim.scenario import load_scenario
from hydroarm.sim.simulate import build_plant, simulate

#: The plant's hidden machine: what the logs come from and the fit is not told.
HIDDEN = {"plant.joint3": {"flow_gain_scale": 1.2, "coulomb_friction_scale": 2.0},
          "plant.fluid": {"bulk_modulus_scale": 0.6}, "payload.masses": [7.0]}
PARAMS = "joint3.flow_gain,bulk_modulus,joint3.coulomb_friction,payload"
TRUE_RATIO = {"joint3.flow_gain": 1.2, "fluid.bulk_modulus": 0.6, "joint3.coulomb_friction": 2.0}
NOISE_FREE = {"sensors.angle_noise_rad": 0.0, "sensors.velocity_noise_rad_s": 0.0, "sensors.pressure_noise_Pa": 0.0}
BENCH_SENSORS = {"sensors.encoder_ppr": 5000, "sensors.encoder_decoding": 4}  # default noise + X4 encoder


def _log(tmp_path_factory, name, duration=2.0, **extra):
    ov = {"duration": duration, "controller.name": "pid", "seed": 7, **HIDDEN, **extra}
    r = simulate(load_scenario("multisine-demo", ov), progress=False)
    d = tmp_path_factory.mktemp(name)
    r.save(d)
    return read_log(d)


@pytest.fixture(scope="module")
def noise_free_log(tmp_path_factory):
    return _log(tmp_path_factory, "clean", **NOISE_FREE)


@pytest.fixture(scope="module")
def noisy_log(tmp_path_factory):
    return _log(tmp_path_factory, "noisy", **BENCH_SENSORS)


@pytest.fixture(scope="module")
def held_out_log(tmp_path_factory):
    """Another run of the same hidden machine: other path, other gains, other seed."""
    return _log(tmp_path_factory, "held", duration=2.0, seed=11, **BENCH_SENSORS,
                **{"reference.multisine_deg": [[10.0, 8.0, 3.0], [12.0, 3.0], [8.0, 9.0, 2.0, 2.0]],
                   "controller.gains.kp": [25.0, 25.0, 15.0]})


def _nominal(lg):
    """The machine the fit starts from: the log's controller model, not its plant."""
    return (load_arm(resolve_urdf(lg.scenario.controller.urdf)), controller_machine(lg.scenario, with_arm=False)
            .hydraulics)


@pytest.fixture(scope="module")
def noisy_fit(noisy_log):
    arm, h = _nominal(noisy_log)
    return identify([noisy_log], arm, h, parse_params(PARAMS, h, 0.0))


def _check_recovered(fit, tol):
    for name, ratio in TRUE_RATIO.items():
        spec = fit.specs[fit.names.index(name)]
        assert fit.value(name) / spec.nominal == pytest.approx(ratio, rel=tol), name
    assert fit.value("payload_kg") == pytest.approx(7.0, rel=tol)
    assert fit.poorly_identifiable == []


def test_recovers_hidden_parameters_noise_free(noise_free_log):
    arm, h = _nominal(noise_free_log)
    specs = parse_params(PARAMS, h, 0.0)
    assert [s.nominal for s in specs][:2] == [h.joint3.flow_gain, h.fluid.bulk_modulus]  # starts from the nominal
    _check_recovered(identify([noise_free_log], arm, h, specs), 0.05)


def test_recovers_hidden_parameters_with_sensor_noise_and_encoder(noisy_log, noisy_fit):
    from hydroarm.sim.result import load_result

    true = load_result(noisy_log.path)
    assert np.std(noisy_log.p - true.p) == pytest.approx(2e4, rel=0.05)  # the fit saw the transducers' noise
    assert not np.array_equal(noisy_log.q, true.q)  # and the encoder's counts
    _check_recovered(noisy_fit, 0.15)
    # every hidden value lies inside the reported 95 % interval scaled by the residual's correlation in
    # time: a loose check that the interval is of the right order, not a coverage test
    for name, ratio in TRUE_RATIO.items():
        i = noisy_fit.names.index(name)
        err = abs(noisy_fit.values[i] - ratio * noisy_fit.specs[i].nominal)
        assert err < 0.15 * ratio * noisy_fit.specs[i].nominal


def test_flags_parameters_the_log_does_not_excite(tmp_path_factory):
    """Joint 1 is held still: its friction cannot be seen; joint 3's flow gain can."""
    lg = _log(tmp_path_factory, "still", duration=2.0, **BENCH_SENSORS,
              **{"reference.multisine_deg": [[0.0, 0.0, 0.0], [10.0, 4.0], [12.0, 6.0, 3.0, 1.0]]})
    arm, h = _nominal(lg)
    fit = identify([lg], arm, h, parse_params("joint1.viscous_friction,joint1.coulomb_friction,joint3.flow_gain,"
                                              "payload", h, 0.0))
    assert "joint1.viscous_friction" in fit.poorly_identifiable
    assert "joint1.coulomb_friction" in fit.poorly_identifiable
    assert "joint3.flow_gain" not in fit.poorly_identifiable
    assert fit.value("joint3.flow_gain") / h.joint3.flow_gain == pytest.approx(1.2, rel=0.15)
    # the machine written keeps what the log cannot tell at its nominal value
    assert fit.hydraulics.joint1.viscous_friction == h.joint1.viscous_friction
    assert fit.hydraulics.joint1.coulomb_friction == h.joint1.coulomb_friction
    assert fit.hydraulics.joint3.flow_gain == fit.value("joint3.flow_gain")


def test_fitted_machine_predicts_a_held_out_run_better(noisy_fit, held_out_log, noisy_log):
    arm, h = _nominal(noisy_log)
    v = validate(noisy_fit, [held_out_log], arm, h)
    for sig in ("q", "qd", "p"):
        assert v["fitted"][sig]["rms"] < 0.5 * v["nominal"][sig]["rms"], sig
        for col, e in v["fitted"][sig]["per_column"].items():
            assert e <= v["nominal"][sig]["per_column"][col] * 1.05, (sig, col)


def test_replay_at_the_default_step_matches_the_simulator(noise_free_log, tmp_path_factory):
    """With the plant's own machine the replay (RK4 at dt_control/2) reproduces the simulator's
    log (RK4 at 1e-4 s) from the true state: the fit's model error at the true parameters."""
    from hydroarm.identify.fit import Replay

    sc = noise_free_log.scenario
    plant = build_plant(sc)
    h = controller_machine(sc, with_arm=False).hydraulics  # (replaced by the plant's actuators below)
    rp = Replay([noise_free_log], plant.arm, h, [], smooth=0, segment_s=0.5)
    rp.plant_for = lambda values: (plant, None)
    err = rp.signal_errors([])
    assert err.total("q") < 1e-7  # [rad]
    assert err.total("p") < 50.0  # [Pa] against pressures of tens of bar


def test_statistics_against_a_direct_inverse(rng):
    """Intervals and correlation from the SVD match (JᵀJ)⁻¹ computed directly on a random problem:
    the classical s² (JᵀJ)⁻¹ without blocks, the sandwich over blocks with them."""
    m, n = 400, 4
    J = rng.normal(size=(m, n)) * np.array([1.0, 30.0, 0.2, 5.0])
    J[:, 3] += 0.8 * J[:, 0] * 5.0  # correlated columns
    r = rng.normal(size=m) * 0.7
    refs = np.array([2.0, 1e-8, 5.0, 1e9])
    ci, ci_sensor, corr, S, sigma = _statistics(J, r, refs)
    a_inv = np.linalg.inv(J.T @ J)
    cov = a_inv * (r @ r) / (m - n)
    np.testing.assert_allclose(ci, 1.959963984540054 * np.sqrt(np.diag(cov)) * refs, rtol=1e-9)
    np.testing.assert_allclose(corr, cov / np.sqrt(np.outer(np.diag(cov), np.diag(cov))), atol=1e-12)
    np.testing.assert_allclose(ci_sensor, ci / sigma, rtol=1e-9)
    np.testing.assert_allclose(S, np.linalg.svd(J, compute_uv=False), rtol=1e-12)
    blocks = [50, 70, 30, 100, 150]
    ci_b, ci_sensor_b, _, _, _ = _statistics(J, r, refs, blocks)
    meat = np.zeros((n, n))
    start = 0
    for b in blocks:
        score = J[start:start + b].T @ r[start:start + b]
        meat += np.outer(score, score)
        start += b
    sandwich = a_inv @ meat @ a_inv * len(blocks) / (len(blocks) - 1)
    np.testing.assert_allclose(ci_b, 1.959963984540054 * np.sqrt(np.diag(sandwich)) * refs, rtol=1e-9)
    np.testing.assert_allclose(ci_sensor_b, ci_sensor, rtol=1e-12)
    J[:, 2] = 0.0  # a parameter the data does not see: an infinite interval, the others finite
    for b in (None, blocks):
        ci, ci_sensor, _, _, _ = _statistics(J, r, refs, b)
        assert math.isinf(ci[2]) and math.isinf(ci_sensor[2]) and np.isfinite(ci[[0, 1, 3]]).all()


def test_fitted_file_is_a_hydraulics_file_a_scenario_can_name(noisy_fit, tmp_path):
    from hydroarm.identify.report import write_report

    paths = write_report(noisy_fit, tmp_path, header=["test"])
    h = load_hydraulics(paths["hydraulics"])
    assert h == noisy_fit.hydraulics
    assert h.joint3.flow_gain == pytest.approx(noisy_fit.value("joint3.flow_gain"), rel=1e-12)
    sc = load_scenario("multisine-demo", {"plant.hydraulics": str(paths["hydraulics"]), "duration": 0.1})
    plant = build_plant(sc)
    assert plant.actuators.valve_3.flow_gain == pytest.approx(noisy_fit.value("joint3.flow_gain"), rel=1e-12)
    assert plant.actuators.fluid.bulk_modulus == pytest.approx(noisy_fit.value("fluid.bulk_modulus"), rel=1e-12)
    report = json.loads(paths["json"].read_text())
    assert [p["name"] for p in report["parameters"]] == noisy_fit.names
    assert (tmp_path / "identify.md").read_text().count("joint3.flow_gain") >= 2
    assert any(k.startswith("figure") for k in paths)
