"""Fixed-rate pacing on absolute deadlines, and the timing statistics of a run.

:class:`Pacer` waits for deadline ``t0 + k·T`` (``time.perf_counter``): it sleeps until
``spin_s`` before the deadline (default 0.2 [ms], more than Linux's usual sleep overshoot) and
spins for the rest, so wake-ups land within a few microseconds of the deadline when the machine
is not overloaded (on Linux the thread's timer slack is cut to 1 [us] as well). Deadlines are
absolute, so lateness never accumulates into drift.

:class:`Pacing` names the three ways a loop can wait, by what they cost (:data:`PACING_MODES`):

- ``"sleep"``: the thread sleeps until the deadline and a read waits in the kernel; it shares
  the CPU and pays with late wake-ups (and a controller whose caches went cold meanwhile);
- ``"hybrid"``: sleep until ``spin_s`` before the deadline, then spin; reads busy-poll (CPU time
  of ``spin_s`` and the read's wait every period);
- ``"spin"``: a dedicated core: the loop thread is pinned to one CPU (``os.sched_setaffinity``),
  runs under SCHED_FIFO at ``rt_priority`` and with its memory locked (``mlockall``) where the
  OS allows, and busy-waits the whole period except a slice of ``yield_s`` it gives back each
  period. (Linux keeps 5 % of every second for ordinary tasks on a CPU a real-time thread
  holds: a thread that never sleeps loses one ~50 [ms] block a second; a slice every period
  lets those tasks run without it. The slice must be well above that 5 %: the kernel's own work
  on the loop's behalf is charged to the loop too, and a loop that gives back only 5 % still
  runs out of its budget near the end of some seconds and is stopped for milliseconds. Hence
  the default 100 [us] of 1 [ms], twice the reserve.) Costs one core.

:func:`engage_pacing` applies a mode to the calling thread and returns a :class:`PacingState`
that says what the OS granted, one line each, and which mode ran: spin falls back to hybrid
(with the reason) when no core can be given to the loop.

:func:`timing_summary` turns per-period records (wake lateness, compute time, missed flags) into
the figures the loop reports: period jitter, compute p50/p99/max, missed deadlines.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["PACING_MODES", "Pacer", "Pacing", "PacingState", "engage_pacing", "realtime_priority",
           "reduce_timer_slack", "rt_throttling", "timing_summary", "yield_shortfall"]

PACING_MODES = ("sleep", "hybrid", "spin")

_PR_SET_TIMERSLACK = 29  # linux/prctl.h


def reduce_timer_slack(ns: int = 1000) -> bool:
    """Linux: let this thread's sleeps end within ``ns`` of their deadline instead of the default
    50 [us] slack (prctl PR_SET_TIMERSLACK); best effort, False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(int(ns)), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def realtime_priority(priority: int | None) -> str:
    """Ask for the SCHED_FIFO real-time scheduler at ``priority`` (1–99) for this process; returns
    what was obtained ("SCHED_FIFO 50", or "normal (why)"). ``None``: leave the scheduler alone.
    The loop sleeps most of each period, so a real-time loop does not starve the machine."""
    if priority is None:
        return "normal"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        return f"SCHED_FIFO {int(priority)}"
    except (AttributeError, OSError, ValueError) as exc:
        return f"normal (SCHED_FIFO refused: {exc})"


