"""One closed-loop sample, shared by the simulator and the rig loop: measurement → controller → log row.

:func:`hydroarm.sim.simulate` and :func:`hydroarm.rig.run_loop` log a run as one float64 row
per sample, whose columns both derive from the one schema
(:data:`hydroarm.sim.result.SERIES`, plus :data:`~hydroarm.sim.result.LOOP_SERIES` for a rig):
:data:`LOG_COLUMNS` orders them in blocks so that a sample is a few block writes —

- ``STATE``: ``q, qd, p``, the true state ``x[0:12]`` (a rig without a plant logs its measurement);
- ``MEAS``: ``q_meas, qd_meas, p_meas``, what the controller was given (the sensor model writes
  it in place);
- ``REF``: ``q_d, qd_d, qdd_d``;
- ``CMD``: ``u`` and the :data:`~hydroarm.control.DIAGNOSTIC_FIELDS`, in the order of a compiled
  controller's record (:data:`hydroarm.control.interface.RECORD_ROWS`);
- ``TERMS``: ``tau, x3, tau_load``, computed from the logged states after the run
  (:func:`plant_terms`);

then ``t``, ``payload_kg``, ``ee``, ``ee_d`` (filled after the run) and the rig's loop columns.
:class:`ControlStep` is the controller part of a sample: it calls the controller, checks the
command and writes the ``CMD`` block. :func:`compiled_control_step` does the same for a built-in
controller in one compiled call (:func:`hydroarm.sim._loop.step_period`), as the simulator's
compiled loop does.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydroarm.control.interface import (
    RECORD_ROWS,
    Command,
    Measurement,
    Reference,
    record_of,
)
from hydroarm.errors import SimulationDiverged
from hydroarm.sim import _rigid
from hydroarm.sim._rk4 import sample_terms_rows
from hydroarm.sim.result import LOOP_SERIES, SERIES

__all__ = ["LOG_COLUMNS", "SIM_COLUMNS", "CompiledControlStep", "ControlStep", "Layout", "compiled_control_step",
           "ee_positions", "plant_terms"]

_BLOCKS = (
    ("STATE", ("q", "qd", "p")),
    ("MEAS", ("q_meas", "qd_meas", "p_meas")),
    ("REF", ("q_d", "qd_d", "qdd_d")),
    ("CMD", RECORD_ROWS),
    ("TERMS", ("tau", "x3", "tau_load")),
)
_BLOCKED = tuple(name for _, names in _BLOCKS for name in names)

_UNLOGGED = [name for name in _BLOCKED if name not in SERIES]
if _UNLOGGED:  # a new Diagnostics field needs its series (name, width, unit) in SERIES
    raise ImportError(f"hydroarm.sim.result.SERIES has no entry for {', '.join(_UNLOGGED)}")

#: Row layout of a simulator run: every series of SERIES, name -> width (0: 1-D), blocks first.
SIM_COLUMNS: dict[str, int] = {name: SERIES[name][0] for name in _BLOCKED}
SIM_COLUMNS.update({name: spec[0] for name, spec in SERIES.items() if name not in SIM_COLUMNS})

#: Row layout of a rig run (hydroarm.rig.loop): the simulator's, then the loop's own series.
LOG_COLUMNS: dict[str, int] = dict(SIM_COLUMNS, **{name: spec[0] for name, spec in LOOP_SERIES.items()})


class Layout:
    """Column offsets of a row layout (``columns``: name -> width, 0 for a 1-D series).

    ``layout[name]`` is the column index (1-D) or a slice; ``layout.block(name)`` the slice of a
    block of :data:`LOG_COLUMNS` (``"STATE"``, ``"MEAS"``, ``"REF"``, ``"CMD"``, ``"TERMS"``)."""

    def __init__(self, columns: dict[str, int]) -> None:
        self.columns = dict(columns)
        self._at: dict[str, int | slice] = {}
        col = 0
        for name, w in self.columns.items():
            self._at[name] = col if w == 0 else slice(col, col + w)
            col += max(1, w)
        self.width = col
        self._blocks = {}
        for block, names in _BLOCKS:
            start = self._at[names[0]].start
            stop = self._at[names[-1]].stop
            if stop - start != sum(self.columns[n] for n in names):
                raise ValueError(f"row layout: block {block} is not contiguous")
            self._blocks[block] = slice(start, stop)

    def __getitem__(self, name: str):
        return self._at[name]

    def block(self, name: str) -> slice:
        return self._blocks[name]

    def series(self, rows: np.ndarray, n: int, names=None, copy: bool = False) -> dict[str, np.ndarray]:
        """The named series (default all, in :data:`SERIES` order first) of rows [0, n): views of
        ``rows`` (no two share an element, so writing one changes no other), or copies with
        ``copy``. A caller that goes on writing ``rows`` after this wants copies."""
        order = names if names is not None else [k for k in SERIES if k in self._at] + [
            k for k in self._at if k not in SERIES]
        out = {}
        for name in order:
            v = rows[:n, self._at[name]]
            out[name] = np.array(v) if copy else v
        return out


_CMD_NAMES = RECORD_ROWS


def _owner(cls: type, attr: str) -> type | None:
    """The class of ``cls``'s MRO that defines ``attr``."""
    return next((k for k in cls.__mro__ if attr in k.__dict__), None)


