"""The real-time loop against the virtual rig in another process, over loopback, 20 s at 1 kHz.

``hydroarm rig virtual`` runs the plant of ``paper-exp-sine-noload`` (Sec. 5 Case 1) in a
subprocess; this process runs :func:`hydroarm.rig.run_loop` on a :class:`~hydroarm.rig.UdpRig`
configured by the **shipped virtual rig file** (``hydroarm/rig/configs/virtual.toml``: its
``[udp]`` read settings and its ``[pacing]`` mode) with the scenario's controller (FBSMC,
experiment gains) for 20 [s] at 1 [kHz], logging to a temporary folder as a real run does.
Targets on the shared 2-core machine, for the shipped file: compute p99 ≤ 200 [us], missed
deadlines ≤ 0.5 [%], stale reads ≤ 0.5 [%].

- ``rig.virtual.compute_p50_us`` / ``_p99_us`` / ``_max_us``: controller update + safety monitor;
- ``rig.virtual.cycle_p99_us``: read → write done (UDP I/O and the wait for the state included);
- ``rig.virtual.wake_late_p99_us``: how late the loop woke after its deadline;
- ``rig.virtual.missed_deadlines_pct``: periods whose command was not written before the next
  deadline (skipped periods included);
- ``rig.virtual.stale_reads_pct``: periods in which no new state arrived before the read gave up;
- ``rig.virtual_hybrid.*`` and ``rig.virtual_sleep.*``: the same file with ``pacing.mode`` set to
  the two cheaper modes (``compute_p99_us``, ``missed_deadlines_pct``, ``stale_reads_pct``), so
  the cost of each mode shows next to what it buys;
- ``rig.virtual.rmse_max_deg`` and ``rig.sim.rmse_max_deg``: the largest per-joint tracking RMSE
  after the first second, on the virtual rig (measured angles) and in the simulator (same
  scenario, same controller type);
- ``rig.machine.bare_missed_pct`` / ``rig.machine.bare_late_max_us``: the machine's own floor, a
  bare :class:`~hydroarm.rig.Pacer` loop (no plant, no controller, no network) for 5 [s] at
  1 [kHz]: the share of wake-ups later than one period, and the latest. When this is well above
  0.5 [%], no loop on the machine can meet the target at that moment.

The watchdog is set to 1 s and the velocity bound to 10 [rad/s] so that a stall of the shared
machine shows in the figures instead of ending the run. The virtual rig's own process stands in
for the bench's hardware clock and runs with ``--rt-priority 40 --pacing spin`` (SCHED_FIFO where
the OS allows, on the CPU the loop leaves, spinning but for 100 [us] a period): under the normal
scheduler, on a machine whose other work keeps both cores busy, it falls behind its own clock
(overruns), and a rig that sleeps between its periods wakes more than a period late whenever
another process ran on its CPU meanwhile (docs/rig.md, "Stalls traced"); its late states show
up as the loop's stale reads. ``HYDROARM_BENCH_RIG_VIRTUAL`` replaces its options (``""``: the
normal scheduler, sleeping between periods). Each run's status, the pacing it got (what the OS
granted or refused) and the machine's load average go to stderr. ``HYDROARM_BENCH_RIG_S``
shortens the runs (a quick look; the figures are for 20 [s]).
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
DURATION = float(os.environ.get("HYDROARM_BENCH_RIG_S", "20"))  # [s]
# the virtual rig's process stands in for the DAQ's hardware clock: SCHED_FIFO where allowed
VIRTUAL_ARGS = tuple(os.environ.get("HYDROARM_BENCH_RIG_VIRTUAL", "--rt-priority 40 --pacing spin").split())


def _start_virtual():
    argv = [sys.executable, "-m", "hydroarm.commands.rig", "virtual", "--port", "0", "--scenario", SCENARIO,
            "--duration", str(DURATION + 30.0), *VIRTUAL_ARGS]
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


def _loop_run(sc, mode: str | None = None):
    """One run of the loop against a fresh virtual rig, configured by the shipped virtual rig
    file (``mode``: another ``pacing.mode``); returns (report, log)."""
    from hydroarm.arm import load_arm
    from hydroarm.rig import SafetyLimits, UdpRig, build_rig_controller, load_rig_config, reference_table, run_loop
    from hydroarm.sim import load_result

    cfg = load_rig_config("virtual", {"pacing.mode": mode} if mode else None)
    proc, port = _start_virtual()
    try:
        rig = UdpRig.from_section(replace(cfg.udp, port=port, connect_timeout_s=20.0))
        ctrl = build_rig_controller(sc, None, cfg.rate_hz)
        limits = replace(SafetyLimits.from_section(cfg.safety), watchdog_periods=1000, late_periods=1000,
                         velocity=np.full(3, 10.0))
        with tempfile.TemporaryDirectory() as tmp, rig:
            q0 = rig.read().q
            ref = reference_table(sc.reference, cfg.rate_hz, DURATION, load_arm(), q0)
            rep = run_loop(rig, ctrl, ref, rate_hz=cfg.rate_hz, duration=DURATION, limits=limits,
                           log_dir=f"{tmp}/log", scenario=sc, pacing=cfg.pacing.to_pacing())
            log = load_result(f"{tmp}/log")
    finally:
        proc.terminate()
        proc.communicate(timeout=15)
    return rep, log


def _stale_pct(rep) -> float:
    return 100.0 * rep.watchdog["stale_reads"] / max(rep.samples, 1)


def _say(label: str, rep) -> None:
    rig = rep.rig
    print(f"# {label}: {rep.status}: {rep.reason}; {rep.samples} of {rep.periods} periods; pacing "
          f"{rep.timing['pacing']['describe']}; virtual rig {' '.join(VIRTUAL_ARGS) or 'normal scheduler'}, "
          f"its overruns {rig.get('rig_overruns')}, phase aligned {rig.get('phase_aligned')} (spread "
          f"{rig.get('phase_spread_us')} [us]); load average {os.getloadavg()[0]:.2f}", file=sys.stderr)


def run() -> dict[str, float]:
    from hydroarm.rig import build_rig_controller
    from hydroarm.sim import load_scenario, simulate

    sc = load_scenario(SCENARIO, {"duration": DURATION})
    bare_missed, bare_max = _bare_pacer()
    rep, log = _loop_run(sc)  # the shipped virtual rig file
    _say("rig.virtual (shipped file)", rep)
    out = {}
    others = {}
    for mode in ("hybrid", "sleep"):
        if mode != rep.timing["pacing"]["requested"]:
            others[mode], _ = _loop_run(sc, mode)
            _say(f"rig.virtual_{mode}", others[mode])
    e = (log.q_meas - log.q_d)[log.t >= 1.0]
    sim = simulate(sc, progress=False, controller=build_rig_controller(sc, None, 1000.0))
    e_sim = (sim.q - sim.q_d)[sim.t >= 1.0]
    tm = rep.timing
    out.update({
        "rig.virtual.compute_p50_us": tm["compute_p50_us"],
        "rig.virtual.compute_p99_us": tm["compute_p99_us"],
        "rig.virtual.compute_max_us": tm["compute_max_us"],
        "rig.virtual.cycle_p99_us": tm["cycle_p99_us"],
        "rig.virtual.wake_late_p99_us": tm["wake_late_p99_us"],
        "rig.virtual.missed_deadlines_pct": tm["missed_deadlines_pct"],
        "rig.virtual.stale_reads_pct": _stale_pct(rep),
    })
    for mode, r in others.items():
        out[f"rig.virtual_{mode}.compute_p99_us"] = r.timing["compute_p99_us"]
        out[f"rig.virtual_{mode}.missed_deadlines_pct"] = r.timing["missed_deadlines_pct"]
        out[f"rig.virtual_{mode}.stale_reads_pct"] = _stale_pct(r)
    out.update({
        "rig.virtual.rmse_max_deg": float(np.degrees(np.sqrt(np.mean(e**2, axis=0))).max()),
        "rig.sim.rmse_max_deg": float(np.degrees(np.sqrt(np.mean(e_sim**2, axis=0))).max()),
        "rig.machine.bare_missed_pct": bare_missed,
        "rig.machine.bare_late_max_us": bare_max,
    })
    return out


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key}: {value:.6g}")