class Pacer:
    """Deadlines ``t0 + k·period`` on ``time.perf_counter``; ``t0`` is set by :meth:`start`.

    ``spin_s``: busy-wait this long before each deadline (sleep before that); ``yield_s``: when
    the wait is all spin, sleep this long first if the deadline is further away than that plus
    ``_YIELD_GUARD_S`` (the ``"spin"`` mode's slice given back each period)."""

    _YIELD_GUARD_S = 1e-4  # [s] never start a yield closer than this to the deadline

    def __init__(self, period: float, spin_s: float = 2e-4, yield_s: float = 0.0) -> None:
        self.period = float(period)
        self.spin_s = float(spin_s)
        self.yield_s = float(yield_s)
        self.t0 = 0.0
        self.slack_reduced = reduce_timer_slack()

    def start(self, lead: float | None = None) -> float:
        """Set t0 = now + ``lead`` (default one period) and return it."""
        self.t0 = time.perf_counter() + (self.period if lead is None else lead)
        return self.t0

    def deadline(self, k: int) -> float:
        return self.t0 + k * self.period

    def wait(self, k: int, before=None, lead: float = 0.0) -> float:
        """Return at deadline k (at once if it is past); returns the wake time [s].

        ``before``: a function called once, ``lead`` [s] before the deadline, inside the spin (after
        the yield), when the wait reaches that point in time; the spin then goes on to the
        deadline. The loop rehearses its control step there, so that the step after the deadline
        finds its code and data in the caches."""
        target = self.t0 + k * self.period
        now = time.perf_counter()
        ahead = target - now - self.spin_s
        if ahead > 0.0:
            time.sleep(ahead)
        elif self.yield_s > 0.0 and target - now > self.yield_s + self._YIELD_GUARD_S:
            time.sleep(self.yield_s)
        if before is not None:
            t_before = target - lead
            now = time.perf_counter()
            if now < t_before:
                while now < t_before:
                    now = time.perf_counter()
                before()
        now = time.perf_counter()
        while now < target:
            now = time.perf_counter()
        return now

    def periods_behind(self, k: int, now: float | None = None) -> int:
        """How many whole periods deadline k lies in the past (0 when on time)."""
        now = time.perf_counter() if now is None else now
        return max(0, int((now - self.deadline(k)) // self.period))


@dataclass(frozen=True)
class Pacing:
    """How the loop waits (module docstring): ``mode`` one of :data:`PACING_MODES`; ``spin_s``
    the hybrid mode's spin before each deadline [s]; ``yield_s`` the spin mode's slice given back
    each period [s]; ``cpu`` the CPU the spin mode pins the loop to (-1: the last one this process
    may use); ``rt_priority`` the spin mode's SCHED_FIFO priority (0: the normal scheduler);
    ``lock_memory``: the spin mode locks the process's memory (no page faults in the loop);
    ``rehearse_s``: how long before each deadline the loop rehearses its control step inside the
    wait (0: never; :meth:`Pacer.wait`, :func:`hydroarm.rig.run_loop`)."""

    mode: str = "hybrid"
    spin_s: float = 2e-4
    yield_s: float = 1e-4
    cpu: int = -1
    rt_priority: int = 0
    lock_memory: bool = True
    rehearse_s: float = 0.0

    def __post_init__(self) -> None:
        from hydroarm.errors import ParameterError

        if self.mode not in PACING_MODES:
            raise ParameterError(f"pacing mode {self.mode!r} is not one of {', '.join(PACING_MODES)}")
        for name in ("spin_s", "yield_s", "rehearse_s"):
            v = float(getattr(self, name))
            if not (np.isfinite(v) and v >= 0.0):
                raise ParameterError(f"Pacing.{name} must be finite and >= 0 [s], got {v!r}")
        if not 0 <= int(self.rt_priority) <= 99:
            raise ParameterError(f"Pacing.rt_priority must be 0 (normal) or 1..99, got {self.rt_priority!r}")

    def pacer(self, period: float) -> Pacer:
        """The :class:`Pacer` of this mode at ``period`` [s]."""
        if self.mode == "sleep":
            return Pacer(period, spin_s=0.0)
        if self.mode == "spin":
            return Pacer(period, spin_s=period, yield_s=self.yield_s)
        return Pacer(period, spin_s=self.spin_s)

    @property
    def busy_read(self) -> bool:
        """Whether a read waits for its sample by polling (hybrid, spin) or in the kernel (sleep)."""
        return self.mode != "sleep"


_MCL_CURRENT, _MCL_FUTURE = 1, 2  # sys/mman.h


def _libc():
    import ctypes

    return ctypes, ctypes.CDLL(None, use_errno=True)


def _lock_memory() -> str | None:
    """mlockall(MCL_CURRENT | MCL_FUTURE); None when done, else why not. Only with an unlimited
    RLIMIT_MEMLOCK or as root: locking future pages under a finite limit would make later
    allocations fail instead of fault."""
    if not sys.platform.startswith("linux"):
        return f"memory lock not available on {sys.platform}"
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
        if soft != resource.RLIM_INFINITY and os.geteuid() != 0:
            return (f"memory not locked: RLIMIT_MEMLOCK is {soft / 2**20:g} [MiB] "
                    "(`ulimit -l unlimited` or CAP_IPC_LOCK allow it)")
        ctypes, libc = _libc()
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
            return f"memory lock refused: {os.strerror(ctypes.get_errno())}"
    except (OSError, AttributeError, ImportError) as exc:
        return f"memory lock refused: {exc}"
    return None


def _unlock_memory() -> None:
    try:
        _libc()[1].munlockall()
    except (OSError, AttributeError):
        pass


@dataclass
class PacingState:
    """What :func:`engage_pacing` obtained; :meth:`restore` undoes it."""

    requested: str
    mode: str
    cpu: int | None = None
    scheduler: str = "normal"
    memory_locked: bool = False
    notes: list = field(default_factory=list)  # one line each: what the OS refused
    fallback: str = ""  # why a lesser mode than the one requested ran
    _affinity: set | None = None
    _sched: tuple | None = None
    _locked: bool = False

    def restore(self) -> None:
        if self._sched is not None:
            try:
                os.sched_setscheduler(0, self._sched[0], os.sched_param(self._sched[1]))
            except (AttributeError, OSError):
                pass
            self._sched = None
        if self._locked:
            _unlock_memory()
            self._locked = False
        if self._affinity is not None:
            try:
                os.sched_setaffinity(0, self._affinity)
            except OSError:
                pass
            self._affinity = None

    def to_dict(self) -> dict:
        return {"requested": self.requested, "mode": self.mode, "cpu": self.cpu, "scheduler": self.scheduler,
                "memory_locked": self.memory_locked, "notes": list(self.notes), "fallback": self.fallback}

    def describe(self) -> str:
        """One line: the mode that ran and what it got, e.g. ``spin (CPU 1, SCHED_FIFO 50, memory
        locked)`` or ``hybrid instead of spin: …``."""
        got = []
        if self.cpu is not None:
            got.append(f"CPU {self.cpu}")
        got.append(self.scheduler)
        if self.memory_locked:
            got.append("memory locked")
        head = f"{self.mode} ({', '.join(got)})"
        if self.fallback:
            head += f" instead of {self.requested}: {self.fallback}"
        return "; ".join([head, *self.notes])


def _rt_budget(sysctl: str) -> tuple[int, int] | None:
    try:
        with open(os.path.join(sysctl, "sched_rt_runtime_us")) as f:
            runtime = int(f.read())
        with open(os.path.join(sysctl, "sched_rt_period_us")) as f:
            period = int(f.read())
    except (OSError, ValueError):
        return None
    if runtime < 0 or runtime >= period:
        return None
    return runtime, period


def rt_throttling(sysctl: str = "/proc/sys/kernel") -> str | None:
    """Linux's real-time throttling in words (``"sched_rt_runtime_us = 950000 of 1000000"``), or
    None when it is off (``-1``) or not known: a SCHED_FIFO thread that never sleeps is stopped
    for the rest of each ``sched_rt_period_us`` once it has run ``sched_rt_runtime_us`` of it."""
    budget = _rt_budget(sysctl)
    return None if budget is None else f"sched_rt_runtime_us = {budget[0]} of {budget[1]}"


#: the spin mode's yield should give back at least this many times the share of each period that
#: real-time throttling keeps (on this project's VM, 50 [us] of 1 [ms] — 1× — let the loop run out
#: of its budget and be stopped for 1.5–7 [ms] once a second in about half the runs; 100 [us] — 2× —
#: never did in the runs that followed: docs/rig.md, "Pacing")
YIELD_OVER_RESERVE = 2.0


def yield_shortfall(yield_s: float, period: float, sysctl: str = "/proc/sys/kernel", *,
                    setting: str = "pacing.yield_us", who: str = "the loop") -> str | None:
    """Why a spin loop's ``yield_s`` per ``period`` [s] is too small a slice under Linux's
    real-time throttling (less than :data:`YIELD_OVER_RESERVE` times the share it keeps), or None
    (enough, no yield at all — a separate case — or no throttling). ``setting`` and ``who`` name
    the setting and the spinning process in the message."""
    budget = _rt_budget(sysctl)
    if budget is None or yield_s <= 0.0 or not period > 0.0:
        return None
    reserve = 1.0 - budget[0] / budget[1]
    need = YIELD_OVER_RESERVE * reserve * period
    if yield_s >= need * (1.0 - 1e-9):
        return None
    return (f"{setting} = {yield_s * 1e6:g} gives back {100.0 * yield_s / period:.1f} % of each "
            f"{period * 1e3:g} [ms] period, too little above the {100.0 * reserve:.1f} % real-time throttling "
            f"keeps (sched_rt_runtime_us = {budget[0]} of {budget[1]}): with the kernel's work charged to it "
            f"{who} can run out of its budget and stop for milliseconds about once a second; "
            f"give back {need * 1e6:.0f} [us] or more")


def _current_sched():
    try:
        return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    except (AttributeError, OSError):
        return None


def engage_pacing(pacing: Pacing, rt_priority: int | None = None, period: float | None = None) -> PacingState:
    """Apply ``pacing`` to the calling thread (module docstring). ``rt_priority`` (1–99)
    asks for SCHED_FIFO in any mode (``--rt-priority``); else the spin mode's own
    ``pacing.rt_priority`` applies. Refusals are notes; spin falls back to hybrid when no CPU
    can be given to the loop (fewer than two usable CPUs, the CPU not usable, affinity refused).
    ``period`` [s]: the loop's period, to check the spin mode's yield against real-time
    throttling (:func:`yield_shortfall`; a note when it is too small)."""
    st = PacingState(requested=pacing.mode, mode=pacing.mode)
    if pacing.mode == "spin":
        try:
            allowed = os.sched_getaffinity(0)
        except (AttributeError, OSError) as exc:
            allowed = None
            st.fallback = f"CPU affinity is not available here ({exc})"
        if allowed is not None:
            cpu = max(allowed) if pacing.cpu < 0 else pacing.cpu
            if len(allowed) < 2:
                st.fallback = (f"spinning needs a CPU of its own and one for the rest; this process may use "
                               f"{len(allowed)} ({sorted(allowed)})")
            elif cpu not in allowed:
                st.fallback = f"pacing.cpu = {cpu} is not among the CPUs this process may use {sorted(allowed)}"
            else:
                try:
                    os.sched_setaffinity(0, {cpu})
                    st._affinity, st.cpu = set(allowed), cpu
                except OSError as exc:
                    st.fallback = f"CPU affinity to CPU {cpu} refused: {exc.strerror or exc}"
        if st.fallback:
            st.mode = "hybrid"
    prio = rt_priority if rt_priority else (pacing.rt_priority if st.mode == "spin" else 0)
    if prio:
        before = _current_sched()
        got = realtime_priority(prio)
        if got.startswith("SCHED_FIFO"):
            st._sched = before
            st.scheduler = got
        else:
            st.notes.append(got.replace("normal (", "").rstrip(")"))
        if st._sched is not None and st.mode == "spin" and pacing.yield_s == 0.0:
            throttle = rt_throttling()
            if throttle is not None:
                st.notes.append(f"SCHED_FIFO without a yield (pacing.yield_us = 0) under real-time throttling "
                                f"({throttle}): the loop loses one block of ~50 [ms] a second")
        elif st._sched is not None and st.mode == "spin" and period is not None:
            short = yield_shortfall(pacing.yield_s, period)
            if short is not None:
                st.notes.append(short)
    if st.mode == "spin" and pacing.lock_memory:
        why = _lock_memory()
        if why is None:
            st.memory_locked = st._locked = True
        else:
            st.notes.append(why)
    return st


def _pct(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q)) if a.size else float("nan")


def timing_summary(period: float, wake: np.ndarray, late: np.ndarray, compute: np.ndarray,
                   cycle: np.ndarray, missed: int, periods: int) -> dict:
    """Timing figures [us] and missed deadlines of a run.

    ``wake``: wake-up times [s] of the executed periods; ``late``: wake − deadline [s];
    ``compute``: controller + safety time [s]; ``cycle``: read → write done [s];
    ``missed``: periods whose command was not written before the next deadline (skipped ones
    included); ``periods``: periods elapsed.
    """
    us = 1e6
    d = np.diff(wake) - period if wake.size > 1 else np.zeros(0)
    return {
        "periods": int(periods),
        "period_us": period * us,
        "period_jitter_std_us": float(np.std(d) * us) if d.size else float("nan"),
        "period_jitter_max_us": float(np.max(np.abs(d)) * us) if d.size else float("nan"),
        "wake_late_p50_us": _pct(late, 50) * us,
        "wake_late_p99_us": _pct(late, 99) * us,
        "wake_late_max_us": float(np.max(late) * us) if late.size else float("nan"),
        "compute_p50_us": _pct(compute, 50) * us,
        "compute_p99_us": _pct(compute, 99) * us,
        "compute_max_us": float(np.max(compute) * us) if compute.size else float("nan"),
        "cycle_p50_us": _pct(cycle, 50) * us,
        "cycle_p99_us": _pct(cycle, 99) * us,
        "cycle_max_us": float(np.max(cycle) * us) if cycle.size else float("nan"),
        "missed_deadlines": int(missed),
        "missed_deadlines_pct": 100.0 * missed / periods if periods else 0.0,
    }
