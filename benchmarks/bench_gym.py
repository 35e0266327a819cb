"""Gymnasium environments' speed: env steps per second of wall time (one step = one control
period, 1 ms of arm time: 10 RK4 plant steps, the measurement, the reward).

- ``gym.track.steps_per_s``: one ``hydroarm/Track-v0`` (unwrapped ``step``);
- ``gym.track_vec8.steps_per_s``: the batch vector env of 8 (every plant in one compiled call);
- ``gym.track_vec8_parallel.steps_per_s``: the same with the plants spread over numba's threads;
- ``gym.track_sync8.steps_per_s``: ``gymnasium.vector.SyncVectorEnv`` of 8, for comparison;
- ``gym.track_vec8_dt5e-4.steps_per_s``: the batch env of 8 with RK4 at 5e-4 s (2 steps per
  period instead of 10; its accuracy is in docs/gym.md);
- ``gym.plant.period_us``: ``Plant.step`` of one control period alone (the floor per env step).

Each figure is the best of 3 runs of 600 steps (after a warm-up), random actions in ±0.3.
"""

from __future__ import annotations

import time

import numpy as np

STEPS = 600
REPEATS = 3


def _best_rate(step, actions, n_envs: int) -> float:
    best = 0.0
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for a in actions:
            step(a)
        best = max(best, len(actions) * n_envs / (time.perf_counter() - t0))
    return best


def run() -> dict:
    import gymnasium as gym

    import hydroarm.gym  # noqa: F401  (registers the environments)

    rng = np.random.default_rng(0)
    out = {}
    env = gym.make("hydroarm/Track-v0").unwrapped
    env.reset(seed=0)
    acts = rng.uniform(-0.3, 0.3, (STEPS, 3))
    for a in acts[:50]:
        env.step(a)
    out["gym.track.steps_per_s"] = _best_rate(env.step, acts, 1)

    acts8 = rng.uniform(-0.3, 0.3, (STEPS, 8, 3))
    for name, kwargs in (("track_vec8", {}), ("track_vec8_parallel", {"parallel": True}),
                         ("track_sync8", {"vectorization_mode": "sync"}),
                         ("track_vec8_dt5e-4", {"scenario_overrides": {"dt_plant": 5e-4}})):
        venv = gym.make_vec("hydroarm/Track-v0", num_envs=8, **kwargs)
        venv.reset(seed=0)
        for a in acts8[:50]:
            venv.step(a)
        out[f"gym.{name}.steps_per_s"] = _best_rate(venv.step, acts8, 8)
        venv.close()

    x = env.x.copy()
    u = np.array([0.3, -0.2, 0.1])
    t0 = time.perf_counter()
    for _ in range(STEPS):
        env.plant.step(x, u, env.dt_plant, env.substeps)
    out["gym.plant.period_us"] = (time.perf_counter() - t0) / STEPS * 1e6
    env.close()
    return out
