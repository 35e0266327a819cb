"""Simulator speed: the paper's 20 s sine scenario (RK4 at 1e-4 s, AFBSMC at 1 kHz, Pinocchio).

``sim.paper-sim-sine.wall_s`` is the wall time of ``simulate`` (best of 2 runs, after one short
warm-up run that loads numba's cache); ``sim.plant.step_us`` the cost of one RK4 plant step.
``sim.paper-sim-sine-adaptive.wall_s`` is the same run with the study default error-controlled
integrator (hydroarm.sim.plant.DEFAULT_STUDY_INTEGRATOR) at its default tolerances, and
``sim.plant.rhs_evals_per_s_sim.<integrator>`` the right-hand-side evaluations per simulated
second of each integrator on that run (from the run's meta.json integration figures).
"""

from __future__ import annotations

import time

import numpy as np


def _best_of(sc, n=2):
    from hydroarm.sim import simulate

    walls, res = [], None
    for _ in range(n):
        t0 = time.perf_counter()
        res = simulate(sc, progress=False)
        walls.append(time.perf_counter() - t0)
    return min(walls), res


def run() -> dict:
    from hydroarm.sim import build_plant, load_scenario, simulate
    from hydroarm.sim.plant import DEFAULT_STUDY_INTEGRATOR

    sc = load_scenario("paper-sim-sine")
    out = {}
    for method in ("rk4", "dopri5", DEFAULT_STUDY_INTEGRATOR):  # warm-up: loads numba's cache
        simulate(load_scenario("paper-sim-sine", overrides={"duration": 0.1, "integrator.method": method}),
                 progress=False)
    wall, res = _best_of(sc)
    out["sim.paper-sim-sine.wall_s"] = wall
    out["sim.plant.rhs_evals_per_s_sim.rk4"] = res.meta["integration"]["rhs_evals"] / sc.duration
    for method in ("dopri5", DEFAULT_STUDY_INTEGRATOR):
        sca = load_scenario("paper-sim-sine", overrides={"integrator.method": method})
        wall, res = _best_of(sca, 2 if method == DEFAULT_STUDY_INTEGRATOR else 1)
        if method == DEFAULT_STUDY_INTEGRATOR:
            out["sim.paper-sim-sine-adaptive.wall_s"] = wall
        out[f"sim.plant.rhs_evals_per_s_sim.{method}"] = res.meta["integration"]["rhs_evals"] / sc.duration
    plant = build_plant(sc)
    x = plant.initial_state(sc.initial.q, sc.initial.qd)
    u = np.array([0.3, -0.2, 0.1])
    plant.step(x, u, 1e-4, 10)
    n = 20_000
    t0 = time.perf_counter()
    for _ in range(n // 10):
        plant.step(x, u, 1e-4, 10)
    out["sim.plant.step_us"] = (time.perf_counter() - t0) / n * 1e6
    return out
