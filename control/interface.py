"""The controller interface shared by the simulator and the rig loop.

A :class:`Controller` turns a :class:`Measurement` and a :class:`Reference` into a
:class:`Command` once per control period ``dt``. The three records are frozen dataclasses whose
arrays are private read-only float64 copies, validated on construction: a wrong shape or a
non-finite entry raises :class:`~hydroarm.errors.MeasurementError` with a one-line message that
names the field. The check is one pass of ``math.isfinite`` over the 12–13 floats (cheaper than
a numpy ufunc call at this size; about 3 [us] per record with the copies), so it fits a 1 kHz
loop; the offending field is only searched for when the check fails.

Conventions (docs/architecture.md): joint order ``[q1 base yaw, q2 shoulder, q3 elbow]``;
pressures flattened as ``[P1_1, P2_1, P1_2, P2_2, P1_3, P2_3]`` [Pa]; valve commands [V].
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, fields

import numpy as np

from hydroarm.errors import MeasurementError, ParameterError, SimulationDiverged

__all__ = ["DIAGNOSTIC_FIELDS", "Command", "Controller", "Diagnostics", "Measurement", "Reference"]


_F64 = np.float64
_isfinite = math.isfinite


def _zeros3(dtype) -> np.ndarray:
    a = np.zeros(3, dtype=dtype)
    a.setflags(write=False)
    return a


_ZERO3 = _zeros3(np.float64)  # shared read-only defaults: immutable, so sharing is safe
_FALSE3 = _zeros3(np.bool_)


def _field_error(owner: str, named: dict[str, tuple[object, int]]) -> MeasurementError:
    """The one-line error for the first bad field (slow path, runs only on failure)."""
    for name, (value, n) in named.items():
        try:
            a = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            expected = f"{n} numbers" if n else "a number"
            return MeasurementError(f"{owner}.{name} must be {expected}, got {value!r}")
        if a.shape != ((n,) if n else ()):
            expected = f"shape ({n},)" if n else "a scalar"
            return MeasurementError(f"{owner}.{name} must have {expected}, got shape {a.shape}")
        if not np.isfinite(a).all():
            what = np.array2string(a, precision=6) if n else repr(float(a))
            return MeasurementError(f"{owner}.{name} is not finite: {what}")
    return MeasurementError(f"{owner}: invalid fields")  # not reached


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the controller reads at one sample.

    Arrays are stored as read-only float64 copies. Construction raises
    :class:`~hydroarm.errors.MeasurementError` naming the field on a wrong shape, NaN or inf.
    """

    t: float  # [s] sample time
    q: np.ndarray  # [rad] joint angles, shape (3,)
    qd: np.ndarray  # [rad/s] joint velocities, shape (3,) (measured, or estimated: see qd_measured)
    p: np.ndarray  # [Pa] chamber pressures, shape (6,): [P1_1, P2_1, P1_2, P2_2, P1_3, P2_3]
    qd_measured: bool = True  # False when qd is an estimate (e.g. differentiated encoder counts)

    def __post_init__(self) -> None:
        # fast path: three copies, one pass of math.isfinite over 13 floats (~3 [us] in all)
        try:
            t = float(self.t)
            q = np.array(self.q, _F64)
            qd = np.array(self.qd, _F64)
            p = np.array(self.p, _F64)
        except (TypeError, ValueError):
            q = qd = p = None
            t = math.nan
        if q is None or q.shape != (3,) or qd.shape != (3,) or p.shape != (6,) or not _all_finite(t, q, qd, p):
            raise _field_error("Measurement", {"t": (self.t, 0), "q": (self.q, 3), "qd": (self.qd, 3),
                                               "p": (self.p, 6)})
        q.setflags(write=False)
        qd.setflags(write=False)
        p.setflags(write=False)
        put = object.__setattr__
        put(self, "t", t)
        put(self, "q", q)
        put(self, "qd", qd)
        put(self, "p", p)
        put(self, "qd_measured", bool(self.qd_measured))

    @property
    def pressures(self) -> np.ndarray:
        """Chamber pressures as shape (3, 2): row i is (P1, P2) of actuator i [Pa]."""
        return self.p.reshape(3, 2)


def _all_finite(t: float, *arrays: np.ndarray) -> bool:
    values = [t]
    for a in arrays:
        values += a.tolist()
    return all(map(_isfinite, values))


