"""The loop's safety monitor and watchdog: every breach stops the run safely, with the reason.

:class:`SafetyMonitor` checks each measurement and command against :class:`SafetyLimits`:

- soft joint limits (inside the mechanical end stops), joint velocity, chamber pressure and
  tracking error |q − q_d| stop the run. A joint that starts outside its soft range (the bench
  starts at its mechanical limits, Sec. 5) may move back in: its limit starts ``START_MARGIN``
  (1°) beyond the first measured angle and follows the joint inward, never outward, until it is
  the soft limit again;
- the command is clamped to ±``voltage_limit`` and rate-limited to ``slew_limit`` [V/s] (a
  sliding-mode controller chatters by design, so a fast command is shaped, not a reason to stop;
  the number of shaped samples is reported).

:class:`Watchdog` stops the run when the rig brings no fresh measurement for ``stale_periods``
periods in a row, or the compute is late (past its period) ``late_periods`` times in a row, or
the loop stalls for that many periods at once. During its first ``grace_periods`` (the rig
TOML's ``safety.watchdog_grace_s``) it counts but does not stop: a virtual machine can stall a
just-started loop for tens of milliseconds. A run of stale or late periods that goes on past the
grace period stops the run at once if it is already past its bound.

Reasons are one line with the values and units, e.g.
``safety: joint 2 angle 115.3 [deg] above its soft limit 115 [deg]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydroarm.errors import ParameterError

__all__ = ["START_MARGIN", "SafetyLimits", "SafetyMonitor", "Watchdog"]

START_MARGIN = math.radians(1.0)  # [rad] slack beyond a start outside the soft limits


def _vec3(name: str, value, positive: bool = False) -> np.ndarray:
    a = np.array(value, dtype=np.float64).reshape(-1)
    if a.size == 1:
        a = np.repeat(a, 3)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or (positive and np.any(a <= 0.0)):
        need = "3 positive finite values" if positive else "3 finite values"
        raise ParameterError(f"SafetyLimits.{name} needs {need}, got {value!r}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class SafetyLimits:
    """Limits in SI units (``from_section`` converts a rig TOML's ``[safety]``)."""

    lower: np.ndarray  # [rad] soft joint limits
    upper: np.ndarray  # [rad]
    velocity: np.ndarray  # [rad/s] |q̇| limit per joint
    pressure_max: float  # [Pa] any chamber above stops
    tracking_error: np.ndarray  # [rad] |q − q_d| limit per joint
    voltage_limit: float = 15.0  # [V] clamp
    slew_limit: float = 5000.0  # [V/s] rate limit
    watchdog_periods: int = 50  # [periods] without a fresh measurement
    late_periods: int = 20  # [periods] of consecutive late computes
    watchdog_grace: float = 0.5  # [s] at the start: the watchdog counts, does not stop

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "lower", _vec3("lower", self.lower))
        put(self, "upper", _vec3("upper", self.upper))
        put(self, "velocity", _vec3("velocity", self.velocity, positive=True))
        put(self, "tracking_error", _vec3("tracking_error", self.tracking_error, positive=True))
        if np.any(self.lower >= self.upper):
            raise ParameterError(f"SafetyLimits: need lower < upper, got lower={self.lower} upper={self.upper} [rad]")
        for name in ("pressure_max", "voltage_limit", "slew_limit"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise ParameterError(f"SafetyLimits.{name} must be finite and > 0, got {v!r}")
            put(self, name, v)
        g = float(self.watchdog_grace)
        if not (math.isfinite(g) and g >= 0.0):
            raise ParameterError(f"SafetyLimits.watchdog_grace must be finite and >= 0 [s], got {g!r}")
        put(self, "watchdog_grace", g)
        for name in ("watchdog_periods", "late_periods"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ParameterError(f"SafetyLimits.{name} must be an integer >= 1, got {v!r}")
            put(self, name, int(v))

    @classmethod
    def from_section(cls, s) -> SafetyLimits:
        """From a :class:`~hydroarm.rig.config.SafetySection` (degrees, bar)."""
        return cls(lower=np.radians(s.soft_lower_deg), upper=np.radians(s.soft_upper_deg),
                   velocity=s.velocity_limit_rad_s, pressure_max=s.pressure_limit_bar * 1e5,
                   tracking_error=np.radians(s.tracking_error_limit_deg), voltage_limit=s.voltage_limit_v,
                   slew_limit=s.slew_limit_v_per_s, watchdog_periods=s.watchdog_periods,
                   late_periods=s.late_periods, watchdog_grace=s.watchdog_grace_s)

    @classmethod
    def default(cls) -> SafetyLimits:
        from hydroarm.rig.config import SafetySection

        return cls.from_section(SafetySection())


class SafetyMonitor:
    """Checks one period: :meth:`check` returns the command to send, or sets :attr:`reason`."""

    def __init__(self, limits: SafetyLimits, period: float) -> None:
        self.limits = limits
        self.period = float(period)
        self._du = limits.slew_limit * self.period  # [V] largest change per period
        self._lo, self._hi = limits.lower.tolist(), limits.upper.tolist()
        self._vmax, self._emax = limits.velocity.tolist(), limits.tracking_error.tolist()
        self.reset()

    def reset(self) -> None:
        self.reason: str | None = None
        self._lo_now: list[float] | None = None  # limits in force (wider than soft at a start outside)
        self._hi_now: list[float] | None = None
        self._u_prev = [0.0, 0.0, 0.0]
        self.slew_limited = 0  # samples whose command was rate-limited
        self.clamped = 0  # samples whose command was clamped to ±voltage_limit

    def check_measurement(self, q, qd, p, q_d) -> str | None:
        """The first breached limit for this sample, or None (plain floats: ~3 [us])."""
        deg = math.degrees
        ql, vl, dl = q.tolist(), qd.tolist(), q_d.tolist()
        el = [a - b for a, b in zip(ql, dl, strict=True)]
        lo, hi = self._lo_now, self._hi_now
        if lo is None:  # first sample: a joint outside its soft range may come back in from there
            lo = self._lo_now = [min(a, b - START_MARGIN) for a, b in zip(self._lo, ql, strict=True)]
            hi = self._hi_now = [max(a, b + START_MARGIN) for a, b in zip(self._hi, ql, strict=True)]
        for j in range(3):
            x = ql[j]
            if x < lo[j]:
                return (f"safety: joint {j + 1} angle {deg(x):.2f} [deg] below its soft limit "
                        f"{deg(lo[j]):.4g} [deg]")
            if x > hi[j]:
                return (f"safety: joint {j + 1} angle {deg(x):.2f} [deg] above its soft limit "
                        f"{deg(hi[j]):.4g} [deg]")
            if lo[j] < self._lo[j]:  # ratchet inward
                lo[j] = min(self._lo[j], max(lo[j], x - START_MARGIN))
            if hi[j] > self._hi[j]:
                hi[j] = max(self._hi[j], min(hi[j], x + START_MARGIN))
            if abs(vl[j]) > self._vmax[j]:
                return (f"safety: joint {j + 1} velocity {vl[j]:.3f} [rad/s] past its limit "
                        f"±{self._vmax[j]:.4g} [rad/s]")
            if abs(el[j]) > self._emax[j]:
                return (f"safety: joint {j + 1} tracking error {deg(el[j]):.2f} [deg] past its limit "
                        f"±{deg(self._emax[j]):.4g} [deg]")
        pmax = max(p.tolist())
        if pmax > self.limits.pressure_max:
            i = int(np.argmax(p))
            return (f"safety: chamber P{i % 2 + 1}_{i // 2 + 1} pressure {pmax / 1e5:.1f} [bar] above its limit "
                    f"{self.limits.pressure_max / 1e5:.4g} [bar]")
        return None

    def shape_command(self, u: np.ndarray) -> np.ndarray:
        """Clamp to ±voltage_limit, then rate-limit to slew_limit; remembers the result (plain
        floats: ~2 [us])."""
        lim, du = self.limits.voltage_limit, self._du
        out = []
        clamped = slewed = False
        for x, x0 in zip(u.tolist(), self._u_prev, strict=True):
            if x > lim:
                x, clamped = lim, True
            elif x < -lim:
                x, clamped = -lim, True
            if x - x0 > du:
                x, slewed = x0 + du, True
            elif x0 - x > du:
                x, slewed = x0 - du, True
            out.append(x)
        self.clamped += clamped
        self.slew_limited += slewed
        self._u_prev = out
        return np.array(out)

    @property
    def u_prev(self) -> np.ndarray:
        """The last command let through [V]."""
        return np.array(self._u_prev)

    def check(self, m, ref, u) -> np.ndarray | None:
        """The safe-to-send command for measurement ``m`` and reference ``ref``, or None with
        :attr:`reason` set when a limit is breached."""
        why = self.check_measurement(m.q, m.qd, m.p, ref.q_d)
        if why is not None:
            self.reason = why
            return None
        return self.shape_command(np.asarray(u, dtype=np.float64))

    def stats(self) -> dict:
        return {"slew_limited_samples": self.slew_limited, "clamped_samples": self.clamped}


class Watchdog:
    """Counts stale measurements and late computes; :meth:`update` returns a reason to stop."""

    def __init__(self, period: float, stale_periods: int, late_periods: int, grace_periods: int = 0) -> None:
        self.period = float(period)
        self.stale_periods = int(stale_periods)
        self.late_periods = int(late_periods)
        self.grace_periods = int(grace_periods)
        self.elapsed = 0  # periods seen, skipped ones included
        self.grace_trips = 0  # periods in the grace time that would have stopped the run
        self.stale_run = 0
        self.late_run = 0
        self.stale_total = 0
        self.late_total = 0
        self.max_stale_run = 0
        self.max_late_run = 0

    def update(self, fresh: bool, late: bool, skipped: int = 0) -> str | None:
        """One period: ``fresh`` measurement? compute ``late``? ``skipped`` periods before it
        (a stall). Returns the reason to stop, or None (always None in the grace periods)."""
        self.elapsed += 1 + skipped
        why = self._update(fresh, late, skipped)
        if why is not None and self.elapsed <= self.grace_periods:
            self.grace_trips += 1
            return None
        return why

    def _update(self, fresh: bool, late: bool, skipped: int) -> str | None:
        ms = self.period * 1e3
        why = None
        if skipped >= self.stale_periods:
            why = (f"watchdog: the loop stalled for {skipped} periods ({skipped * ms:.1f} [ms]); "
                   f"bound {self.stale_periods} periods")
        if fresh:
            self.stale_run = 0
        else:
            self.stale_run += 1 + skipped
            self.stale_total += 1
            self.max_stale_run = max(self.max_stale_run, self.stale_run)
            if why is None and self.stale_run >= self.stale_periods:
                why = (f"watchdog: no fresh measurement for {self.stale_run} periods "
                       f"({self.stale_run * ms:.1f} [ms]); bound {self.stale_periods} periods")
        if late:
            self.late_run += 1
            self.late_total += 1
            self.max_late_run = max(self.max_late_run, self.late_run)
            if why is None and self.late_run >= self.late_periods:
                why = (f"watchdog: compute late for {self.late_run} consecutive periods "
                       f"(period {ms:.3g} [ms]); bound {self.late_periods} periods")
        else:
            self.late_run = 0
        return why

    def stats(self) -> dict:
        return {"stale_reads": self.stale_total, "max_consecutive_stale": self.max_stale_run,
                "late_computes": self.late_total, "max_consecutive_late": self.max_late_run,
                "stale_bound_periods": self.stale_periods, "late_bound_periods": self.late_periods,
                "grace_periods": self.grace_periods, "grace_trips": self.grace_trips}
