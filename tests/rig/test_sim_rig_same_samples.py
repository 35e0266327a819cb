"""The simulator and the rig loop share one closed-loop step: ``simulate()`` and ``run_loop()`` on a
SimRig with the scenario's sensors give the same samples, column for column of the one schema.

Catches any drift between the two loops: a sensor model that differs (e.g. quantising encoders
another way, or estimating velocity from another first sample), a command applied one period
apart, a payload change a sample off, the controller built differently, or a log column that
one loop fills and the other does not.
"""

import numpy as np
import pytest

from hydroarm.arm import load_arm
from hydroarm.rig import SimRig, reference_table, run_loop
from hydroarm.rig.config import SimSection
from hydroarm.rig.safety import SafetyLimits
from hydroarm.sim import SERIES, build_controller, load_result, load_scenario, simulate
from hydroarm.sim.result import LOOP_SERIES
from hydroarm.sim.simulate import resolve_urdf
from hydroarm.sim.step import LOG_COLUMNS, SIM_COLUMNS

from ..sim.helpers import JointPD

# limits the monitor never reaches in these runs, so it passes the controller's command unchanged
LOOSE = SafetyLimits(lower=np.full(3, -10.0), upper=np.full(3, 10.0), velocity=np.full(3, 100.0),
                     pressure_max=1e9, tracking_error=np.full(3, 10.0), voltage_limit=1e3, slew_limit=1e9)

CASES = {
    # encoders zeroed at 0, velocity estimated by the filtered difference, no payload
    "exp-encoders": ("paper-exp-sine-noload", {"duration": 0.6, "seed": 3}),
    # measured velocity with noise, a payload step at 0.3 s, AFBSMC's observer
    "sim-payload": ("paper-sim-sine", {"duration": 0.6, "seed": 11, "payload.times": [0.0, 0.3],
                                       "payload.masses": [0.0, 20.0], "sensors.pressure_noise_Pa": 5e4}),
}


def _pair(case, controller, tmp_path):
    name, ov = CASES[case]
    sc = load_scenario(name, ov)
    ctrl_sim = build_controller(sc, controller) if isinstance(controller, str) else controller(sc.dt_control)
    # the controller's law as run_loop runs it: a built-in's compiled (the simulator's compiled loop,
    # run_loop's compiled control step), a user's through ControlStep (both loops in Python)
    sim = simulate(sc, progress=False, controller=ctrl_sim)
    ctrl_rig = build_controller(sc, controller) if isinstance(controller, str) else controller(sc.dt_control)
    rig = SimRig(sc, sim=SimSection(sensors="scenario", latency_samples=0))
    arm = load_arm(resolve_urdf(sc.arm.urdf))
    ref = reference_table(sc.reference, 1.0 / sc.dt_control, sc.duration, arm, sc.initial.q)
    rep = run_loop(rig, ctrl_rig, ref, rate_hz=1.0 / sc.dt_control, samples=sc.n_control, limits=LOOSE,
                   log_dir=tmp_path / "rig", scenario=sc, arm=arm, warmup=5)
    assert rep.status == "completed", rep.reason
    assert rep.safety["slew_limited_samples"] == 0 and rep.safety["clamped_samples"] == 0
    return sim, load_result(tmp_path / "rig")


@pytest.mark.parametrize("case,controller", [("exp-encoders", "fbsmc"), ("sim-payload", "afbsmc"),
                                             ("sim-payload", JointPD)])
def test_simulate_and_run_loop_on_simrig_give_the_same_samples(case, controller, tmp_path):
    sim, log = _pair(case, controller, tmp_path)
    assert len(sim) == len(log) == CASES[case][1]["duration"] * 1000
    for name in SERIES:
        assert np.array_equal(sim.series[name], log.series[name]), name
    assert np.array_equal(log.u_controller, log.u)
    assert np.abs(sim.u).max() > 0.5  # the controller worked: the comparison is not of zeros
    if case == "sim-payload":
        assert np.abs(np.diff(sim.payload_kg)).max() == 20.0 and np.abs(sim.tau_load).max() > 1.0


def test_the_two_logs_share_one_schema():
    """Both row layouts come from SERIES; the rig adds only its loop columns."""
    assert set(SIM_COLUMNS) == set(SERIES)
    assert set(LOG_COLUMNS) == set(SERIES) | set(LOOP_SERIES)
    for name, (width, _, _) in {**SERIES, **LOOP_SERIES}.items():
        assert LOG_COLUMNS[name] == width
    assert list(LOG_COLUMNS)[:len(SIM_COLUMNS)] == list(SIM_COLUMNS)