class ControlStep:
    """The controller's part of one sample: ``u = step(row, t_k, measurement, reference)``.

    Calls ``controller.update``, checks the command (a :class:`~hydroarm.control.Command`
    is checked on construction; anything else must have a finite ``u`` of shape (3,) [V]) and
    writes ``u`` and the diagnostics into the ``CMD`` block of ``row`` (a row of
    :data:`LOG_COLUMNS` or :data:`SIM_COLUMNS`, both share the block). Returns u [V].
    """

    def __init__(self, controller, layout: Layout) -> None:
        self.controller = controller
        self.update = controller.update
        self._cmd = layout.block("CMD")
        self._u = layout["u"]
        self._cols = [(name, layout[name]) for name in _CMD_NAMES]
        # the built-in controllers hand over their record (checked finite by their kernels); not
        # a subclass that overrides update alone: its update is what runs
        self._record = getattr(controller, "update_record", None)
        if self._record is not None and _owner(type(controller), "update") is not _owner(
                type(controller), "update_record"):
            self._record = None
        #: ``run(row, t, measurement, reference) -> u``, the same as calling the step
        self.run = self._call_record if self._record is not None else self._call

    def __call__(self, row: np.ndarray, t: float, measurement, reference) -> np.ndarray:
        return self.run(row, t, measurement, reference)

    def _call(self, row, t, measurement, reference) -> np.ndarray:
        cmd = self.update(t, measurement, reference)
        rec = record_of(cmd)
        if rec is not None:  # a compiled controller's record: U then the diagnostics
            row[self._cmd] = rec.reshape(-1)
            return cmd.u
        return self._write_command(row, t, cmd)

    def _call_record(self, row, t, measurement, reference) -> np.ndarray:
        row[self._cmd] = self._record(t, measurement, reference).ravel()
        return row[self._u]

    def _write_command(self, row, t, cmd) -> np.ndarray:
        if type(cmd) is Command:
            u = cmd.u  # finite: checked by Command
        else:
            try:
                u = np.asarray(cmd.u, dtype=np.float64)
            except (AttributeError, TypeError, ValueError):
                raise SimulationDiverged(f"t = {t:.4f} [s]: the controller returned {type(cmd).__name__}, "
                                         f"not a Command") from None
            if u.shape != (3,):
                raise SimulationDiverged(f"t = {t:.4f} [s]: the controller's command u must have shape (3,), "
                                         f"got shape {u.shape}")
            if not all(map(math.isfinite, u.tolist())):
                raise SimulationDiverged(f"t = {t:.4f} [s]: controller returned a non-finite command u = {u}")
        diag = getattr(cmd, "diagnostics", None)
        for name, at in self._cols:
            if name == "u":
                row[at] = u
            else:
                val = getattr(diag, name, None) if diag is not None else None
                row[at] = 0.0 if val is None else val
        return u


class CompiledControlStep:
    """:class:`ControlStep` for a built-in controller, in one compiled call per sample: the
    controller's own law (:func:`hydroarm.sim._loop.step_period`, the code the simulator's
    compiled loop runs) on its own state arrays, with the nominal M, C, G of
    :func:`hydroarm.sim._rigid.mass_coriolis_gravity` in place of Pinocchio's (equal to
    round-off). Build it with :func:`compiled_control_step`.

    ``run(row, t, measurement, reference)`` writes the ``CMD`` block of ``row`` and returns u [V]
    (the controller's record row, overwritten by the next call); on a kernel failure it raises
    what ``controller.loop_error`` raises (what ``update`` raises), the row's block unwritten.
    The controller's state afterwards is where ``update`` would have left it. Its parameters
    (gains, tables) are read once, here."""

    def __init__(self, controller, law, layout: Layout) -> None:
        from hydroarm.sim._loop import PackedLaw, step_period

        self.controller = controller
        packed = PackedLaw(law[0], law[1], layout.block("CMD").start)
        self.packed = packed
        par, ipar, work, rec = packed.par, packed.ipar, packed.work, packed.rec
        u = rec[0]
        fail = controller.loop_error

        def run(row, t, measurement, reference, _step=step_period):
            status = _step(row, measurement.q, measurement.qd, measurement.p, reference.q_d, reference.qd_d,
                           reference.qdd_d, par, ipar, work, rec)
            if status:
                fail(status, t, measurement, reference)
            return u

        saved_work, saved_rec, spare_row = np.empty_like(work), np.empty_like(rec), np.zeros(layout.width)

        def rehearse(measurement, reference, _step=step_period):
            saved_work[...] = work
            saved_rec[...] = rec
            _step(spare_row, measurement.q, measurement.qd, measurement.p, reference.q_d, reference.qd_d,
                  reference.qdd_d, par, ipar, work, rec)
            work[...] = saved_work
            rec[...] = saved_rec

        #: ``run(row, t, measurement, reference) -> u``, the same as calling the step
        self.run = run
        #: ``rehearse(measurement, reference)``: the same call on a spare row, the controller's
        #: state put back after it, so nothing changes but the CPU's caches and branch predictors
        #: (a real-time loop runs it just before its deadline: :meth:`hydroarm.rig.Pacer.wait`)
        self.rehearse = rehearse

    def __call__(self, row: np.ndarray, t: float, measurement, reference) -> np.ndarray:
        return self.run(row, t, measurement, reference)


