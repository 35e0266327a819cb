"""The environments: Gymnasium's checker, seeding, randomisation, reward terms, termination."""

from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="hydroarm.gym needs the gym extra")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import hydroarm.gym  # noqa: E402  (registers the environments)
from hydroarm.errors import ScenarioError  # noqa: E402
from hydroarm.sim.scenario import load_scenario  # noqa: E402
from hydroarm.sim.sensors import SensorModel  # noqa: E402


@pytest.fixture(scope="module")
def envs():
    made = {eid: gym.make(eid, episode_s=0.1) for eid in hydroarm.gym.ENV_IDS}
    yield made
    for env in made.values():
        env.close()


@pytest.mark.parametrize("env_id", hydroarm.gym.ENV_IDS)
def test_check_env_passes(envs, env_id):
    import warnings

    # the render modes are checked by their own tests (human opens a MeshCat server)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(envs[env_id].unwrapped, skip_render_check=True)
    assert not [str(w.message) for w in caught]


def _episode(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), dict(env.unwrapped.episode_params)


@pytest.mark.parametrize("env_id", hydroarm.gym.ENV_IDS)
def test_same_seed_same_episode(envs, env_id, rng):
    env = envs[env_id]
    actions = rng.uniform(-0.4, 0.4, (60, 3))
    o1, r1, p1 = _episode(env, 7, actions)
    o2, r2, p2 = _episode(env, 8, actions)  # in between: another seed
    o3, r3, p3 = _episode(env, 7, actions)
    assert np.array_equal(o1, o3) and np.array_equal(r1, r3)
    assert p1["sensor_seed"] == p3["sensor_seed"] and np.array_equal(p1["flow_gain_scale"], p3["flow_gain_scale"])
    assert not np.array_equal(o1, o2)
    assert p1["sensor_seed"] != p2["sensor_seed"]
    # a second env instance gives the same episode for the same seed
    other = gym.make(env_id, episode_s=0.1)
    o4, r4, _ = _episode(other, 7, actions)
    other.close()
    assert np.array_equal(o1, o4) and np.array_equal(r1, r4)


def test_randomisation_reaches_the_plant(envs):
    env = envs["hydroarm/Track-v0"].unwrapped
    env.reset(seed=3)
    p = env.episode_params
    nominal = env._acts0
    acts = env.plant.actuators
    for i, (v0, v) in enumerate(zip(nominal.valves, acts.valves, strict=True)):
        assert v.flow_gain == pytest.approx(v0.flow_gain * p["flow_gain_scale"][i], rel=1e-15)
    assert len(set(np.round(p["flow_gain_scale"], 12))) == 3  # drawn per joint
    assert acts.fluid.bulk_modulus == pytest.approx(nominal.fluid.bulk_modulus * p["bulk_modulus_scale"], rel=1e-15)
    np.testing.assert_allclose(env.plant.fric[0:3], env._fric0 + p["joint_friction"], rtol=0, atol=0)
    r = env.config.randomise
    assert r.flow_gain_scale[0] <= p["flow_gain_scale"].min() <= p["flow_gain_scale"].max() <= r.flow_gain_scale[1]
    sc = env.scenario.sensors
    assert env.sensors.pressure_noise_Pa == pytest.approx(sc.pressure_noise_Pa * p["sensor_noise_scale"])
    assert env.plant.arm.payload_kg == pytest.approx(p["payload_masses"][0])
    # options override a field for one episode
    env.reset(seed=3, options={"randomise": {"flow_gain_scale": [1.3, 1.3]}})
    assert env.plant.actuators.valve_2.flow_gain == pytest.approx(nominal.valve_2.flow_gain * 1.3, rel=1e-15)
    env.reset(seed=3)
    assert env.plant.actuators.valve_2.flow_gain == pytest.approx(nominal.valve_2.flow_gain * p["flow_gain_scale"][1])


