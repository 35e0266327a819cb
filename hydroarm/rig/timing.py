"""Fixed-rate pacing on absolute deadlines, and the timing statistics of a run.

:class:`Pacer` waits for deadline ``t0 + k·T`` (``time.perf_counter``): it sleeps until
``spin_s`` before the deadline (default 0.2 [ms], more than Linux's usual sleep overshoot) and
spins for the rest, so wake-ups land within a few microseconds of the deadline when the machine
is not overloaded (on Linux the thread's timer slack is cut to 1 [us] as well). Deadlines are
absolute, so lateness never accumulates into drift.

:func:`timing_summary` turns per-period records (wake lateness, compute time, missed flags) into
the figures the loop reports: period jitter, compute p50/p99/max, missed deadlines.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

__all__ = ["Pacer", "realtime_priority", "reduce_timer_slack", "timing_summary"]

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
    """Deadlines ``t0 + k·period`` on ``time.perf_counter``; ``t0`` is set by :meth:`start`."""

    def __init__(self, period: float, spin_s: float = 2e-4) -> None:
        self.period = float(period)
        self.spin_s = float(spin_s)
        self.t0 = 0.0
        self.slack_reduced = reduce_timer_slack()

    def start(self, lead: float | None = None) -> float:
        """Set t0 = now + ``lead`` (default one period) and return it."""
        self.t0 = time.perf_counter() + (self.period if lead is None else lead)
        return self.t0

    def deadline(self, k: int) -> float:
        return self.t0 + k * self.period

    def wait(self, k: int) -> float:
        """Return at deadline k (at once if it is past); returns the wake time [s]."""
        target = self.t0 + k * self.period
        now = time.perf_counter()
        ahead = target - now - self.spin_s
        if ahead > 0.0:
            time.sleep(ahead)
        now = time.perf_counter()
        while now < target:
            now = time.perf_counter()
        return now

    def periods_behind(self, k: int, now: float | None = None) -> int:
        """How many whole periods deadline k lies in the past (0 when on time)."""
        now = time.perf_counter() if now is None else now
        return max(0, int((now - self.deadline(k)) // self.period))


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