def compiled_control_step(controller, layout: Layout) -> CompiledControlStep | None:
    """A :class:`CompiledControlStep` for ``controller``, or None when it must run in Python
    (:class:`ControlStep`): the rule of the simulator's compiled loop
    (:func:`hydroarm.sim._loop.loop_kernel_of`: a user's controller, a subclass that changes
    the law), or a nominal model that is not a compiled 3-joint chain."""
    from hydroarm.sim._loop import loop_kernel_of

    law = loop_kernel_of(controller)
    if law is None:
        return None
    try:
        return CompiledControlStep(controller, law, layout)
    except ValueError:  # a nominal model that is not a compiled 3-joint chain
        return None


def unchecked_measurement(t: float, values: np.ndarray, qd_measured: bool) -> Measurement:
    """A :class:`Measurement` over ``values`` = [q (3), q̇ (3), p (6)] (a read-only array: the
    fields are views of it), without the constructor's checks: for the sensor model's own
    output, finite whenever the state is."""
    m = object.__new__(Measurement)
    put = object.__setattr__
    put(m, "t", t)
    put(m, "q", values[0:3])
    put(m, "qd", values[3:6])
    put(m, "p", values[6:12])
    put(m, "qd_measured", qd_measured)
    return m


def unchecked_reference(q_d: np.ndarray, qd_d: np.ndarray, qdd_d: np.ndarray) -> Reference:
    """A :class:`Reference` over read-only rows of a reference table checked once as a whole."""
    r = object.__new__(Reference)
    put = object.__setattr__
    put(r, "q_d", q_d)
    put(r, "qd_d", qd_d)
    put(r, "qdd_d", qdd_d)
    return r


def _terms_rows(states, prm, fric, body, nominal, nominal_prm, out):
    """``out[k]`` (3, 3) = :func:`hydroarm.sim._rk4.sample_terms` of ``states[k]`` (q, q̇, p)."""
    sample_terms_rows(states, prm, fric, body, nominal, nominal_prm, out)


def plant_terms(plant, nominal, states: np.ndarray, payload: np.ndarray) -> np.ndarray:
    """(n, 3, 3): per logged state [q, q̇, p] (shape (n, 12)), rows τ [N·m], x3 [N·m or N] and the
    true load torque d of Eq. 2 [N·m] against the ``nominal`` machine ``(arm, actuators)`` (the
    controller's model: its arm without payload and its actuators' J_a and areas; ``actuators``
    None: the plant's), with the plant's payload of each sample (``payload`` [kg], shape (n,)).
    ``nominal`` None: no load torque (zeros). The plant's payload is restored after."""
    from hydroarm.sim import _rk4

    n = len(states)
    out = np.zeros((n, 3, 3))
    if n == 0:
        return out
    arm, acts = nominal if nominal is not None else (None, None)
    acts = plant.actuators if acts is None else acts
    keep = plant.arm.payload_kg
    nominal_body = None
    if arm is not None:
        try:
            nominal_body = _rigid.pack_model(arm.model)
        except (ValueError, AttributeError, TypeError):
            nominal_body = None
    edges = np.flatnonzero(np.diff(payload)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [n]])
    try:
        for a, b in zip(starts.tolist(), stops.tolist(), strict=True):
            plant.set_payload(float(payload[a]))
            seg = np.ascontiguousarray(states[a:b])
            if nominal_body is not None:
                _terms_rows(seg, plant.prm, plant.fric, plant.body, nominal_body, acts.packed_params, out[a:b])
                continue
            for i in range(b - a):  # a nominal model that is not a compiled 3-joint chain
                x = seg[i]
                tau = np.empty(3)
                _rk4.evaluate(x, np.zeros(3), plant.prm, plant.fric, False, np.empty(3), np.empty(3), tau,
                              np.empty(6))
                out[a + i, 0], out[a + i, 1] = tau, plant.actuator_forces(x)
                if arm is not None:
                    # d of Eq. 2: what the nominal model needs beyond the hydraulic torque Ĵ_a x̂3
                    # (the nominal actuators' terms, the plant's pressures); friction and end stops
                    # are part of d, as F_s, ΔF_d are in Eq. 2
                    qdd = plant.arm.forward_dynamics(x[0:3], x[3:6], tau)
                    _, ja = acts.actuator_positions(x[0:3])
                    out[a + i, 2] = arm.inverse_dynamics(x[0:3], x[3:6], qdd) - ja * acts.actuator_forces(x[6:12])
    finally:
        plant.set_payload(keep)
    return out


