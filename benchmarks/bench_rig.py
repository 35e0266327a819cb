"""The real-time loop against the virtual rig in another process, over loopback, 20 s at 1 kHz.

``hydroarm rig virtual`` runs the plant of ``paper-exp-sine-noload`` (Sec. 5 Case 1) in a
subprocess; this process runs :func:`hydroarm.rig.run_loop` on a :class:`~hydroarm.rig.UdpRig`
with the scenario's controller (FBSMC, experiment gains) for 20 [s] at 1 [kHz], logging to a
temporary folder as a real run does. Figures (targets on the shared 2-core machine:
compute p99 ≤ 200 [us], missed deadlines ≤ 0.5 [%]):

- ``rig.virtual.compute_p50_us`` / ``_p99_us`` / ``_max_us``: controller update + safety monitor;
- ``rig.virtual.cycle_p99_us``: read → write done (UDP I/O included);
- ``rig.virtual.wake_late_p99_us``: how late the loop woke after its deadline;
- ``rig.virtual.missed_deadlines_pct``: periods whose command was not written before the next
  deadline (skipped periods included);
- ``rig.virtual.stale_reads_pct``: periods without a fresh state from the rig;
- ``rig.virtual_busywait.compute_p99_us`` / ``_missed_deadlines_pct`` / ``_stale_reads_pct``: a
  second run that never sleeps (``run_loop(spin_s=period)``, ``UdpRig(read_wait=0)``): on a VM
  whose virtual CPU is slow to wake, this trades one core for the deadlines;
- ``rig.virtual.rmse_max_deg`` and ``rig.sim.rmse_max_deg``: the largest per-joint tracking RMSE
  after the first second, on the virtual rig (measured angles) and in the simulator (same
  scenario, same controller type);
- ``rig.machine.bare_missed_pct`` / ``rig.machine.bare_late_max_us``: the machine's own floor, a
  bare :class:`~hydroarm.rig.Pacer` loop (no plant, no controller, no network) for 5 [s] at
  1 [kHz]: the share of wake-ups later than one period, and the latest. When this is well above
  0.5 [%], no loop on the machine can meet the target at that moment.

The watchdog is set to 1 s and the velocity bound to 10 [rad/s] so that a stall of the shared
machine shows in the figures instead of ending the run; both processes run under the normal
scheduler (``--rt-priority`` of ``hydroarm rig`` is not used here). The run's status, its
scheduler and the machine's load average go to stderr.
"""

from __future__ import annotations

import os
import re
import select
import subprocess
import sys
import tempfile
from dataclasses import replace

import numpy as np

SCENARIO = "paper-exp-sine-noload"
DURATION = 20.0  # [s]


def _start_virtual():
    argv = [sys.executable, "-m", "hydroarm.commands.rig", "virtual", "--port", "0", "--scenario", SCENARIO,
            "--duration", str(DURATION + 30.0)]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    r, _, _ = select.select([p.stdout], [], [], 60.0)
    line = p.stdout.readline() if r else ""
    m = re.search(r"udp://127\.0\.0\.1:(\d+)", line)
    if not m:
        p.kill()
        raise RuntimeError(f"the virtual rig did not start: {line!r}")
    return p, int(m.group(1))


def _bare_pacer(seconds: float = 5.0) -> tuple[float, float]:
    from hydroarm.rig import Pacer

    n = int(seconds * 1000)
    p = Pacer(1e-3)
    p.start()
    late = np.empty(n)
    for k in range(n):
        late[k] = p.wait(k) - p.deadline(k)
    return 100.0 * float(np.mean(late > 1e-3)), float(late.max() * 1e6)


def _loop_run(sc, spin_s: float, read_wait: float):
    """One 20 s run of the loop against a fresh virtual rig; returns (report, log)."""
    from hydroarm.arm import load_arm
    from hydroarm.rig import SafetyLimits, UdpRig, build_rig_controller, reference_table, run_loop
    from hydroarm.sim import load_result

    proc, port = _start_virtual()
    try:
        rig = UdpRig(port=port, connect_timeout=20.0, read_wait=read_wait)
        ctrl = build_rig_controller(sc, None, 1000.0)
        limits = replace(SafetyLimits.default(), watchdog_periods=1000, late_periods=1000, velocity=np.full(3, 10.0))
        with tempfile.TemporaryDirectory() as tmp, rig:
            q0 = rig.read().q
            ref = reference_table(sc.reference, 1000.0, DURATION, load_arm(), q0)
            rep = run_loop(rig, ctrl, ref, duration=DURATION, limits=limits, log_dir=f"{tmp}/log", scenario=sc,
                           spin_s=spin_s)
            log = load_result(f"{tmp}/log")
    finally:
        proc.terminate()
        proc.communicate(timeout=15)
    return rep, log


def run() -> dict[str, float]:
    from hydroarm.rig import build_rig_controller
    from hydroarm.sim import load_scenario, simulate

    sc = load_scenario(SCENARIO, {"duration": DURATION})
    bare_missed, bare_max = _bare_pacer()
    load0 = os.getloadavg()[0]
    rep, log = _loop_run(sc, spin_s=2e-4, read_wait=3e-4)  # the defaults
    spin, _ = _loop_run(sc, spin_s=1e-3, read_wait=0.0)  # busy-wait the whole period, never sleep
    e = (log.q_meas - log.q_d)[log.t >= 1.0]
    sim = simulate(sc, progress=False, controller=build_rig_controller(sc, None, 1000.0))
    e_sim = (sim.q - sim.q_d)[sim.t >= 1.0]
    tm = rep.timing
    print(f"# rig.virtual: {rep.status}: {rep.reason}; {rep.samples} of {rep.periods} periods; "
          f"scheduler {tm['scheduler']}; load average before {load0:.2f}, after {os.getloadavg()[0]:.2f}; "
          f"busy-wait run: {spin.status}", file=sys.stderr)
    return {
        "rig.virtual.compute_p50_us": tm["compute_p50_us"],
        "rig.virtual.compute_p99_us": tm["compute_p99_us"],
        "rig.virtual.compute_max_us": tm["compute_max_us"],
        "rig.virtual.cycle_p99_us": tm["cycle_p99_us"],
        "rig.virtual.wake_late_p99_us": tm["wake_late_p99_us"],
        "rig.virtual.missed_deadlines_pct": tm["missed_deadlines_pct"],
        "rig.virtual.stale_reads_pct": 100.0 * rep.watchdog["stale_reads"] / max(rep.samples, 1),
        "rig.virtual_busywait.compute_p99_us": spin.timing["compute_p99_us"],
        "rig.virtual_busywait.missed_deadlines_pct": spin.timing["missed_deadlines_pct"],
        "rig.virtual_busywait.stale_reads_pct": 100.0 * spin.watchdog["stale_reads"] / max(spin.samples, 1),
        "rig.virtual.rmse_max_deg": float(np.degrees(np.sqrt(np.mean(e**2, axis=0))).max()),
        "rig.sim.rmse_max_deg": float(np.degrees(np.sqrt(np.mean(e_sim**2, axis=0))).max()),
        "rig.machine.bare_missed_pct": bare_missed,
        "rig.machine.bare_late_max_us": bare_max,
    }


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key}: {value:.6g}")