def test_payload_schedule_is_applied_on_the_control_grid():
    env = gym.make("hydroarm/Track-v0", episode_s=0.05).unwrapped
    schedule = {"times": [0.0, 0.012, 0.031], "masses": [3.0, 17.5, 0.5]}
    env.reset(seed=1, options={"payload_schedule": schedule})
    seen = [env.plant.arm.payload_kg]
    for _ in range(40):
        _, _, _, _, info = env.step(np.zeros(3))
        seen.append(info["payload_kg"])
        assert env.plant.arm.payload_kg == info["payload_kg"]
    expected = [3.0 if k < 12 else 17.5 if k < 31 else 0.5 for k in range(41)]
    assert seen == expected
    # a random schedule: changes at distinct grid times inside the episode, masses in range
    env.reset(seed=5)
    p = env.episode_params
    assert len(p["payload_times"]) == 1 + env.config.randomise.payload_changes
    ticks = np.array(p["payload_times"]) / env.dt
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-9)
    assert np.all(np.diff(ticks) > 0) and ticks[-1] < env.n_steps
    lo, hi = env.config.randomise.payload_kg
    assert all(lo <= m <= hi for m in p["payload_masses"])
    env.close()


def test_observation_is_the_sensor_model_measurement(rng):
    """The observation's q, q̇, p are SensorModel.measure of the true state, same stream; the
    reference part is the episode's reference, the last part the previous command."""
    for sensors in ({}, {"sensors.encoder_ppr": 5000, "sensors.velocity": "filtered-difference"}):
        env = gym.make("hydroarm/Track-v0", randomise=False, episode_s=0.05,
                       scenario_overrides=sensors).unwrapped
        obs, _ = env.reset(seed=2, options={"sensor_seed": 99})
        sc = load_scenario("paper-sim-sine", overrides={"duration": 0.05, **sensors})
        model = SensorModel.from_scenario(sc, seed=99)
        L = env.obs_layout
        a_prev = np.zeros(3)
        for k in range(30):
            q_m, v_m, p_m = model.measure(env.t, env.x)
            assert np.array_equal(obs[L["q"]], q_m) and np.array_equal(obs[L["qd"]], v_m)
            assert np.array_equal(obs[L["p"]], p_m)
            assert np.array_equal(obs[L["q_d"]], env.reference[0][k])
            assert np.array_equal(obs[L["qdd_d"]], env.reference[2][k])
            assert np.array_equal(obs[L["previous_action"]], a_prev)
            a = rng.uniform(-1.5, 1.5, 3)
            obs, *_ = env.step(a)
            a_prev = np.clip(a, -1, 1)
        env.close()


def test_reward_terms_against_their_definitions(rng):
    weights = {"reward__tracking": 0.7, "reward__valve_travel": 0.3, "reward__effort": 0.2,
               "reward__saturation": 1.9, "reward__divergence": 5.0}
    env = gym.make("hydroarm/Track-v0", episode_s=0.05, tracking_scale_deg=2.0, **weights).unwrapped
    env.reset(seed=4)
    prev = np.zeros(3)
    for _ in range(25):
        a = rng.uniform(-1.6, 1.6, 3)
        _, r, _, _, info = env.step(a)
        ac = np.clip(a, -1, 1)
        e = np.degrees(env.x[0:3] - env.reference[0][env._k]) / 2.0
        terms = {"tracking": e @ e, "valve_travel": (ac - prev) @ (ac - prev), "effort": ac @ ac,
                 "saturation": np.mean(np.abs(a) >= 1.0), "divergence": 0.0}
        for name, v in terms.items():
            assert info[f"reward_{name}"] == pytest.approx(v, rel=1e-12, abs=1e-15), name
        assert r == pytest.approx(-sum(float(weights[f"reward__{n}"]) * v for n, v in terms.items()), rel=1e-12)
        prev = ac
    env.close()


def test_reach_target_and_distance_term():
    env = gym.make("hydroarm/Reach-v0", episode_s=1.2).unwrapped  # longer than the 1 s move
    obs, _ = env.reset(seed=11)
    L = env.obs_layout
    target = obs[L["target"]]
    # the target is the end effector at the last point of the episode's joint reference
    np.testing.assert_allclose(env.arm.ee_position(env.reference[0][-1]), target, atol=1e-12)
    lo, hi = np.radians(env.config.reach.target_low_deg), np.radians(env.config.reach.target_high_deg)
    assert np.all(env.reference[0][-1] >= lo - 1e-12) and np.all(env.reference[0][-1] <= hi + 1e-12)
    _, _, _, _, info = env.step(np.zeros(3))
    d = np.linalg.norm(env.arm.ee_position(env.x[0:3]) - target)
    assert info["reward_tracking"] == pytest.approx((d / env.config.reach.distance_scale_m) ** 2, rel=1e-12)
    # an explicit target
    p = np.array([0.45, 0.2, 0.6])
    obs, _ = env.reset(seed=11, options={"target": p})
    np.testing.assert_allclose(obs[L["target"]], p, atol=1e-9)
    env.close()


