"""Gymnasium environments' speed: env steps per second of wall time (one step = one control
period, 1 ms of arm time: 10 RK4 plant steps, the measurement, the reward).

- ``gym.track.steps_per_s``: one ``hydroarm/Track-v0`` (unwrapped ``step``);
- ``gym.track_vec8.steps_per_s``: the batch vector env of 8 (every plant in one compiled call);
- ``gym.track_vec8_parallel.steps_per_s``: the same with the plants spread over numba's threads;
- ``gym.track_sync8.steps_per_s``: ``gymnasium.vector.SyncVectorEnv`` of 8, for comparison;
- ``gym.track_vec8_dt5e-4.steps_per_s``: the batch env of 8 with RK4 at 5e-4 s (2 steps per
  period instead of 10; its accuracy is in docs/gym.md);
- ``gym.track_vec8.overhead_us``: the batch env of 8's own work per step (clip and scale, sensor
  noise, observation, reward, infos), measured with zero RK4 steps per period;
- ``gym.plant.period_us``: ``Plant.step`` of one control period alone (the floor per env step).

The configurations run in turn, 4 rounds of 400 steps each (random actions in ±0.3, after a
warm-up), and each figure is its best round: on a shared machine the load changes between
rounds, and taking turns exposes every configuration to the same changes.
"""

from __future__ import annotations

import time

import numpy as np

STEPS = 400
ROUNDS = 4


def run() -> dict:
    import gymnasium as gym

    import hydroarm.gym  # noqa: F401  (registers the environments)

    rng = np.random.default_rng(0)
    single = gym.make("hydroarm/Track-v0").unwrapped
    cases = {"track": (single, 1)}
    # the threaded one last in each round: its idle threads spin for a moment after each call
    for name, kwargs in (("track_vec8", {}), ("track_sync8", {"vectorization_mode": "sync"}),
                         ("track_vec8_dt5e-4", {"scenario_overrides": {"dt_plant": 5e-4}}),
                         ("track_vec8_parallel", {"parallel": True})):
        cases[name] = (gym.make_vec("hydroarm/Track-v0", num_envs=8, **kwargs), 8)
    actions = {n: rng.uniform(-0.3, 0.3, (STEPS, 3) if m == 1 else (STEPS, m, 3)) for n, (_, m) in cases.items()}
    for name, (env, _) in cases.items():
        env.reset(seed=0)
        for a in actions[name][:50]:
            env.step(a)
    best = dict.fromkeys(cases, 0.0)
    for _ in range(ROUNDS):
        for name, (env, m) in cases.items():
            step = env.step
            t0 = time.perf_counter()
            for a in actions[name]:
                step(a)
            best[name] = max(best[name], STEPS * m / (time.perf_counter() - t0))
    out = {f"gym.{name}.steps_per_s": rate for name, rate in best.items()}

    vec = cases["track_vec8"][0]
    vec._sub = 0  # the plants stand still: what is left is the env's own work
    overhead = np.inf
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        for a in actions["track_vec8"]:
            vec.step(a)
        overhead = min(overhead, (time.perf_counter() - t0) / STEPS * 1e6)
    out["gym.track_vec8.overhead_us"] = overhead

    x = single.x.copy()
    u = np.array([0.3, -0.2, 0.1])
    period = np.inf
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        for _ in range(STEPS):
            single.plant.step(x, u, single.dt_plant, single.substeps)
        period = min(period, (time.perf_counter() - t0) / STEPS * 1e6)
    out["gym.plant.period_us"] = period
    for env, _ in cases.values():
        env.close()
    return out