@dataclass(frozen=True, slots=True)
class Reference:
    """The desired joint trajectory at one sample (read-only float64 copies, validated)."""

    q_d: np.ndarray  # [rad] shape (3,)
    qd_d: np.ndarray  # [rad/s] shape (3,)
    qdd_d: np.ndarray  # [rad/s²] shape (3,)

    def __post_init__(self) -> None:
        try:
            q_d = np.array(self.q_d, _F64)
            qd_d = np.array(self.qd_d, _F64)
            qdd_d = np.array(self.qdd_d, _F64)
        except (TypeError, ValueError):
            q_d = qd_d = qdd_d = None
        if (q_d is None or q_d.shape != (3,) or qd_d.shape != (3,) or qdd_d.shape != (3,)
                or not _all_finite(0.0, q_d, qd_d, qdd_d)):
            raise _field_error("Reference", {"q_d": (self.q_d, 3), "qd_d": (self.qd_d, 3),
                                             "qdd_d": (self.qdd_d, 3)})
        q_d.setflags(write=False)
        qd_d.setflags(write=False)
        qdd_d.setflags(write=False)
        put = object.__setattr__
        put(self, "q_d", q_d)
        put(self, "qd_d", qd_d)
        put(self, "qdd_d", qdd_d)

    @classmethod
    def hold(cls, q) -> Reference:
        """Stand still at ``q`` [rad]."""
        return cls(q, _ZERO3, _ZERO3)


@dataclass(frozen=True, slots=True)
class Diagnostics:
    """Internal signals of one update, logged by the simulator. Every field has shape (3,).

    Controllers fill what they compute and leave the rest as ``None``, which becomes the
    NaN-free default (zeros, or False for ``saturated``). Values are stored as read-only copies.
    """

    s1: np.ndarray | None = None  # [rad/s] outer sliding variable (Eq. 17)
    s2: np.ndarray | None = None  # [N·m or N] inner error x3 − x3d (Eq. 24)
    x3d: np.ndarray | None = None  # [N·m or N] desired actuator torque/force (Eq. 21)
    K1: np.ndarray | None = None  # [N·m·s/rad] outer gain used (FLS 1 or fixed)
    Km: np.ndarray | None = None  # [N·m·s/rad] payload gain boost (FLS 2, Eq. 35)
    d_hat: np.ndarray | None = None  # [N·m] observed load torque (Sec. 3.3)
    saturated: np.ndarray | None = None  # bool: valve command hit its limit

    def __post_init__(self) -> None:
        put = object.__setattr__
        for name in _DIAG_FLOATS:
            v = getattr(self, name)
            put(self, name, _ZERO3 if v is None else _diag_vector(name, v, _F64))
        v = self.saturated
        put(self, "saturated", _FALSE3 if v is None else _diag_vector("saturated", v, np.bool_))

    def to_dict(self) -> dict[str, np.ndarray]:
        """The fields by name, for a logger."""
        return {name: getattr(self, name) for name in DIAGNOSTIC_FIELDS}


def _diag_vector(name: str, value, dtype) -> np.ndarray:
    a = np.array(value, dtype=dtype)
    if a.shape != (3,):
        raise ParameterError(f"Diagnostics.{name} must have shape (3,), got shape {a.shape}")
    a.setflags(write=False)
    return a


DIAGNOSTIC_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Diagnostics))
"""Names of the :class:`Diagnostics` fields, in order."""
_DIAG_FLOATS = DIAGNOSTIC_FIELDS[:-1]


@dataclass(frozen=True, slots=True)
class Command:
    """The controller's output: three valve voltages and what led to them.

    A non-finite ``u`` raises :class:`~hydroarm.errors.SimulationDiverged`: a NaN command never
    leaves a controller.
    """

    u: np.ndarray  # [V] valve commands, shape (3,)
    diagnostics: Diagnostics | None = None  # None: all-default Diagnostics

    def __post_init__(self) -> None:
        u = np.array(self.u, dtype=_F64)
        if u.shape != (3,):
            raise ParameterError(f"Command.u must have shape (3,), got shape {u.shape}")
        if not all(map(_isfinite, u.tolist())):
            raise SimulationDiverged(f"controller produced a non-finite command u={u} [V]")
        u.setflags(write=False)
        object.__setattr__(self, "u", u)
        d = self.diagnostics
        if d is None:
            object.__setattr__(self, "diagnostics", Diagnostics())
        elif not isinstance(d, Diagnostics):
            raise ParameterError(f"Command.diagnostics must be a Diagnostics, got {type(d).__name__}")


