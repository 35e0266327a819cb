"""The controllers as policies: AFBSMC in Track-v0 is the simulator's AFBSMC run."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="hydroarm.gym needs the gym extra")

import hydroarm  # noqa: E402
import hydroarm.gym  # noqa: E402
from hydroarm.gym import ControllerPolicy, evaluate  # noqa: E402


def _rollout(env, policy, seed, options):
    obs, _ = env.reset(seed=seed, options=options)
    policy.reset()
    base = env.unwrapped
    q, u = [base.x[0:3].copy()], []
    while True:
        a = policy(obs)
        u.append(a * base.voltage_limit)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            return np.array(q), np.array(u), term
        q.append(base.x[0:3].copy())  # the simulator logs each sample before stepping


@pytest.mark.parametrize("overrides", [{}, {"plant.flow_gain_scale": 0.85, "plant.joint_friction": [3.0, 0.5, 1.0],
                                            "payload.times": [0.0, 0.2], "payload.masses": [2.0, 14.0]}])
def test_afbsmc_policy_reproduces_the_simulator(overrides):
    duration = 0.4
    sc = hydroarm.load_scenario("paper-sim-sine", overrides={"duration": duration, **overrides})
    res = hydroarm.simulate(sc, progress=False)
    env = gym.make("hydroarm/Track-v0", randomise=False, episode_s=duration, scenario_overrides=overrides)
    policy = ControllerPolicy(env, "afbsmc")
    # the simulator's sensor stream is seeded by the scenario's seed
    q, u, term = _rollout(env, policy, seed=123, options={"sensor_seed": sc.seed})
    assert not term and q.shape == res.q.shape
    # the same arithmetic in the same order: equal to rounding (u/15·15 is not always exact)
    np.testing.assert_allclose(q, res.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(u, res.u, rtol=0, atol=1e-9)
    m = res.metrics()
    q_d = env.unwrapped.reference[0][: len(q)]
    np.testing.assert_array_equal(q_d, res.q_d)
    np.testing.assert_allclose(np.sqrt(np.mean((q - q_d) ** 2, axis=0)), m["rmse_rad"], rtol=1e-10)
    env_m = hydroarm.gym.evaluate(env, ControllerPolicy(env, "afbsmc"), seeds=[123])[0]  # (its own RMSE)
    assert env_m["steps"] == len(q)
    # and the payload the plant carried is the scenario's schedule
    assert env.unwrapped.plant.arm.payload_kg == sc.payload.mass_at(duration) == res.payload_kg[-1]
    env.close()


def test_a_different_sensor_stream_gives_a_different_run():
    sc = hydroarm.load_scenario("paper-sim-sine", overrides={"duration": 0.1})
    res = hydroarm.simulate(sc, progress=False)
    env = gym.make("hydroarm/Track-v0", randomise=False, episode_s=0.1)
    q, _, _ = _rollout(env, ControllerPolicy(env), seed=0, options={"sensor_seed": sc.seed + 1})
    assert np.abs(q - res.q).max() > 1e-9
    env.close()


def test_evaluate_compares_policies_on_the_same_seeds():
    env = gym.make("hydroarm/Track-v0", episode_s=0.15)
    zero = evaluate(env, lambda obs: np.zeros(3), seeds=[1, 2])
    afb = evaluate(env, ControllerPolicy(env, "afbsmc"), seeds=[1, 2])
    again = evaluate(env, ControllerPolicy(env, "afbsmc"), seeds=[1, 2])
    assert [r["return"] for r in afb] == [r["return"] for r in again]
    assert all(r["steps"] == 150 for r in afb + zero)
    # AFBSMC moves toward the reference from the start, a closed valve does not
    assert all(a["rmse_deg"] < z["rmse_deg"] for a, z in zip(afb, zero, strict=True))
    env.close()


def test_rk4_at_5e4_s_stays_close_to_the_paper_step():
    """The speed option of docs/gym.md: RK4 at 5e-4 s (2 steps per period) against 1e-4 s."""
    runs = []
    for dt_plant in (1e-4, 5e-4):
        env = gym.make("hydroarm/Track-v0", randomise=False, episode_s=0.5, scenario_overrides={"dt_plant": dt_plant})
        assert env.unwrapped.substeps == round(1e-3 / dt_plant)
        q, _, term = _rollout(env, ControllerPolicy(env, "afbsmc"), seed=0, options={"sensor_seed": 1})
        assert not term
        runs.append(q)
        env.close()
    err = np.abs(runs[1] - runs[0]).max()
    assert 0.0 < err < 1e-5  # [rad]


def test_example_evaluates_afbsmc(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "examples" / "gym_baseline.py"
    proc = subprocess.run([sys.executable, str(script), "--episode-s", "0.05", "--seeds", "0"], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "afbsmc" in proc.stdout and "closed valve" in proc.stdout
    bad = subprocess.run([sys.executable, str(script), "--episode-s", "-1"], capture_output=True, text=True,
                         timeout=300, cwd=tmp_path)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_policy_reads_normalised_pressures():
    """With pressures in units of the supply pressure in the observation, the policy scales them
    back: the run is the one with pressures in Pa (to rounding of the scaling)."""
    runs = []
    for normalise in (False, True):
        env = gym.make("hydroarm/Track-v0", randomise=False, episode_s=0.1, obs_normalise=normalise)
        obs, _ = env.reset(seed=0)
        p = obs[env.unwrapped.obs_layout["p"]]
        assert (p.max() < 2.0) == normalise  # [1] of 100 bar, or Pa
        q, _, _ = _rollout(env, ControllerPolicy(env, "afbsmc"), seed=0, options={"sensor_seed": 3})
        runs.append(q)
        env.close()
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-9)
