"""Cost of the live MeshCat view to a simulation: ``LiveView.update`` at every 1 [kHz] control
step of a 20 [s] sine run (20,000 calls, ``realtime=False``, ≤ 60 frames per second of wall time
drawn) against the same loop without it.

Until the simulator exists the loop is synthetic: each step does a fixed amount of pure-Python
arithmetic calibrated to ``_STEP_WORK`` of CPU, so the run lasts an assumed 2 [s] of wall time
(the order of the real RK4 + controller loop) and holds the GIL as the real one will. The lead
replaces the synthetic step by the simulator (issue 7, Must show 3: slowdown ≤ 10 %).

- ``viz.overhead_pct``: wall-clock slowdown of that 2 [s] run, in percent (best of 5 interleaved
  pairs: other load on the machine only ever adds time);
- ``viz.cpu_overhead_pct``: the same from this process's CPU time, which other processes cannot
  inflate (the MeshCat server process, which draws, is not counted);
- ``viz.update_us``: CPU per ``update`` call [us], from the CPU-time difference;
- ``viz.frames_per_s``: frames the view drew per second of wall time (bound: 60).
"""

from __future__ import annotations

import time

import numpy as np

from hydroarm.arm import load_arm
from hydroarm.viz import LiveView

_DT = 1e-3  # [s] control period
_DURATION = 20.0  # [s] simulated
_STEP_WORK = 1e-4  # [s] CPU per step: 20,000 steps ≈ an assumed 2 [s] simulation
_PAIRS = 5


def _q(t: float) -> np.ndarray:
    """The sine scenario's joint reference shape [rad]."""
    return np.array([0.6 * np.sin(0.5 * t), 0.5 + 0.3 * np.sin(0.8 * t), 0.9 + 0.4 * np.sin(1.1 * t)])


def _work(n: int) -> float:
    """Fixed CPU work standing in for one plant + controller step."""
    x = 0.0
    for i in range(n):
        x += i * 1e-9
    return x


def _calibrate() -> int:
    """Iterations of :func:`_work` that take ``_STEP_WORK`` of CPU."""
    n = 1000
    best = min(_timed(lambda: [_work(n) for _ in range(200)]) for _ in range(5)) / 200
    return max(1, int(n * _STEP_WORK / best))


def _timed(fn) -> float:
    start = time.thread_time()
    fn()
    return time.thread_time() - start


def _loop(view: LiveView | None, work: int) -> tuple[float, float]:
    """(wall [s], process CPU [s]) of the synthetic run, calling ``view.update`` every step."""
    n = int(round(_DURATION / _DT))
    wall, cpu = time.perf_counter(), time.process_time()
    for k in range(n):
        t = k * _DT
        q_ref = _q(t)
        q = q_ref - 0.02
        _work(work)
        if view is not None:
            view.update(t, q, q_ref, 2.0)
    return time.perf_counter() - wall, time.process_time() - cpu


def run() -> dict:
    arm = load_arm()
    n = int(round(_DURATION / _DT))
    work = _calibrate()
    view = LiveView(arm, realtime=False)
    try:
        _loop(view, work)  # warm-up: server, scene, traces
        view.flush()
        frames0 = view.frames_drawn
        base, with_view = [], []
        for _ in range(_PAIRS):  # interleaved
            base.append(_loop(None, work))
            with_view.append(_loop(view, work))
        view.flush()
        # each loop restarts at t = 0, which forces one frame (a new run): not decimation's
        fps = (view.frames_drawn - frames0 - _PAIRS) / sum(w for w, _ in with_view)
    finally:
        view.close()
    wall0, wall1 = min(w for w, _ in base), min(w for w, _ in with_view)
    cpu0, cpu1 = min(c for _, c in base), min(c for _, c in with_view)
    return {
        "viz.overhead_pct": 100.0 * (wall1 - wall0) / wall0,  # of an assumed 2 [s] run (synthetic steps)
        "viz.cpu_overhead_pct": 100.0 * (cpu1 - cpu0) / cpu0,
        "viz.update_us": 1e6 * (cpu1 - cpu0) / n,
        "viz.frames_per_s": fps,
    }


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key}: {value:.6g}")