#: Rows of a compiled controller's record (shape (8, 3)): U [V], then the Diagnostics fields, with
#: ``saturated`` as 1.0/0.0 (written by :mod:`hydroarm.control._fused_kernel`).
RECORD_ROWS: tuple[str, ...] = ("u", *DIAGNOSTIC_FIELDS)


def command_from_record(rec: np.ndarray) -> Command:
    """A :class:`Command` from a compiled controller's record (rows :data:`RECORD_ROWS`),
    without re-validating.

    For the controllers' own kernels only: they have checked that U is finite (else they report
    a status the controller raises on), so the validation of the public constructors, which
    costs more than the whole compiled law, is skipped. The arrays are read-only views of one
    private copy of ``rec``.
    """
    r = rec.copy()
    r.setflags(write=False)
    put = object.__setattr__
    d = object.__new__(Diagnostics)
    for i, name in enumerate(_DIAG_FLOATS, start=1):
        put(d, name, r[i])
    sat = r[len(RECORD_ROWS) - 1] != 0.0
    sat.setflags(write=False)
    put(d, "saturated", sat)
    c = object.__new__(Command)
    put(c, "u", r[0])
    put(c, "diagnostics", d)
    return c


def record_of(cmd) -> np.ndarray | None:
    """The read-only record (rows :data:`RECORD_ROWS`, shape (8, 3)) a :class:`Command` was made
    from by :func:`command_from_record`, or None for any other command (a logger copies it in one
    write instead of one per field)."""
    u = getattr(cmd, "u", None)
    base = getattr(u, "base", None)
    if base is not None and base.shape == (len(RECORD_ROWS), 3) and cmd.diagnostics.s1.base is base:
        return base
    return None


class Controller(abc.ABC):
    """One control law behind the interface the simulator and the rig loop share (docs/controllers.md).

    Subclasses set the class attribute ``name`` (a short identifier used in logs and benchmark
    keys, e.g. ``"afbsmc"``), call ``super().__init__(dt)``, and implement :meth:`reset` and
    :meth:`update`. ``update`` is called once per period ``dt`` [s] with the sample time
    ``t = k·dt`` [s], after :meth:`reset`; the loops check that ``dt`` is their period.

    Units: q [rad], q̇ [rad/s], p [Pa] absolute as ``[P1_1, P2_1, P1_2, P2_2, P1_3, P2_3]``, the
    reference in rad, rad/s, rad/s², the command u in volts (the valves saturate at ±15 V).

    Signs: a positive command drives its actuator's position y positive. Joints 1 and 2 are
    rotary (y = q, J_a = 1): +u makes q grow. Joint 3 is the cylinder through the hinge, with
    J_a3 = dy/dq3 < 0: **a positive command on joint 3 extends the cylinder and closes the
    elbow (q3 falls)**, so a joint-space law needs the opposite sign there (a PD with a positive
    joint-3 gain drives the elbow away from its reference).

    A controller may rely on: the measurement being of the state at ``t`` (read-only, finite
    float64 arrays; ``qd`` an estimate when ``measurement.qd_measured`` is False); the command
    being held over [t, t + dt) in the simulator (one period later on a rig with I/O latency);
    nothing else about the plant (no payload, no true parameters). An attribute ``model_arm``
    (the nominal :class:`~hydroarm.arm.Arm`) is used for the logged true load torque.
    """

    name: str = ""

    def __init__(self, dt: float) -> None:
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ParameterError(f"{type(self).__name__}: control period dt must be finite and > 0 [s], got {dt!r}")
        self._dt = dt

    def __new__(cls, *args, **kwargs):
        self = super().__new__(cls)  # TypeError first if abstract methods are missing
        if not isinstance(cls.name, str) or not cls.name:
            raise ParameterError(f"{cls.__name__} must set the class attribute `name` to a non-empty string")
        return self

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self._dt

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget all internal state (integrators, filters, observers) before a new run."""

    @abc.abstractmethod
    def update(self, t: float, measurement: Measurement, reference: Reference) -> Command:
        """One control step at time ``t`` [s]: read ``measurement``, track ``reference``."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, dt={self.dt!r})"
