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
from numba import njit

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


#: ``lim`` of the compiled check: soft limits, |q̇| and |q − q_d| limits per joint, then scalars.
L_LO, L_HI, L_V, L_E = 0, 3, 6, 9
L_PMAX, L_ULIM, L_DU, L_MARGIN = 12, 13, 14, 15
#: ``st`` of the compiled check: limits in force (set on the first sample), the last command let
#: through, the counts of clamped and rate-limited samples, whether the first sample was seen.
S_LO, S_HI, S_U = 0, 3, 6
S_CLAMPED, S_SLEWED, S_STARTED = 9, 10, 11
N_ST = 12
#: Codes of a breach (:func:`_check_measurement`): 1 + 3·kind + joint, kinds in this order; then
#: the pressure.
_BELOW, _ABOVE, _VELOCITY, _TRACKING = range(4)
_PRESSURE = 1 + 3 * 4


@njit(cache=True)
def _lesser(a, b):
    """``min(a, b)`` of Python: ``b`` only when ``b < a``."""
    return b if b < a else a


@njit(cache=True)
def _greater(a, b):
    """``max(a, b)`` of Python: ``b`` only when ``b > a``."""
    return b if b > a else a


@njit(cache=True)
def _check_measurement(q, qd, p, q_d, lim, st):
    """The first breached limit (module docstring) as a code (0: none); the limits in force
    ``st`` follow a joint that started outside inward. Scalar IEEE arithmetic and comparisons in
    the order of the plain-float formulation, so NaN or a breach goes the same way."""
    m = lim[L_MARGIN]
    if st[S_STARTED] == 0.0:  # first sample: a joint outside its soft range may come back in from there
        for j in range(3):
            st[S_LO + j] = _lesser(lim[L_LO + j], q[j] - m)
            st[S_HI + j] = _greater(lim[L_HI + j], q[j] + m)
        st[S_STARTED] = 1.0
    for j in range(3):
        x = q[j]
        lo, hi = st[S_LO + j], st[S_HI + j]
        if x < lo:
            return 1 + 3 * _BELOW + j
        if x > hi:
            return 1 + 3 * _ABOVE + j
        if lo < lim[L_LO + j]:  # ratchet inward
            st[S_LO + j] = _lesser(lim[L_LO + j], _greater(lo, x - m))
        if hi > lim[L_HI + j]:
            st[S_HI + j] = _greater(lim[L_HI + j], _lesser(hi, x + m))
        if abs(qd[j]) > lim[L_V + j]:
            return 1 + 3 * _VELOCITY + j
        if abs(x - q_d[j]) > lim[L_E + j]:
            return 1 + 3 * _TRACKING + j
    pmax = p[0]
    for i in range(1, p.shape[0]):
        pmax = _greater(pmax, p[i])
    if pmax > lim[L_PMAX]:
        return _PRESSURE
    return 0


@njit(cache=True)
def _shape_command(u, lim, st, out):
    """Clamp to ±voltage_limit, then rate-limit to ``du`` per period from the last command let
    through, into ``out``; counts the clamped and rate-limited samples in ``st``."""
    ulim, du = lim[L_ULIM], lim[L_DU]
    clamped = slewed = False
    for i in range(3):
        x, x0 = u[i], st[S_U + i]
        if x > ulim:
            x, clamped = ulim, True
        elif x < -ulim:
            x, clamped = -ulim, True
        if x - x0 > du:
            x, slewed = x0 + du, True
        elif x0 - x > du:
            x, slewed = x0 - du, True
        out[i] = x
    for i in range(3):
        st[S_U + i] = out[i]
    if clamped:
        st[S_CLAMPED] += 1.0
    if slewed:
        st[S_SLEWED] += 1.0


@njit(cache=True)
def _check(q, qd, p, q_d, u, lim, st, out):
    """:func:`_check_measurement`, then (no breach) :func:`_shape_command`: one period's check."""
    code = _check_measurement(q, qd, p, q_d, lim, st)
    if code == 0:
        _shape_command(u, lim, st, out)
    return code


