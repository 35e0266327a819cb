"""Cost of the live MeshCat view to a simulation (target: slowdown ≤ 10 %), and its pacing.

The paper's 20 s sine scenario (RK4 at 1e-4 s, AFBSMC at 1 kHz) is run with a live view in
``--fast`` mode (``realtime=False``: ``LiveView.update`` at every control step, ≤ 60 frames per
second of wall time drawn by the MeshCat server process) and without, interleaved, best of each
(other load on the machine only ever adds time).

- ``viz.overhead_pct``: wall-clock slowdown of the run with the view, in percent;
- ``viz.cpu_overhead_pct``: the same from this process's CPU time (the server, which draws, is
  another process and not counted);
- ``viz.frames_per_s``: frames drawn per second of wall time (bound: 60);
- ``viz.update_between_frames_us``: one ``LiveView.update`` when no frame is due (mean of 20,000
  calls 1 [us] of simulated time apart; tests/viz/test_live.py's wall-clock test bounds it by 20 [us]);
- ``viz.realtime_pacing_error_pct``: ``realtime=True``, 0.5 [s] simulated at 1 [kHz] with no work
  per step: how far the wall time is from 0.5 [s], in percent of it (the test allows −2 % … +30 %).
"""

from __future__ import annotations

import time

import numpy as np

_PAIRS = 2


def _timed_run(sc, view):
    from hydroarm.sim import simulate

    wall, cpu = time.perf_counter(), time.process_time()
    simulate(sc, progress=False, viz=view if view is not None else False)
    return time.perf_counter() - wall, time.process_time() - cpu


def _q(t: float) -> np.ndarray:
    return np.array([0.8 * np.sin(0.9 * t), 0.5 + 0.4 * np.sin(1.7 * t), 0.9 + 0.4 * np.cos(1.3 * t)])


def _update_cost_us(view) -> float:
    q = _q(0.0)
    view.update(0.0, q, q)
    start = time.perf_counter()
    for k in range(1, 20001):
        view.update(k * 1e-6, q, q)
    return (time.perf_counter() - start) / 20000 * 1e6


def _pacing_error_pct(arm) -> float:
    from hydroarm.viz import LiveView

    with LiveView(arm, realtime=True) as view:
        start = time.perf_counter()
        for k in range(501):
            view.update(k * 1e-3, _q(k * 1e-3), _q(k * 1e-3))
        elapsed = time.perf_counter() - start
        view.flush()
    return 100.0 * (elapsed - 0.5) / 0.5


def run() -> dict:
    from hydroarm.viz import LiveView

    from hydroarm.sim import build_plant, load_scenario

    sc = load_scenario("paper-sim-sine")
    _timed_run(load_scenario("paper-sim-sine", overrides={"duration": 0.1}), None)  # numba cache, imports
    view = LiveView(build_plant(sc).arm, realtime=False)
    try:
        _timed_run(load_scenario("paper-sim-sine", overrides={"duration": 0.5}), view)  # server warm-up
        view.flush()
        frames0 = view.frames_drawn
        base, with_view = [], []
        for _ in range(_PAIRS):
            base.append(_timed_run(sc, None))
            with_view.append(_timed_run(sc, view))
        view.flush()
        fps = (view.frames_drawn - frames0) / sum(w for w, _ in with_view)
        update_us = _update_cost_us(view)
    finally:
        view.close()
    pacing_pct = _pacing_error_pct(build_plant(sc).arm)
    wall0, wall1 = min(w for w, _ in base), min(w for w, _ in with_view)
    cpu0, cpu1 = min(c for _, c in base), min(c for _, c in with_view)
    return {
        "viz.overhead_pct": 100.0 * (wall1 - wall0) / wall0,
        "viz.cpu_overhead_pct": 100.0 * (cpu1 - cpu0) / cpu0,
        "viz.frames_per_s": fps,
        "viz.update_between_frames_us": update_us,
        "viz.realtime_pacing_error_pct": pacing_pct,
    }
