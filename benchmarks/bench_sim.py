"""Simulator speed: the paper's 20 s sine scenario (RK4 at 1e-4 s, AFBSMC at 1 kHz, Pinocchio).

``sim.paper-sim-sine.wall_s`` is the wall time of ``simulate`` (best of 2 runs, after one short
warm-up run that loads numba's cache); ``sim.plant.step_us`` the cost of one RK4 plant step.
"""

from __future__ import annotations

import time

import numpy as np


def run() -> dict:
    from hydroarm.sim import build_plant, load_scenario, simulate

    sc = load_scenario("paper-sim-sine")
    simulate(load_scenario("paper-sim-sine", overrides={"duration": 0.1}), progress=False)  # warm-up
    walls = []
    for _ in range(2):
        t0 = time.perf_counter()
        simulate(sc, progress=False)
        walls.append(time.perf_counter() - t0)
    plant = build_plant(sc)
    x = plant.initial_state(sc.initial.q, sc.initial.qd)
    u = np.array([0.3, -0.2, 0.1])
    plant.step(x, u, 1e-4, 10)
    n = 20_000
    t0 = time.perf_counter()
    for _ in range(n // 10):
        plant.step(x, u, 1e-4, 10)
    step_us = (time.perf_counter() - t0) / n * 1e6
    return {"sim.paper-sim-sine.wall_s": min(walls), "sim.plant.step_us": step_us}