class SafetyMonitor:
    """Checks one period: :meth:`check` returns the command to send, or sets :attr:`reason`.

    The checks are compiled (:func:`_check`, one call a period, state in one array); a breach's
    reason is written here from the values that breached."""

    def __init__(self, limits: SafetyLimits, period: float) -> None:
        self.limits = limits
        self.period = float(period)
        self._du = limits.slew_limit * self.period  # [V] largest change per period
        self._lo, self._hi = limits.lower.tolist(), limits.upper.tolist()
        self._vmax, self._emax = limits.velocity.tolist(), limits.tracking_error.tolist()
        self._lim = np.concatenate([limits.lower, limits.upper, limits.velocity, limits.tracking_error,
                                    [limits.pressure_max, limits.voltage_limit, self._du, START_MARGIN]])
        self._st = np.zeros(N_ST)
        self._out = np.zeros(3)
        self._saved, self._spare = np.zeros(N_ST), np.zeros(3)  # for rehearse
        self.reset()

    def reset(self) -> None:
        self.reason: str | None = None
        self._st[:] = 0.0  # limits in force unset, last command 0 V, no sample clamped or slewed

    @property
    def slew_limited(self) -> int:
        """Samples whose command was rate-limited."""
        return int(self._st[S_SLEWED])

    @property
    def clamped(self) -> int:
        """Samples whose command was clamped to ±voltage_limit."""
        return int(self._st[S_CLAMPED])

    def _reason(self, code: int, q, qd, p, q_d) -> str:
        deg = math.degrees
        if code == _PRESSURE:
            pmax = max(p.tolist())
            i = int(np.argmax(p))
            return (f"safety: chamber P{i % 2 + 1}_{i // 2 + 1} pressure {pmax / 1e5:.1f} [bar] above its limit "
                    f"{self.limits.pressure_max / 1e5:.4g} [bar]")
        kind, j = divmod(code - 1, 3)
        if kind == _BELOW:
            return (f"safety: joint {j + 1} angle {deg(float(q[j])):.2f} [deg] below its soft limit "
                    f"{deg(float(self._st[S_LO + j])):.4g} [deg]")
        if kind == _ABOVE:
            return (f"safety: joint {j + 1} angle {deg(float(q[j])):.2f} [deg] above its soft limit "
                    f"{deg(float(self._st[S_HI + j])):.4g} [deg]")
        if kind == _VELOCITY:
            return (f"safety: joint {j + 1} velocity {float(qd[j]):.3f} [rad/s] past its limit "
                    f"±{self._vmax[j]:.4g} [rad/s]")
        return (f"safety: joint {j + 1} tracking error {deg(float(q[j]) - float(q_d[j])):.2f} [deg] past its limit "
                f"±{deg(self._emax[j]):.4g} [deg]")

    def check_measurement(self, q, qd, p, q_d) -> str | None:
        """The first breached limit for this sample, or None."""
        q, qd, p, q_d = (np.asarray(a, dtype=np.float64) for a in (q, qd, p, q_d))
        code = _check_measurement(q, qd, p, q_d, self._lim, self._st)
        return None if code == 0 else self._reason(code, q, qd, p, q_d)

    def shape_command(self, u: np.ndarray) -> np.ndarray:
        """Clamp to ±voltage_limit, then rate-limit to slew_limit; remembers the result."""
        _shape_command(np.asarray(u, dtype=np.float64), self._lim, self._st, self._out)
        return self._out.copy()

    @property
    def u_prev(self) -> np.ndarray:
        """The last command let through [V]."""
        return self._st[S_U:S_U + 3].copy()

    def check(self, m, ref, u) -> np.ndarray | None:
        """The safe-to-send command for measurement ``m`` and reference ``ref``, or None with
        :attr:`reason` set when a limit is breached."""
        if type(u) is not np.ndarray or u.dtype != np.float64:
            u = np.asarray(u, dtype=np.float64)
        code = _check(m.q, m.qd, m.p, ref.q_d, u, self._lim, self._st, self._out)
        if code:
            self.reason = self._reason(code, m.q, m.qd, m.p, ref.q_d)
            return None
        return self._out.copy()

    def rehearse(self, m, ref, u) -> None:
        """:meth:`check` with the monitor's state put back after it: nothing changes but the CPU's
        caches (a real-time loop runs it just before its deadline)."""
        saved = self._saved
        saved[...] = self._st
        _check(m.q, m.qd, m.p, ref.q_d, u, self._lim, self._st, self._spare)
        self._st[...] = saved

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
