"""Vector envs: the batch env (one compiled call for every plant) against Gymnasium's own."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="hydroarm.gym needs the gym extra")

import hydroarm.gym  # noqa: E402
from hydroarm.gym._batch import rk4_batch, rk4_batch_parallel  # noqa: E402
from hydroarm.gym.vector import BatchVectorEnv, ReachVectorEnv, TrackVectorEnv  # noqa: E402


def _run(venv, seed, actions):
    out = [venv.reset(seed=seed)[0]]
    rest = []
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        out.append(obs)
        rest.append((r, term, trunc, {k: np.copy(v) for k, v in info.items()}))
    return out, rest


@pytest.mark.parametrize("env_id", hydroarm.gym.ENV_IDS)
def test_batch_env_equals_sync_vector_env_through_autoresets(env_id, rng):
    n = 3
    kw = {"episode_s": 0.03}
    batch = gym.make_vec(env_id, num_envs=n, **kw)
    assert isinstance(batch, TrackVectorEnv if "Track" in env_id else ReachVectorEnv)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", **kw)
    actions = rng.uniform(-0.8, 0.8, (70, n, 3))  # two episodes and a bit: two autoresets
    ob, rb = _run(batch, 5, actions)
    os_, rs = _run(sync, 5, actions)
    for k, (a, b) in enumerate(zip(ob, os_, strict=True)):
        np.testing.assert_array_equal(a, b, err_msg=f"obs at step {k}")
    for k, ((r1, t1, u1, i1), (r2, t2, u2, i2)) in enumerate(zip(rb, rs, strict=True)):
        np.testing.assert_array_equal(r1, r2, err_msg=f"reward at step {k}")
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(u1, u2)
        assert set(i1) == set(i2), k
        for key in i2:
            np.testing.assert_array_equal(i1[key], i2[key], err_msg=f"info[{key!r}] at step {k}")
    assert sum(u.sum() for _, _, u, _ in rb) == 2 * n
    batch.close()
    sync.close()


def test_batch_env_carries_payload_changes_into_the_kernel():
    """Envs whose payload changes mid-episode (different times per env) stay equal to each
    env stepped alone by Plant.step."""
    n = 4
    batch = BatchVectorEnv(n, episode_s=0.04, randomise__payload_changes=3)
    alone = [hydroarm.gym.TrackEnv(episode_s=0.04, randomise__payload_changes=3) for _ in range(n)]
    obs, _ = batch.reset(seed=[10, 11, 12, 13])
    for i, env in enumerate(alone):
        o, _ = env.reset(seed=10 + i)
        np.testing.assert_array_equal(o, obs[i])
    changes = 0
    a = np.full((n, 3), 0.2)
    for _ in range(39):
        obs, r, *_ = batch.step(a)
        for i, env in enumerate(alone):
            o, ri, *_ = env.step(a[i])
            changes += env.payload_changed
            np.testing.assert_array_equal(o, obs[i])
            assert ri == r[i]
    assert changes >= 4  # the draw puts some changes inside these 39 steps
    batch.close()


def test_batch_kernels_equal_plant_step(rng):
    env = hydroarm.gym.TrackEnv(episode_s=0.01)  # randomised: every plant differs
    n = 5
    X = np.zeros((n, env.x.size))
    U = rng.uniform(-10, 10, (n, 3))
    active = np.array([True, False, True, True, True])
    PRM, FRIC, BODY, expected = [], [], [], []
    for s in range(n):
        env.reset(seed=s)
        p = env.plant
        X[s] = env.x
        X[s, 3:6] += rng.uniform(-0.5, 0.5, 3)
        PRM.append(p.prm.copy())
        FRIC.append(p.fric.copy())
        BODY.append(p.body.copy())
        x = X[s].copy()
        if active[s]:
            p.step(x, U[s], env.dt_plant, env.substeps)
        expected.append(x)
    PRM, FRIC, BODY, expected = map(np.array, (PRM, FRIC, BODY, expected))
    assert len({b.tobytes() for b in BODY}) == n  # different payloads
    for kernel in (rk4_batch, rk4_batch_parallel):
        Y = X.copy()
        kernel(Y, U, env.dt_plant, env.substeps, PRM, FRIC, False, BODY, active)
        np.testing.assert_array_equal(Y, expected)
        assert np.array_equal(Y[1], X[1]) and not np.array_equal(Y[0], X[0])


def test_async_vector_env_runs_the_same_episodes():
    kw = {"episode_s": 0.02}
    asyn = gym.make_vec("hydroarm/Track-v0", num_envs=2, vectorization_mode="async", **kw)
    sync = gym.make_vec("hydroarm/Track-v0", num_envs=2, vectorization_mode="sync", **kw)
    try:
        oa, _ = asyn.reset(seed=9)
        os_, _ = sync.reset(seed=9)
        np.testing.assert_array_equal(oa, os_)
        a = np.array([[0.3, -0.2, 0.1], [-0.5, 0.4, 0.0]])
        for _ in range(10):
            ra = asyn.step(a)
            rs = sync.step(a)
            np.testing.assert_array_equal(ra[0], rs[0])
            np.testing.assert_array_equal(ra[1], rs[1])
    finally:
        asyn.close()
        sync.close()
