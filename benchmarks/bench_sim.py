"""Simulator speed: the paper's 20 s sine scenario (RK4 at 1e-4 s, AFBSMC at 1 kHz, Pinocchio).

``sim.paper-sim-sine.wall_s`` is the wall time of ``simulate`` (best of 2 runs, after one short
warm-up run that loads numba's cache); ``sim.plant.step_us`` the cost of one RK4 plant step.
``sim.paper-sim-sine-adaptive.wall_s`` is the same run with the study default error-controlled
integrator (hydroarm.sim.plant.DEFAULT_STUDY_INTEGRATOR) at its default tolerances (best of 5:
a run takes half a second, and this VM's speed changes by up to 1.7x within seconds), and
``sim.plant.rhs_evals_per_s_sim.<integrator>`` the right-hand-side evaluations per simulated
second of each integrator on that run (from the run's meta.json integration figures).

``sim.loop_over_plant_ratio`` is the closed loop's cost over the plant's alone: ``simulate`` of
the 20 s sine case (AFBSMC; sensors, controller, log, everything a run returns) over the same
plant stepped open loop for the same 200,000 RK4 steps (``plant.step`` once per control period,
a constant command). Both are CPU time of this process (``time.process_time``, best of 2), which
a shared machine's other load disturbs less than wall time. ``sim.<controller>.loop_over_plant_ratio``
is the same for the other built-in controllers. ``simulate`` runs the built-in controllers in
its compiled loop (hydroarm.sim._loop: many periods per numba call), so what the ratio measures
beyond the plant is that loop's sensor, M, C, G and control law per period and the post-run
passes, not per-sample Python.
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


def _open_loop_cpu_s(sc) -> float:
    from hydroarm.sim import build_plant

    plant = build_plant(sc)
    x = plant.initial_state(sc.initial.q, sc.initial.qd)
    u = np.array([0.3, -0.2, 0.1])
    plant.step(x, u, sc.dt_plant, sc.substeps)
    x = plant.initial_state(sc.initial.q, sc.initial.qd)
    t0 = time.process_time()
    for _ in range(sc.n_control):
        plant.step(x, u, sc.dt_plant, sc.substeps)
    return time.process_time() - t0


def loop_over_plant_ratio(controller: str, repeats: int = 2) -> float:
    """CPU time of the 20 s sine case with ``controller`` over the open-loop plant (module docstring)."""
    from hydroarm.sim import load_scenario, simulate

    sc = load_scenario("paper-sim-sine", overrides={"controller.name": controller})
    simulate(load_scenario("paper-sim-sine", overrides={"duration": 0.1, "controller.name": controller}),
             progress=False)
    closed, plant = [], []
    for _ in range(repeats):  # alternately, so a change of the machine's load hits both
        t0 = time.process_time()
        simulate(sc, progress=False)
        closed.append(time.process_time() - t0)
        plant.append(_open_loop_cpu_s(sc))
    return min(closed) / min(plant)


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
        wall, res = _best_of(sca, 5 if method == DEFAULT_STUDY_INTEGRATOR else 1)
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
    out["sim.loop_over_plant_ratio"] = loop_over_plant_ratio("afbsmc")
    for name in ("fbsmc", "bsmc", "pid"):
        out[f"sim.{name}.loop_over_plant_ratio"] = loop_over_plant_ratio(name)
    return out