@njit(cache=True)
def _ee_rows(body, tip, qs, out):
    """End-effector positions [m] of the chain ``body`` (:mod:`hydroarm.sim._rigid` layout) at
    the joint angles ``qs`` (n, 3): the base placement of joint i is R_i, p_i, then a rotation by
    q_i about its unit axis (Rodrigues); ``tip`` is the point in joint 3's frame. Scalar loops,
    no temporaries (numba's 3×3 ``@`` goes through BLAS, whose call costs more than the sum)."""
    R = np.empty((3, 3))
    T = np.empty((3, 3))
    Rq = np.empty((3, 3))
    for k in range(qs.shape[0]):
        for r in range(3):
            for c in range(3):
                R[r, c] = 1.0 if r == c else 0.0
        p0 = p1 = p2 = 0.0
        for i in range(3):
            b = i * _rigid.NB
            tx, ty, tz = body[b + 9], body[b + 10], body[b + 11]
            p0 += R[0, 0] * tx + R[0, 1] * ty + R[0, 2] * tz
            p1 += R[1, 0] * tx + R[1, 1] * ty + R[1, 2] * tz
            p2 += R[2, 0] * tx + R[2, 1] * ty + R[2, 2] * tz
            x, y, z = body[b + 12], body[b + 13], body[b + 14]
            c, s = math.cos(qs[k, i]), math.sin(qs[k, i])
            C = 1.0 - c
            Rq[0, 0], Rq[0, 1], Rq[0, 2] = c + x * x * C, x * y * C - z * s, x * z * C + y * s
            Rq[1, 0], Rq[1, 1], Rq[1, 2] = y * x * C + z * s, c + y * y * C, y * z * C - x * s
            Rq[2, 0], Rq[2, 1], Rq[2, 2] = z * x * C - y * s, z * y * C + x * s, c + z * z * C
            for r in range(3):  # T = R · R_i (the placement's rotation, row-major in body)
                for c2 in range(3):
                    T[r, c2] = (R[r, 0] * body[b + c2] + R[r, 1] * body[b + 3 + c2]
                                + R[r, 2] * body[b + 6 + c2])
            for r in range(3):  # R = T · Rq
                for c2 in range(3):
                    R[r, c2] = T[r, 0] * Rq[0, c2] + T[r, 1] * Rq[1, c2] + T[r, 2] * Rq[2, c2]
        out[k, 0] = p0 + R[0, 0] * tip[0] + R[0, 1] * tip[1] + R[0, 2] * tip[2]
        out[k, 1] = p1 + R[1, 0] * tip[0] + R[1, 1] * tip[1] + R[1, 2] * tip[2]
        out[k, 2] = p2 + R[2, 0] * tip[0] + R[2, 1] * tip[1] + R[2, 2] * tip[2]


def ee_positions(arm, qs: np.ndarray) -> np.ndarray:
    """End-effector positions [m] (n, 3) of ``arm`` at joint angles ``qs`` (n, 3): one compiled
    pass for a 3-joint revolute chain with the end effector on joint 3 (tested against
    ``Arm.ee_position``), else ``Arm.ee_position`` sample by sample."""
    qs = np.ascontiguousarray(qs, dtype=np.float64)
    out = np.empty((len(qs), 3))
    model = arm.model
    frame = model.frames[arm.ee_frame_id]
    try:
        body = _rigid.pack_model(model) if frame.parentJoint == 3 else None
    except (ValueError, AttributeError, TypeError):
        body = None
    if body is None:
        for k in range(len(qs)):
            out[k] = arm.ee_position(qs[k])
        return out
    _ee_rows(body, np.array(frame.placement.translation, dtype=np.float64), qs, out)
    return out
