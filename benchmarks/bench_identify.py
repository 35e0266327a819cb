"""Cost of one identification: 4 parameters fitted to a 20 s excitation log.

``identify.fit_s`` is the wall time [s] of :func:`hydroarm.identify.identify` fitting joint 3's
flow gain, the bulk modulus, joint 2's viscous friction and the payload to a 20 s run of the
shipped ``excitation`` scenario on a plant with those values hidden (×1.2, ×0.6, ×2, 7 kg), with
the bench's sensors (default noise, 5000-pulse encoders), from the controller's nominal machine:
segments of 0.25 s, RK4 at half the control period. ``identify.fit_cpu_s`` is its CPU time,
``identify.replay_ms`` the median cost [ms] of one replay of the whole log and
``identify.replays`` how many the fit made (``identify.nfev`` its least-squares steps, both
stages), ``identify.worst_error_pct`` the largest error of the four fitted values [%]. The log is
simulated first (not timed).
"""

from __future__ import annotations

import tempfile
import time

import numpy as np

from hydroarm.arm import load_arm
from hydroarm.identify import identify, parse_params, read_log
from hydroarm.sim.machine import controller_machine, resolve_urdf
from hydroarm.sim.scenario import load_scenario
from hydroarm.sim.simulate import simulate

HIDDEN = {"plant.joint3": {"flow_gain_scale": 1.2}, "plant.fluid": {"bulk_modulus_scale": 0.6},
          "plant.joint2": {"viscous_friction_scale": 2.0}, "payload.masses": [7.0], "seed": 4}
PARAMS = "joint3.flow_gain,bulk_modulus,joint2.viscous_friction,payload"


def run() -> dict:
    r = simulate(load_scenario("excitation", HIDDEN), progress=False)
    with tempfile.TemporaryDirectory() as d:
        r.save(d)
        lg = read_log(d)
    sc = lg.scenario
    arm = load_arm(resolve_urdf(sc.controller.urdf))
    h = controller_machine(sc, with_arm=False).hydraulics
    specs = parse_params(PARAMS, h, 0.0)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    fit = identify([lg], arm, h, specs)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    rp = fit.replay
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        rp.simulate(fit.values)
        times.append(time.perf_counter() - t0)
    worst = max(abs(fit.value(n) / s.nominal - k) / k for n, s, k in
                zip(fit.names[:3], fit.specs[:3], (1.2, 0.6, 2.0), strict=True))
    worst = max(worst, abs(fit.value("payload_kg") - 7.0) / 7.0)
    return {"identify.fit_s": wall, "identify.fit_cpu_s": cpu, "identify.replay_ms": float(np.median(times) * 1e3),
            "identify.replays": float(fit.extra["evaluations"]), "identify.nfev": float(fit.nfev),
            "identify.worst_error_pct": 100 * worst}
