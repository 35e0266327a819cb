"""Cost of the live MeshCat view to a simulation (issue 7, Must show 3: slowdown ≤ 10 %).

The paper's 20 s sine scenario (RK4 at 1e-4 s, AFBSMC at 1 kHz) is run with a live view in
``--fast`` mode (``realtime=False``: ``LiveView.update`` at every control step, ≤ 60 frames per
second of wall time drawn by the MeshCat server process) and without, interleaved, best of each
(other load on the machine only ever adds time).

- ``viz.overhead_pct``: wall-clock slowdown of the run with the view, in percent;
- ``viz.cpu_overhead_pct``: the same from this process's CPU time (the server, which draws, is
  another process and not counted);
- ``viz.frames_per_s``: frames drawn per second of wall time (bound: 60).
"""

from __future__ import annotations

import time

_PAIRS = 2


def _timed_run(sc, view):
    from hydroarm.sim import simulate

    wall, cpu = time.perf_counter(), time.process_time()
    simulate(sc, progress=False, viz=view if view is not None else False)
    return time.perf_counter() - wall, time.process_time() - cpu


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
    finally:
        view.close()
    wall0, wall1 = min(w for w, _ in base), min(w for w, _ in with_view)
    cpu0, cpu1 = min(c for _, c in base), min(c for _, c in with_view)
    return {
        "viz.overhead_pct": 100.0 * (wall1 - wall0) / wall0,
        "viz.cpu_overhead_pct": 100.0 * (cpu1 - cpu0) / cpu0,
        "viz.frames_per_s": fps,
    }
