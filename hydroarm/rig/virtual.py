"""The virtual rig: the simulated bench in real time, served over UDP on loopback.

``hydroarm rig virtual [--port P] [--scenario NAME]`` (:func:`serve_virtual`) runs a
:class:`~hydroarm.rig.sim_rig.BenchModel` paced to the wall clock (one plant period per rig
period, absolute deadlines) and speaks the protocol of :mod:`hydroarm.rig.protocol`: a client
says HELLO, gets INFO, then receives one STATE per period and sends COMMANDs. It stands in for
the bench: the controller sees only quantised sensors through the network and must answer in
time. Each period the rig

1. reads the datagrams waiting (at most 64), keeping the newest COMMAND of the current client;
2. applies it if it arrived within ``hold`` (50 [ms]), else the safe command 0 V
   (flag HOLD_EXPIRED); after BYE, 0 V at once (flag SAFE_BY_BYE);
3. advances the plant one period and sends the STATE of the new sample.

If the rig itself falls behind the wall clock it steps the plant up to 10 extra periods to catch
up (flag OVERRUN) and re-bases its clock past that.

:class:`FaultInjection` drops datagrams (either way, seeded) and stalls the outgoing states
(held back for ``stall_ms`` once every ``stall_every_s``, then released together), for the
loop's fault tests. Every run is bounded by ``duration`` or a stop signal.

On a machine with two or more CPUs the rig keeps off the last one (:func:`keep_off_loop_cpu`):
that is the core a ``spin``-paced loop takes by default (``pacing.cpu = -1``), where an
ordinary process gets only the slices the loop gives back and its states would arrive late.

The rig waits for its periods in one of two ways (``pacing``, ``hydroarm rig virtual --pacing``):
``"hybrid"`` (default) sleeps until 0.2 [ms] before each period and spins the rest, and shares
its CPU; ``"spin"`` busy-waits the whole period but for ``yield_s`` (100 [us]) it gives back each
period, as a hardware sample clock would not be late. On a shared VM a sleeping rig's wake-up is
late by more than a period whenever another process (here the machine's own agent, about once a
second) runs on its CPU in the meantime, and the loop then reads no state in that period (a
stale read); a spinning rig keeps its CPU and meets its periods (docs/rig.md, "Timing").
"""

from __future__ import annotations

import gc
import math
import socket
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from hydroarm.errors import ParameterError, RigError
from hydroarm.rig import protocol as P
from hydroarm.rig.signals import StopSignals
from hydroarm.rig.sim_rig import BenchModel
from hydroarm.rig.timing import Pacer
from hydroarm.rig.udp import check_loopback

__all__ = ["DEFAULT_PORT", "DEFAULT_SCENARIO", "RIG_PACING", "FaultInjection", "VirtualRig", "check_rig_pacing",
           "keep_off_loop_cpu", "serve_virtual"]

DEFAULT_PORT = 15700
DEFAULT_SCENARIO = "paper-exp-sine-noload"
_MAX_CATCH_UP = 10  # [periods] the plant is stepped at most this many extra times to catch up
_RECV_PER_PERIOD = 64
RIG_PACING = ("hybrid", "spin")  # how the rig waits for its periods (module docstring)


@dataclass(frozen=True)
class FaultInjection:
    """Faults the virtual rig injects (for tests): all off by default."""

    drop: float = 0.0  # [-] probability that a datagram (either direction) is dropped
    stall_ms: float = 0.0  # [ms] outgoing states held back this long ...
    stall_every_s: float = 1.0  # [s] ... once every this often (first stall after one interval)
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.drop < 1.0:
            raise ParameterError(f"FaultInjection.drop must be in [0, 1), got {self.drop!r}")
        if not (math.isfinite(self.stall_ms) and self.stall_ms >= 0.0):
            raise ParameterError(f"FaultInjection.stall_ms must be >= 0 [ms], got {self.stall_ms!r}")
        if not (math.isfinite(self.stall_every_s) and self.stall_every_s > self.stall_ms * 1e-3):
            raise ParameterError(f"FaultInjection.stall_every_s must exceed the stall, got {self.stall_every_s!r} [s]")

    @property
    def active(self) -> bool:
        return self.drop > 0.0 or self.stall_ms > 0.0


