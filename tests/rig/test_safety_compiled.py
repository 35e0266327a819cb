"""The compiled safety checks (hydroarm.rig.safety.SafetyMonitor) against the same checks written
in plain Python floats (:class:`PlainMonitor` below): on random sequences of measurements, references
and commands around every limit, with asymmetric limits per joint, starts outside the soft limits
and non-finite values, both give the same command (bit for bit), the same reason (character for
character), the same limits in force and the same counts, sample after sample.
"""

import math

import numpy as np
import pytest
from hydroarm.control import Reference

from hydroarm.rig import SafetyLimits, SafetyMonitor
from hydroarm.rig.safety import START_MARGIN
from hydroarm.sim.step import unchecked_measurement


class PlainMonitor:
    """The monitor in plain Python floats: the reference the compiled checks must equal."""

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


def _limits(rng):
    lower = np.radians(rng.uniform(-60, -10, 3))
    upper = np.radians(rng.uniform(20, 140, 3))
    return SafetyLimits(lower=lower, upper=upper, velocity=rng.uniform(0.5, 3.0, 3),
                        pressure_max=float(rng.uniform(100e5, 200e5)), tracking_error=np.radians(rng.uniform(2, 30, 3)),
                        voltage_limit=float(rng.uniform(5, 15)), slew_limit=float(rng.uniform(500, 8000)))


def _sample(rng, lim, k, prev):
    """A measurement, a reference and a command around the limits: mostly inside, some past one.
    The angles either jump anywhere near the range or move by a fraction of a degree from
    ``prev`` (so a joint that started outside its soft range walks back in or out again)."""
    span = lim.upper - lim.lower
    if k == 0:  # half of the runs start with a joint outside its soft range, within the slack
        q = lim.lower + span * rng.uniform(0.1, 0.9, 3)
        if rng.random() < 0.5:
            j = rng.integers(3)
            q[j] = lim.upper[j] + rng.uniform(0, 0.95) * START_MARGIN if rng.random() < 0.5 else \
                lim.lower[j] - rng.uniform(0, 0.95) * START_MARGIN
    elif np.isfinite(prev).all() and rng.random() < 0.7:
        q = prev + rng.uniform(-0.6, 0.6, 3) * START_MARGIN
    else:
        q = lim.lower + span * rng.uniform(-0.08, 1.08, 3)
    qd = lim.velocity * rng.uniform(-1.1, 1.1, 3)
    p = lim.pressure_max * rng.uniform(0.1, 1.02, 6)
    q_d = q + lim.tracking_error * rng.uniform(-1.15, 1.15, 3)
    u = lim.voltage_limit * rng.uniform(-1.6, 1.6, 3)
    if rng.random() < 0.03:  # a non-finite value anywhere
        v = [q, qd, p, q_d, u][rng.integers(5)]
        v[rng.integers(len(v))] = [np.nan, np.inf, -np.inf][rng.integers(3)]
    m = unchecked_measurement(0.0, np.concatenate([q, qd, p]), True)
    return m, Reference(q_d, q_d * 0.0, q_d * 0.0) if np.isfinite(q_d).all() else _raw_reference(q_d), u


def _raw_reference(q_d):
    from hydroarm.sim.step import unchecked_reference

    return unchecked_reference(q_d, np.zeros(3), np.zeros(3))


def _same(plain, mon):
    assert mon.stats() == plain.stats()
    assert mon.clamped == plain.clamped and mon.slew_limited == plain.slew_limited
    assert np.array_equal(mon.u_prev, plain.u_prev, equal_nan=True)


@pytest.mark.parametrize("seed", range(6))
def test_compiled_checks_equal_the_plain_float_checks(seed):
    rng = np.random.default_rng(seed)
    breaches, shaped = set(), 0
    for _ in range(40):
        lim = _limits(rng)
        plain, mon = PlainMonitor(lim, 1e-3), SafetyMonitor(lim, 1e-3)
        q = None
        for k in range(60):
            m, ref, u = _sample(rng, lim, k, q)
            q = np.array(m.q)
            a, b = plain.check(m, ref, u), mon.check(m, ref, u)
            if a is None:
                assert b is None and mon.reason == plain.reason, (mon.reason, plain.reason)
                breaches.add(next(w for w in ("pressure", "below", "above", "velocity", "tracking")
                                  if w in plain.reason))
            else:
                assert b is not None and b.dtype == np.float64 and np.array_equal(a, b, equal_nan=True)
                shaped += not np.array_equal(a, u)
            assert plain._lo_now == mon._st[0:3].tolist() and plain._hi_now == mon._st[3:6].tolist()
            _same(plain, mon)
            # the two halves on their own, as the warm-up and the tests call them
            assert mon.check_measurement(m.q, m.qd, m.p, ref.q_d) == plain.check_measurement(m.q, m.qd, m.p, ref.q_d)
            assert np.array_equal(mon.shape_command(u), plain.shape_command(u), equal_nan=True)
            _same(plain, mon)
        plain.reset()
        mon.reset()
        _same(plain, mon)
        assert mon.reason is None
    assert shaped > 100
    assert breaches == {"below", "above", "velocity", "tracking", "pressure"}  # every kind was met


def test_a_start_outside_the_limits_follows_the_joint_inward_as_the_plain_checks():
    lim = SafetyLimits.default()
    plain, mon = PlainMonitor(lim, 1e-3), SafetyMonitor(lim, 1e-3)
    for deg1 in (120.0, 120.9, 119.0, 118.0, 116.0, 117.0, 114.0, 115.5):
        v = np.concatenate([[math.radians(deg1), 0.5, 0.7], np.zeros(3), np.full(6, 50e5)])
        m = unchecked_measurement(0.0, v, True)
        assert mon.check_measurement(m.q, m.qd, m.p, m.q) == plain.check_measurement(m.q, m.qd, m.p, m.q)
        assert plain._hi_now == mon._st[3:6].tolist()


def test_a_rehearsal_of_the_monitor_changes_nothing():
    """rehearse() between checks, with other values (one of them breaching), leaves every command,
    reason, limit in force and count of the same checks without it."""
    from hydroarm.rig.safety import SafetyLimits, SafetyMonitor

    limits = SafetyLimits.default()
    a, b = SafetyMonitor(limits, 1e-3), SafetyMonitor(limits, 1e-3)
    rng = np.random.default_rng(3)
    mid = 0.5 * (limits.lower + limits.upper)

    class M:
        def __init__(self, q, qd, p):
            self.q, self.qd, self.p = q, qd, p

    class R:
        def __init__(self, q_d):
            self.q_d = q_d

    b.rehearse(M(mid + 0.05, np.zeros(3), np.full(6, 1e6)), R(mid), np.full(3, 20.0))  # before the first check
    for k in range(300):
        q = mid + rng.normal(0, [0.02, 0.05, 0.03])
        m, r = M(q, rng.normal(0, [0.1, 0.3, 0.2], 3), rng.uniform(1e5, 1e7, 6)), R(q + rng.normal(0, 1e-3, 3))
        u = rng.normal(0, [3.0, 8.0, 5.0])
        big = M(q + 10.0 * (k % 2), np.full(3, 50.0), np.full(6, 1e9))  # breaches: must not stick
        b.rehearse(big, r, u * 10.0)
        ua, ub = a.check(m, r, u), b.check(m, r, u)
        assert (ua is None) == (ub is None) and a.reason == b.reason, k
        if ua is not None:
            assert np.array_equal(ua, ub), k
        assert np.array_equal(a._st, b._st), k
    assert a.stats() == b.stats() and a.stats()["slew_limited_samples"] > 0
