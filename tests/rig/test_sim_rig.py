"""SimRig: the simulator behind the rig interface, and Must-show 1 — the loop against SimRig tracks
the paper's experiment sine with the experiment gains about as well as the simulator does."""

import numpy as np
import pytest

from hydroarm.rig import SimRig, build_rig_controller, reference_table, run_loop
from hydroarm.rig.config import SimSection
from hydroarm.sim import load_result, load_scenario, simulate

from .helpers import EXP, ConstantCommand


@pytest.fixture(scope="module")
def exp5():
    return load_scenario(EXP, {"duration": 5.0})


def _rmse_deg(e, skip):
    return np.degrees(np.sqrt(np.mean(e[skip:] ** 2, axis=0)))


@pytest.mark.parametrize("controller", ["fbsmc", "afbsmc"])
def test_loop_on_simrig_tracks_like_the_simulator(exp5, controller, tmp_path):
    # the simulator: same scenario, a controller object of the same type
    sim = simulate(exp5, progress=False, controller=build_rig_controller(exp5, controller, 1000.0))
    sim_rmse = _rmse_deg(sim.q - sim.q_d, 1000)
    # the loop on SimRig: encoders, ADC, velocity estimate, one sample of command latency
    rig = SimRig(exp5)
    ctrl = build_rig_controller(exp5, controller, 1000.0)
    with rig:
        ref = reference_table(exp5.reference, 1000.0, 5.0, rig.bench.plant.arm, exp5.initial.q)
        rep = run_loop(rig, ctrl, ref, duration=5.0, log_dir=tmp_path / "log", scenario=exp5)
    assert rep.status == "completed", rep.reason
    log = load_result(tmp_path / "log")
    assert log.status == "completed" and len(log) == 5000
    rig_rmse = _rmse_deg(log.q - log.q_d, 1000)  # true angles (SimRig knows them), after the first second
    print(f"{controller}: simulator RMSE {sim_rmse} [deg], loop on SimRig {rig_rmse} [deg]")
    assert np.all(rig_rmse < 1.0), rig_rmse
    assert np.all(rig_rmse < 1.5 * sim_rmse + 0.05), (rig_rmse, sim_rmse)  # comparable
    assert np.abs(log.u).max() <= 15.0 and rep.safe


def test_measurements_are_quantised_truth_and_latency_is_one_sample(exp5):
    rig = SimRig(exp5, sim=SimSection(latency_samples=1, pressure_noise_bar=0.0))
    with rig:
        m = rig.read()
        q_true, _ = rig.truth()
        res = rig.bench.encoders.resolution_rad
        assert np.all(np.abs(m.q - q_true) <= res + 1e-12) and not m.qd_measured
        assert np.all(np.abs(m.p - rig.bench.x[6:12]) <= rig.bench.adc.lsb_Pa)
        rig.write([1.0, 2.0, 3.0])  # written in period 0 ...
        assert np.array_equal(rig.applied, [0.0, 0.0, 0.0])
        rig.read()
        rig.write([4.0, 5.0, 6.0])
        assert np.array_equal(rig.applied, [1.0, 2.0, 3.0])  # ... applied in period 1
        assert rig.bench.k == 2 and rig.read().t == pytest.approx(2e-3)
        assert rig.fresh and (rig.read() is not None and not rig.fresh)  # a second read: same sample
        rig.safe_stop()
        assert [u.tolist() for u in rig.pending_commands] == [[0.0, 0.0, 0.0]] and rig.safe


def test_close_leaves_the_safe_command(exp5):
    rig = SimRig(exp5)
    with pytest.raises(RuntimeError):
        with rig:
            rig.read()
            rig.write([3.0, 3.0, 3.0])
            raise RuntimeError("boom")
    assert rig.safe and not rig.is_open


def test_open_loop_constant_command_moves_the_joint_as_signed(exp5):
    # sign check of the bring-up checklist on the simulated bench: +u opens joints 1, 2 and closes 3
    rig = SimRig(exp5)
    with rig:
        q0 = rig.read().q.copy()
        rep = run_loop(rig, ConstantCommand(1e-3, [0.3, 0.3, 0.3]), (np.tile(q0, (100, 1)), np.zeros((100, 3)),
                       np.zeros((100, 3))), samples=100)
        dq = rig.read().q - q0
    assert rep.completed
    assert dq[0] > 0 and dq[1] > 0 and dq[2] < 0, dq