def keep_off_loop_cpu() -> tuple[str, set | None]:
    """Keep this thread off the last CPU it may use (the spin-paced loop's default CPU) when it
    may use two or more; returns what was done (e.g. "CPUs [0]") and the CPUs to restore after
    (None: unchanged)."""
    import os

    try:
        allowed = os.sched_getaffinity(0)
    except (AttributeError, OSError):
        return "any CPU (affinity not available)", None
    if len(allowed) < 2:
        return f"CPUs {sorted(allowed)}", None
    keep = set(allowed) - {max(allowed)}
    try:
        os.sched_setaffinity(0, keep)
    except OSError as exc:
        return f"CPUs {sorted(allowed)} (affinity refused: {exc.strerror or exc})", None
    return f"CPUs {sorted(keep)}", set(allowed)


def check_rig_pacing(pacing: str, yield_s: float, period: float) -> None:
    """A :class:`~hydroarm.errors.ParameterError` naming the bad value unless ``pacing`` is one of
    :data:`RIG_PACING` and ``yield_s`` [s] lies in [0, half the ``period``]."""
    if pacing not in RIG_PACING:
        raise ParameterError(f"virtual rig pacing {pacing!r} is not one of {', '.join(RIG_PACING)}")
    if not (math.isfinite(yield_s) and 0.0 <= yield_s <= 0.5 * period):
        raise ParameterError(f"virtual rig yield must be in [0, {0.5 * period * 1e6:g}] [us] (half a period), "
                             f"got {yield_s * 1e6:g} [us]")