def test_truncation_on_time_and_termination_at_a_joint_limit():
    env = gym.make("hydroarm/Track-v0", episode_s=0.02, randomise=False).unwrapped
    env.reset(seed=0)
    flags = [env.step(np.zeros(3))[2:4] for _ in range(20)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    # full valve on joint 1 drives it into its end stop at +120° (from 109°: about 40 steps)
    env = gym.make("hydroarm/Track-v0", episode_s=3.0, randomise=False,
                   scenario_overrides={"initial.q": [1.9, 0.6, 0.8]}).unwrapped
    env.reset(seed=0)
    for k in range(500):  # noqa: B007  (k is checked after the loop)
        _, r, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0]))
        if term:
            break
    assert term and info["joint_limit"] and not info["diverged"] and not trunc
    assert env.x[0] > env.arm.upper_limits[0]
    assert info["reward_divergence"] == 1.0
    assert k < 499
    # a state past the simulator's velocity bound: diverged, the observation is zeros
    env.reset(seed=0)
    env.x[4] = 25.0  # [rad/s], bound 20
    obs, r, term, trunc, info = env.step(np.zeros(3))
    assert term and info["diverged"] and not info["joint_limit"] and not np.any(obs)
    assert r == pytest.approx(-env.config.reward.divergence - info["reward_tracking"] * env.config.reward.tracking)


def test_config_errors_name_the_field():
    with pytest.raises(ScenarioError, match=r"randomise.payload_kg"):
        gym.make("hydroarm/Track-v0", randomise__payload_kg=[5.0, 1.0])
    with pytest.raises(ScenarioError, match=r"reward.tracking: must be >= 0"):
        gym.make("hydroarm/Track-v0", reward__tracking=-1.0)
    with pytest.raises(ScenarioError, match=r"dtype"):
        gym.make("hydroarm/Track-v0", dtype="float16")
    with pytest.raises(ScenarioError, match="unknown key 'colour'"):
        gym.make("hydroarm/Track-v0", episode_s=0.01).reset(seed=0, options={"colour": 1})


def test_float32_and_normalised_pressures():
    env = gym.make("hydroarm/Track-v0", episode_s=0.01, dtype="float32", obs_normalise=True).unwrapped
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.action_space.dtype == np.float32
    p = obs[env.obs_layout["p"]]
    np.testing.assert_allclose(p, env.x[6:12] / env.supply_pressure, atol=1e-2)  # noise: 2e4 Pa of 1e7
    assert env.observation_space.contains(obs)
    assert math.isclose(env.supply_pressure, 100e5)
    env.close()


def test_config_from_toml_and_back(tmp_path):
    from hydroarm.gym import EnvConfig, make_config

    p = tmp_path / "env.toml"
    p.write_text('task = "reach"\nepisode_s = 0.5\n[reward]\nvalve_travel = 0.25\n[randomise]\n'
                 'payload_kg = [2.0, 3.0]\n[scenario_overrides]\n"plant.supply_bar" = 120.0\n')
    c = make_config(str(p))
    assert isinstance(c, EnvConfig) and c.task == "reach" and c.episode_s == 0.5
    assert c.reward.valve_travel == 0.25 and c.reward.tracking == 1.0  # the rest: defaults
    assert c.randomise.payload_kg == (2.0, 3.0) and c.randomise.payload_changes == 0  # Reach's default
    assert make_config(c) == c
    env = gym.make("hydroarm/Reach-v0", config=str(p)).unwrapped
    assert env.supply_pressure == pytest.approx(120e5)
    env.reset(seed=0)
    assert 2.0 <= env.plant.arm.payload_kg <= 3.0
    env.close()
    with pytest.raises(ScenarioError, match="does not exist"):
        make_config(str(tmp_path / "missing.toml"))
