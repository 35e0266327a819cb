"""The real-time control loop: one rig, one controller, a fixed rate, and a safe end every time.

``run_loop(rig, controller, reference, rate_hz=1000, duration=…)`` runs period k at the absolute
deadline ``t0 + k·T`` (:class:`~hydroarm.rig.timing.Pacer`; no drift), waiting the way its
``pacing`` says (:class:`~hydroarm.rig.timing.Pacing`: ``"sleep"``, ``"hybrid"`` — sleep, then
spin the last 0.2 [ms], the default — or ``"spin"``, a dedicated core). Each period:

1. wait for the deadline (``clock = "wall"``), or for the rig's next sample (``"rig"``: the read
   blocks on the hardware clock), or not at all (``"simulated"`` without ``realtime``); with
   ``pacing.rehearse_s`` the wait rehearses steps 3–4 that long before the deadline, on the last
   period's measurement with the controller's and the monitor's state put back after it (for a
   compiled step only), so that the real step finds the CPU's caches warm;
2. read the rig (on a wall clock :meth:`~hydroarm.rig.base.Rig.read_before` the next deadline:
   a virtual rig's state that has not arrived yet is waited for, up to shortly before it);
3. ``controller.update(t_k, measurement, reference_k)``, through the
   closed-loop step the simulator uses (:class:`hydroarm.sim.step.ControlStep`: the command is
   checked and written with the diagnostics into the log row, whose columns
   :data:`~hydroarm.sim.step.LOG_COLUMNS` derives from the simulator's schema); a built-in
   controller's law runs in one compiled call instead, the one the simulator's compiled loop
   runs (:func:`hydroarm.sim.step.compiled_control_step`);
4. the :class:`~hydroarm.rig.safety.SafetyMonitor` checks the measurement (soft joint limits,
   velocity, pressure, tracking error) and shapes the command (clamp, slew rate);
5. ``write()`` the command; 6. the :class:`~hydroarm.rig.safety.Watchdog` counts stale
   measurements and late periods (whose read-to-write work took longer than a period);
   7. the sample is logged (:class:`~hydroarm.rig.logger.RunLog`)
   and offered to the live view (:class:`~hydroarm.rig.live.LiveFeed`).

A period whose command is written after the next deadline is a **missed deadline**; when the loop
falls a whole period behind it skips the periods it lost (counted as missed) rather than running
them late back to back, so the reference stays on wall-clock time. (A paced ``"simulated"`` rig
is the exception: its plant advances only when the loop runs, so late periods run late.) "Compute" is steps 3–4 (the
controller and the safety monitor), "cycle" is steps 2–5.

The run ends, always through ``rig.safe_stop()`` (0 V), when: the duration is reached
(``completed``); a safety limit or the watchdog trips, or SIGINT/SIGTERM or ``stop_event``
arrives (``stopped``); the rig fails (``fault``: lost connection, driver error, a non-finite
command); or an unexpected exception is raised (``error``, re-raised after the safe stop and the
log are written). The :class:`LoopReport` gives the reason and the timing statistics, and the
log folder opens with ``hydroarm.load_result``. The garbage collector is paused during the loop
(a collection can take milliseconds).
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from hydroarm.control.interface import Reference
from hydroarm.errors import HydroarmError, ParameterError, RigError
from hydroarm.rig.safety import SafetyLimits, SafetyMonitor, Watchdog
from hydroarm.rig.signals import StopSignals
from hydroarm.rig.timing import Pacing, engage_pacing, timing_summary
from hydroarm.sim.step import LOG_COLUMNS, ControlStep, Layout, compiled_control_step, ee_positions

__all__ = ["LOG_COLUMNS", "LoopReport", "run_loop"]  # LOG_COLUMNS: hydroarm.sim.step

@dataclass
class LoopReport:
    """What happened in a run: how it ended, its timing, the watchdog and safety counters."""

    status: str  # "completed" | "stopped" | "fault" | "error"
    reason: str
    samples: int  # periods executed
    periods: int  # periods elapsed (executed + skipped)
    rate_hz: float
    clock: str
    paced: bool
    wall_s: float
    safe: bool  # the rig's last command was the safe one
    timing: dict = field(default_factory=dict)
    watchdog: dict = field(default_factory=dict)
    safety: dict = field(default_factory=dict)
    rig: dict = field(default_factory=dict)
    tracking: dict = field(default_factory=dict)
    log_dir: str | None = None

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def to_dict(self) -> dict:
        return asdict(self)

    def summary(self) -> str:
        """A few lines for a terminal, numbers with their units."""
        tm = self.timing
        lines = [f"{self.status}: {self.reason}",
                 f"samples {self.samples} of {self.periods} periods at {self.rate_hz:g} [Hz] "
                 f"({self.clock} clock, {'paced' if self.paced else 'not paced'}), wall {self.wall_s:.2f} [s]"]
        if tm:
            lines.append(f"compute p50 {tm['compute_p50_us']:.1f} p99 {tm['compute_p99_us']:.1f} max "
                         f"{tm['compute_max_us']:.1f} [us]; cycle p99 {tm['cycle_p99_us']:.1f} [us]; "
                         f"wake late p99 {tm['wake_late_p99_us']:.1f} [us]; period jitter std "
                         f"{tm['period_jitter_std_us']:.1f} max {tm['period_jitter_max_us']:.1f} [us]")
            lines.append(f"missed deadlines {tm['missed_deadlines']} ({tm['missed_deadlines_pct']:.3f} [%])")
        pc = tm.get("pacing")
        if pc:
            stale = (self.watchdog or {}).get("stale_reads", 0)
            lines.append(f"pacing {pc['describe']}: missed {tm['missed_deadlines_pct']:.2f} [%], stale reads "
                         f"{100.0 * stale / max(self.samples, 1):.2f} [%], compute p99 "
                         f"{tm['compute_p99_us']:.0f} [us]")
        wd = self.watchdog
        if wd:
            lines.append(f"stale reads {wd['stale_reads']} (longest run {wd['max_consecutive_stale']}), late periods "
                         f"{wd['late_computes']} (longest run {wd['max_consecutive_late']})")
        if self.rig:
            lines.append("rig: " + ", ".join(f"{k} {v}" for k, v in self.rig.items()))
        if self.tracking:
            tr = self.tracking
            lines.append("tracking RMSE " + ", ".join(f"{x:.3f}" for x in tr["rmse_deg"]) + " [deg], max |e| "
                         + ", ".join(f"{x:.3f}" for x in tr["max_abs_error_deg"]) + " [deg]")
        lines.append(f"safe state: {'yes' if self.safe else 'NOT CONFIRMED'}"
                     + (f"; log {self.log_dir}" if self.log_dir else ""))
        return "\n".join(lines)


class _ReferenceSource:
    """Reference k from a held Reference, a (q_d, qd_d, qdd_d) table, or a function of t."""

    def __init__(self, reference, period: float) -> None:
        self.period = period
        self.fixed = self.table = self.fn = None
        if isinstance(reference, Reference):
            self.fixed = reference
        elif callable(reference):
            self.fn = reference
        elif isinstance(reference, (tuple, list)) and len(reference) == 3:
            arrays = [np.asarray(a, dtype=np.float64) for a in reference]
            if any(a.ndim != 2 or a.shape[1] != 3 or len(a) != len(arrays[0]) or len(a) == 0 for a in arrays):
                raise ParameterError("reference table: need three arrays of the same shape (N, 3), got shapes "
                                     f"{[a.shape for a in arrays]}")
            self.table = arrays
        else:
            raise ParameterError(f"reference must be a Reference, a (q_d, qd_d, qdd_d) table or a function of t, "
                                 f"got {type(reference).__name__}")

    def __call__(self, k: int) -> Reference:
        if self.fixed is not None:
            return self.fixed
        if self.fn is not None:
            return self.fn(k * self.period)
        i = min(k, len(self.table[0]) - 1)
        return Reference(self.table[0][i], self.table[1][i], self.table[2][i])


def _warm_up(rig, controller, ref, monitor, n: int = 50, step=None, row=None) -> None:
    """Run the controller and the safety check ``n`` times on one measurement (first calls of
    compiled code can take milliseconds), and the compiled ``step`` (a
    :class:`~hydroarm.sim.step.CompiledControlStep`) on ``row``; the rig is read once and never
    written."""
    m = rig.read()
    for _ in range(n):
        cmd = controller.update(0.0, m, ref)
        monitor.check(m, ref, step.run(row, 0.0, m, ref) if step is not None else np.asarray(cmd.u, dtype=np.float64))
    monitor.reset()


def run_loop(rig, controller, reference, *, rate_hz: float = 1000.0, duration: float | None = None,
             samples: int | None = None, limits: SafetyLimits | None = None, log_dir: str | Path | None = None,
             scenario=None, payload_kg=None, arm=None, viz=None, realtime: bool | None = None,
             handle_signals: bool = True, stop_event=None, chunk_s: float = 1.0, meta: dict | None = None,
             files: dict[str, str] | None = None, warmup: int = 50, rt_priority: int | None = None,
             spin_s: float = 2e-4, pacing: Pacing | str | None = None) -> LoopReport:
    """Run ``controller`` on ``rig`` at ``rate_hz`` for ``duration`` [s] (or ``samples`` periods).

    ``reference``: a :class:`~hydroarm.control.Reference` to hold, a table ``(q_d, qd_d, qdd_d)``
    of shape (N, 3) sampled at the loop rate (see :func:`hydroarm.rig.reference.reference_table`;
    the last row is held past its end), or a function ``t -> Reference``.
    ``limits``: :class:`SafetyLimits` (default: the rig TOML defaults). ``log_dir``: write the run
    log there (``scenario`` supplies its ``scenario.toml`` and payload schedule, ``files`` extra
    text files such as ``rig.toml``). ``payload_kg``: logged payload, a number or a function of t.
    ``arm``: fills the end-effector series of the log at the end. ``viz``: a
    :class:`~hydroarm.rig.live.LiveFeed` (or True to start one on ``arm``), closed at the end. ``realtime``: pace a
    ``"simulated"`` rig to wall time (default False; wall- and rig-clocked rigs are always paced).
    ``stop_event``: a ``threading.Event`` that stops the run like SIGINT. ``warmup``: controller
    updates on the first measurement before the run (compiles kernels, fills caches), followed by
    ``controller.reset()``; nothing is written to the rig. ``pacing``: how the loop waits, a
    :class:`~hydroarm.rig.timing.Pacing` or a mode name (``"sleep"``, ``"hybrid"``, ``"spin"``;
    default hybrid with ``spin_s``); what the OS granted and the mode that ran are in
    ``report.timing["pacing"]``. ``rt_priority``: run the loop under SCHED_FIFO at this priority
    where the OS allows it, in any mode (restored after; see
    :func:`hydroarm.rig.timing.engage_pacing`). ``spin_s``: the hybrid mode's busy-wait before
    each deadline (longer keeps the CPU's caches warm for the controller, at the cost of CPU time).
    """
    rate_hz = float(rate_hz)
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ParameterError(f"rate_hz must be finite and > 0 [Hz], got {rate_hz!r}")
    T = 1.0 / rate_hz
    if samples is None:
        if duration is None:
            raise ParameterError("run_loop needs a duration [s] or a number of samples")
        samples = int(round(float(duration) * rate_hz))
    N = int(samples)
    if N < 1:
        raise ParameterError(f"a run needs at least one period, got {N} samples")
    if abs(controller.dt - T) > 1e-9 * T + 1e-12:
        raise ParameterError(f"controller period dt = {controller.dt:g} [s] differs from the loop period "
                             f"{T:g} [s] (rate_hz = {rate_hz:g})")
    limits = limits or SafetyLimits.default()
    if pacing is None or isinstance(pacing, str):
        pacing = Pacing(pacing or "hybrid", spin_s=spin_s)
    ref_at = _ReferenceSource(reference, T)
    if payload_kg is None and scenario is not None:
        payload_kg = scenario.payload.mass_at
    pay = payload_kg if callable(payload_kg) else (lambda t, m=float(payload_kg or 0.0): m)
    monitor = SafetyMonitor(limits, T)
    watchdog = Watchdog(T, limits.watchdog_periods, limits.late_periods,
                        grace_periods=int(round(limits.watchdog_grace * rate_hz)))
    opened_here = not rig.is_open
    if opened_here:
        rig.open()
    paced = rig.clock == "wall" or (rig.clock == "simulated" and bool(realtime))  # the clock is known once open
    rig_paced = rig.clock == "rig"
    catch_up = rig.clock == "simulated"  # its plant only advances when the loop runs: never skip
    truth = getattr(rig, "truth", None)
    feed = viz
    log = None
    try:
        if viz is True:
            from hydroarm.rig.live import LiveFeed

            feed = LiveFeed(arm) if arm is not None else None
        if log_dir is not None:
            from hydroarm.rig.logger import RunLog

            run_meta = dict(meta or {}, controller=getattr(controller, "name", type(controller).__name__),
                            rig=rig.name, rig_clock=rig.clock, rate_hz=rate_hz, q_source="true (simulated rig)"
                            if truth is not None else "measured (encoders)", source="hydroarm.rig.run_loop")
            log = RunLog(log_dir, LOG_COLUMNS, N, chunk_s=chunk_s,
                         scenario_toml=scenario.to_toml() if scenario is not None else "", meta=run_meta, files=files)
        layout = Layout(LOG_COLUMNS)
        scratch = np.zeros(layout.width)  # the row of a run without a log
        compiled = compiled_control_step(controller, layout)
        if warmup:
            _warm_up(rig, controller, ref_at(0), monitor, int(warmup), compiled, scratch)
        controller.reset()
    except BaseException as exc:  # nothing ran yet: release what was started, leave the rig safe
        if feed is not None:
            feed.close()
        if log is not None:
            log.close("error", f"{type(exc).__name__}: {exc} before the first period")
        rig.safe_stop()
        if opened_here:
            rig.close()
        raise
    c = layout  # short alias in the hot loop
    control = compiled.run if compiled is not None else ControlStep(controller, layout).run
    # the rehearsal inside the wait: the compiled step and the safety check on the last period's
    # measurement, state put back, so the step after the deadline finds warm caches
    last = [None, None, np.zeros(3)]  # measurement, reference, command of the last period

    def rehearse() -> None:
        if last[0] is not None:
            compiled.rehearse(last[0], last[1])
            monitor.rehearse(last[0], last[1], last[2])

    rehearsal = rehearse if compiled is not None and pacing.rehearse_s > 0.0 else None
    lead = pacing.rehearse_s
    truth_state = getattr(rig, "truth_state", None)
    wake_a = np.zeros(N)
    late_a = np.zeros(N)
    comp_a = np.zeros(N)
    cyc_a = np.zeros(N)
    err_a = np.zeros((N, 3))
    status, reason = "completed", f"duration reached ({N} periods, {N * T:.3f} [s])"
    pending_exc = None
    missed = 0
    i = 0  # periods executed
    k = 0  # period index (time t_k = k·T)
    busy_read = pacing.busy_read
    gc_was_enabled = gc.isenabled()
    gc.collect()
    gc.disable()
    paced_by = engage_pacing(pacing, rt_priority, T)  # affinity, scheduler, memory lock: restored below
    pacer = replace(pacing, mode=paced_by.mode).pacer(T)
    wall_read = paced and not rig_paced and rig.clock == "wall"
    phase = None
    if wall_read:  # states that queued up during the set-up are taken now, not in the first period
        rig.read()
        sample_phase = getattr(rig, "sample_phase", None)
        phase = sample_phase(T) if sample_phase is not None else None
    wall0 = time.perf_counter()
    prev_read = None
    with StopSignals(handle_signals) as sig:
        try:
            pacer.start(lead=2 * T)
            if phase is not None:  # deadlines just after the rig's samples arrive, from two periods on
                pacer.t0 = phase + math.ceil((pacer.t0 - phase) / T) * T
            while k < N:
                ref = ref_at(k)
                skipped = 0
                if paced:
                    wake = pacer.wait(k, rehearsal, lead)
                    behind = int((wake - pacer.deadline(k)) // T)
                    if behind >= 1 and catch_up:
                        pass  # a simulated rig's time is its own: run late (counted as missed below)
                    elif behind >= 1:  # lost whole periods: skip them, keep wall-clock time
                        skipped = min(behind, N - k)
                        missed += skipped
                        k += skipped
                        if k >= N:
                            break
                        ref = ref_at(k)
                    late = wake - pacer.deadline(k)
                else:
                    wake = time.perf_counter()
                    late = 0.0
                if sig.received is not None or (stop_event is not None and stop_event.is_set()):
                    status = "stopped"
                    reason = f"{sig.received or 'stop requested'} at t = {k * T:.3f} [s]"
                    break
                m = rig.read_before(pacer.deadline(k + 1), busy_read) if wall_read else rig.read()
                fresh = rig.fresh
                t_read = time.perf_counter()
                if rig_paced:  # the read waited for the hardware clock: that is the wake-up
                    late = 0.0 if prev_read is None else max(0.0, (t_read - prev_read) - T)
                    wake = t_read
                tk = k * T
                r = log.rows[i] if log is not None else scratch
                u_ctrl = control(r, tk, m, ref)  # the controller, its command and diagnostics into the row
                u = monitor.check(m, ref, u_ctrl)
                t_comp = time.perf_counter()
                last[0], last[1], last[2] = m, ref, u_ctrl
                if u is None:
                    rig.safe_stop()
                    status, reason = "stopped", f"{monitor.reason} at t = {tk:.3f} [s]"
                    u = np.zeros(3)
                else:
                    rig.write(u)
                done = time.perf_counter()
                if rig_paced:
                    is_missed = prev_read is not None and (t_read - prev_read) > 1.5 * T
                    prev_read = t_read
                    overran = is_missed
                else:
                    is_missed = done > (pacer.deadline(k + 1) if paced else wake + T)
                    overran = done - wake > T  # this period's own work took longer than a period
                missed += is_missed
                wake_a[i], late_a[i] = wake, late
                comp_a[i], cyc_a[i] = t_comp - t_read, done - (t_read if rig_paced else wake)
                err_a[i] = m.q - ref.q_d
                if log is not None:
                    r[c["t"]] = tk
                    r[c["u_controller"]] = u_ctrl  # (a view of the row's u for some controllers: first)
                    r[c["u"]] = u
                    if truth_state is not None:
                        r[c.block("STATE")] = truth_state()
                    else:
                        r[c["q"]] = m.q
                        r[c["qd"]] = m.qd
                        r[c["p"]] = m.p
                    r[c["q_meas"]] = m.q
                    r[c["qd_meas"]] = m.qd
                    r[c["p_meas"]] = m.p
                    r[c["q_d"]] = ref.q_d
                    r[c["qd_d"]] = ref.qd_d
                    r[c["qdd_d"]] = ref.qdd_d
                    r[c["payload_kg"]] = pay(tk)
                    r[c["t_meas"]] = m.t
                    r[c["fresh"]] = fresh
                    r[c["wake_late_s"]] = late
                    r[c["compute_s"]] = comp_a[i]
                    r[c["cycle_s"]] = cyc_a[i]
                    log.commit(i + 1)
                if feed is not None:
                    feed.offer(tk, m.q, ref.q_d, pay(tk))
                i += 1
                k += 1
                if status != "completed":
                    break
                why = watchdog.update(fresh, overran, skipped)
                if why is not None:
                    rig.safe_stop()
                    status, reason = "stopped", f"{why} at t = {tk:.3f} [s]"
                    break
        except RigError as exc:
            status, reason = "fault", f"rig: {exc} at t = {k * T:.3f} [s]"
        except HydroarmError as exc:  # a non-finite command, a bad measurement
            status, reason = "fault", f"{type(exc).__name__}: {exc} at t = {k * T:.3f} [s]"
        except BaseException as exc:  # noqa: BLE001 - logged, the rig made safe, then re-raised
            status, reason = "error", f"{type(exc).__name__}: {exc} at t = {k * T:.3f} [s]"
            pending_exc = exc
        finally:
            wall = time.perf_counter() - wall0
            paced_by.restore()
            if gc_was_enabled:
                gc.enable()
            rig.safe_stop()
            safe = bool(rig.safe)
            rig_stats = rig.stats()
            if rig.safe_stop_error:
                rig_stats["safe_stop_error"] = rig.safe_stop_error
            if opened_here:
                try:
                    rig.close()
                except Exception as exc:  # noqa: BLE001 - report, the run is over
                    rig_stats["close_error"] = f"{type(exc).__name__}: {exc}"
            if feed is not None:
                feed.close()
    elapsed = min(N, k) if status == "completed" else max(i, k)
    timing = timing_summary(T, wake_a[:i], late_a[:i], comp_a[:i], cyc_a[:i], missed, max(elapsed, 1))
    e = err_a[:i]
    tracking = {}
    if i:
        tracking = {"rmse_deg": np.degrees(np.sqrt(np.mean(e**2, axis=0))).tolist(),
                    "max_abs_error_deg": np.degrees(np.abs(e).max(axis=0)).tolist(),
                    "error_source": "measured q − q_d"}
    report = LoopReport(status=status, reason=reason, samples=i, periods=max(elapsed, i), rate_hz=rate_hz,
                        clock=rig.clock, paced=paced or rig_paced, wall_s=wall, safe=safe,
                        timing=dict(timing, scheduler=paced_by.scheduler,
                                    pacing=dict(paced_by.to_dict(), describe=paced_by.describe())),
                        watchdog=watchdog.stats(), safety=monitor.stats(), rig=rig_stats, tracking=tracking,
                        log_dir=str(log.directory) if log is not None else None)
    if log is not None:
        extra = {}
        s = log.series() if i else None
        if arm is not None and i:
            extra["ee"] = ee_positions(arm, s["q"])
            extra["ee_d"] = ee_positions(arm, s["q_d"])
        terms_of = getattr(rig, "plant_terms", None)
        if terms_of is not None and i:  # a simulated rig knows its plant: τ, x3 and the true load torque
            from hydroarm.sim.simulate import build_nominal

            if scenario is not None:  # the scenario's controller machine, as the simulator uses
                nominal = build_nominal(scenario)
            else:
                model = getattr(controller, "model_arm", None)
                nominal = (model, None) if model is not None else None
            states = np.hstack([s["q"], s["qd"], s["p"]])
            terms = terms_of(states, s["t_meas"], nominal)
            extra["tau"], extra["x3"], extra["tau_load"] = terms[:, 0], terms[:, 1], terms[:, 2]
        log.close(status, reason, meta={"loop_report": report.to_dict()}, series=extra)
    if pending_exc is not None:
        raise pending_exc
    return report