class VirtualRig:
    """The bench of ``scenario`` served on ``host:port`` (port 0: any free port, see :attr:`port`)."""

    def __init__(self, scenario, *, port: int = DEFAULT_PORT, host: str = "127.0.0.1", rate_hz: float | None = None,
                 hold_s: float = 0.05, sim=None, faults: FaultInjection | None = None) -> None:
        check_loopback(host)
        if not (math.isfinite(hold_s) and hold_s > 0.0):
            raise ParameterError(f"hold time must be > 0 [s], got {hold_s!r}")
        self.scenario = scenario
        self.hold_s = float(hold_s)
        self.faults = faults or FaultInjection()
        self.bench = BenchModel(scenario, sim, rate_hz)
        self.period = self.bench.period
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(("127.0.0.1" if host == "localhost" else host, int(port)))
        except OSError as exc:
            self.sock.close()
            raise RigError(f"cannot serve the virtual rig on {host}:{port}: {exc.strerror or exc}") from None
        self.sock.setblocking(False)
        self.stats = {}

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> VirtualRig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def serve(self, duration: float | None = None, stop_event=None, handle_signals: bool = False,
              rt_priority: int | None = None, pacing: str = "hybrid", yield_s: float = 1e-4) -> dict:
        """Run until ``duration`` [s] of wall time, ``stop_event``, or (with ``handle_signals``)
        SIGINT/SIGTERM. ``rt_priority``: ask for SCHED_FIFO at this priority; ``pacing``: one of
        :data:`RIG_PACING`, with ``yield_s`` [s] given back each period by ``"spin"``. Returns
        counters (periods, commands, drops, stalls, overruns, ...) and how it ran (``pacing``,
        ``scheduler``, ``cpus``, ``notes``, the serving thread's ``cpu_s``)."""
        from hydroarm.rig.timing import realtime_priority, yield_shortfall

        T = self.period
        check_rig_pacing(pacing, yield_s, T)
        scheduler = realtime_priority(rt_priority)
        notes = []
        if pacing == "spin" and scheduler.startswith("SCHED_FIFO"):
            short = yield_shortfall(yield_s, T, setting="--yield-us", who="the rig") if yield_s > 0.0 else (
                "no yield under SCHED_FIFO: real-time throttling stops the rig for ~50 [ms] a second")
            if short is not None:
                notes.append(short)
        cpus, restore_cpus = keep_off_loop_cpu()
        bench, sock, faults = self.bench, self.sock, self.faults
        identity = P.scenario_identity(self.scenario)  # sent in INFO: a client checks it against its scenario
        rng = np.random.default_rng(faults.seed)
        drop = faults.drop
        stall_s = faults.stall_ms * 1e-3
        n_max = math.inf if duration is None else int(round(duration / T))
        st = dict(periods=0, commands=0, hellos=0, byes=0, bad_datagrams=0, dropped_in=0, dropped_out=0,
                  stalls=0, delayed_states=0, overrun_periods=0, hold_expired_periods=0, states_sent=0)
        client = None
        u_cmd = np.zeros(3)
        cmd_seq = None
        last_cmd = -math.inf
        bye = False
        out_seq = 0
        held: deque = deque()
        pacer = Pacer(T, spin_s=T, yield_s=yield_s) if pacing == "spin" else Pacer(T)
        cpu0 = time.thread_time()
        t0 = pacer.start(0.0)
        next_stall = t0 + faults.stall_every_s if stall_s > 0 else math.inf
        stall_end = -math.inf
        k = 0
        gc_on = gc.isenabled()
        gc.disable()
        with StopSignals(handle_signals) as sig:
            try:
                while st["periods"] < n_max:
                    if sig.received or (stop_event is not None and stop_event.is_set()):
                        break
                    now = pacer.wait(k)
                    behind = int((now - pacer.deadline(k)) // T)
                    # 1. commands
                    for _ in range(_RECV_PER_PERIOD):
                        try:
                            data, addr = sock.recvfrom(256)
                        except BlockingIOError:
                            break
                        except OSError:
                            continue
                        if drop and rng.random() < drop:
                            st["dropped_in"] += 1
                            continue
                        try:
                            kind, _flags, seq, body = P.decode(data)
                        except P.ProtocolError:
                            st["bad_datagrams"] += 1
                            continue
                        if kind == P.HELLO:
                            client, cmd_seq, last_cmd, bye = addr, None, -math.inf, False
                            st["hellos"] += 1
                            enc = bench.encoders
                            self._send(P.encode_info(out_seq, 1.0 / T, enc.counts_per_rev, enc.zero_rad, self.hold_s,
                                                     identity, self.scenario.name), addr)
                        elif addr != client:
                            continue
                        elif kind == P.COMMAND:
                            if cmd_seq is None or P.seq_newer(seq, cmd_seq):
                                u_cmd, cmd_seq, last_cmd, bye = body[0], seq, now, False
                                st["commands"] += 1
                        elif kind == P.BYE:
                            bye, client, u_cmd = True, None, np.zeros(3)
                            st["byes"] += 1
                    # 2. hold, or the safe command
                    flags = 0
                    if bye:
                        u, flags = np.zeros(3), P.FLAG_SAFE_BY_BYE
                    elif now - last_cmd <= self.hold_s:
                        u = u_cmd
                    else:
                        u, flags = np.zeros(3), P.FLAG_HOLD_EXPIRED
                        st["hold_expired_periods"] += client is not None
                    # 3. the plant, caught up with the wall clock if the rig fell behind
                    steps = 1
                    if behind >= 1:
                        flags |= P.FLAG_OVERRUN
                        st["overrun_periods"] += behind
                        steps += min(behind, _MAX_CATCH_UP)
                        if behind > _MAX_CATCH_UP:
                            pacer.t0 += (behind - _MAX_CATCH_UP) * T  # give up the rest: re-base
                    for _ in range(steps):
                        bench.advance(u)
                    k += steps
                    st["periods"] += steps
                    # 4. the state
                    if client is not None:
                        out_seq = (out_seq + 1) & 0xFFFFFFFF
                        pkt = P.encode_state(out_seq, flags, cmd_seq or 0, bench.t, bench.counts(),
                                             bench.pressures(), u)
                        if now >= next_stall:
                            stall_end, next_stall = now + stall_s, next_stall + faults.stall_every_s
                            st["stalls"] += 1
                        if drop and rng.random() < drop:
                            st["dropped_out"] += 1
                        elif now < stall_end:
                            held.append(pkt)
                            st["delayed_states"] += 1
                        else:
                            while held:
                                self._send(held.popleft(), client)
                            self._send(pkt, client)
                            st["states_sent"] += 1
            finally:
                if gc_on:
                    gc.enable()
                if restore_cpus is not None:
                    import os

                    os.sched_setaffinity(0, restore_cpus)
        st["wall_s"] = time.perf_counter() - t0
        st["cpu_s"] = time.thread_time() - cpu0  # the serving thread's CPU time: most of wall_s when spinning
        st["pacing"] = f"spin (yield {yield_s * 1e6:g} [us])" if pacing == "spin" else "hybrid"
        st["scheduler"] = scheduler
        st["cpus"] = cpus
        st["notes"] = "; ".join(notes) or "none"
        st["stopped_by"] = sig.received or ("stop_event" if stop_event is not None and stop_event.is_set()
                                            else "duration")
        self.stats = st
        return st

    def _send(self, data: bytes, addr) -> None:
        try:
            self.sock.sendto(data, addr)
        except OSError:
            pass  # the client is gone or its buffer is full: the datagram is lost


def serve_virtual(port: int = DEFAULT_PORT, scenario_name: str = DEFAULT_SCENARIO, duration: float | None = None, *,
                  rate_hz: float | None = None, hold_ms: float = 50.0, faults: FaultInjection | None = None,
                  overrides: dict | None = None, sim=None, start_at_limits: bool = False,
                  rt_priority: int | None = None, pacing: str = "hybrid", yield_us: float = 100.0,
                  announce=print) -> dict:
    """Serve the virtual rig of ``scenario_name`` on 127.0.0.1:``port`` until ``duration`` [s]
    (None: until SIGINT/SIGTERM). ``sim``: the bench's sensor model
    (:class:`~hydroarm.rig.config.SimSection`); ``start_at_limits``: start at rest at the mechanical
    limits like the bench; ``pacing`` / ``yield_us``: how the rig waits (:meth:`VirtualRig.serve`).
    ``announce`` gets one line once the socket is bound (with the port, useful with ``port = 0``)
    and one line of counters at the end. Returns the counters."""
    from dataclasses import replace

    from hydroarm.rig.config import SimSection
    from hydroarm.sim import load_scenario

    scenario = load_scenario(scenario_name, overrides)
    sim = replace(sim or SimSection(), start_at_limits=bool(start_at_limits or (sim and sim.start_at_limits)))
    with VirtualRig(scenario, port=port, rate_hz=rate_hz, hold_s=hold_ms * 1e-3, sim=sim, faults=faults) as rig:
        check_rig_pacing(pacing, float(yield_us) * 1e-6, rig.period)
        f = rig.faults
        extra = (f"; faults: drop {f.drop:g}, stall {f.stall_ms:g} [ms] every {f.stall_every_s:g} [s]"
                 if f.active else "")
        announce(f"hydroarm rig virtual: serving {scenario.name} on udp://127.0.0.1:{rig.port} at "
                 f"{1.0 / rig.period:g} [Hz], hold {hold_ms:g} [ms], pacing {pacing}{extra}")
        st = rig.serve(duration, handle_signals=True, rt_priority=rt_priority, pacing=pacing,
                       yield_s=float(yield_us) * 1e-6)
        announce("hydroarm rig virtual: stopped (" + st["stopped_by"] + "): " +
                 ", ".join(f"{k} {v}" for k, v in st.items() if k != "stopped_by"))
        return st
