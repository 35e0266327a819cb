"""The simulator's closed loop compiled: many control periods in one numba call.

:func:`run_periods` runs periods k0 … k1 − 1 of :func:`hydroarm.sim.simulate` without returning
to Python: per period it logs the true state, measures it (the sensor kernel of
:mod:`hydroarm.sensors`, on the run's pre-drawn noise rows), computes the controller's nominal
M, C, G at the measurement (:func:`hydroarm.sim._rigid.mass_coriolis_gravity`, the Christoffel
C that ``pin.computeCoriolisMatrix`` gives), runs the controller's own compiled law
(:func:`~hydroarm.control._fused_kernel.bsmc_record_step`, ``fbsmc_step``, ``afbsmc_step``,
:func:`~hydroarm.control.pid.pid_step`) on the controller's own arrays, writes the ``CMD`` block
of the log row, advances the plant one hold (:func:`hydroarm.sim._rk4.rk4_steps` or
:func:`hydroarm.sim._dopri.hold`) and checks the state (:func:`~hydroarm.sim._rk4.state_within`).
These are the calls the Python loop makes, in the same order on the same arrays; only M, C, G
come from a different (equivalent) computation than Pinocchio's, so the two loops agree to
round-off (tests/sim/test_compiled_loop.py). The controller's part of a period is one function,
:func:`control_period`; :func:`step_period` runs it on a :class:`PackedLaw` (the parameters in
two arrays, so a loop in Python calls it with few arguments: the rig loop's
:class:`~hydroarm.sim.step.CompiledControlStep`).

A controller takes part by a method ``loop_kernel() -> (kind, arrays)``: ``kind`` one of
:data:`KINDS`, ``arrays`` its packed arrays by name (``model``, the nominal Pinocchio model, for
the sliding-mode laws), and ``loop_error(status, t, measurement, reference)``, which raises what
a status of its kernel means. :func:`loop_for` accepts a controller only when the methods the
Python loop would run (``update``, ``update_record``, ``_step``) come from the class that
defines ``loop_kernel`` or its bases, so a subclass that changes the law runs in Python.

The kernel returns a status (:data:`DONE`, :data:`CONTROL`, :data:`DIVERGED`, :data:`HOLD`) and
writes the number of periods it completed to ``prog[0]`` as it goes (an interrupt that arrives
during the call is raised in Python when it returns, so the count must not depend on the return
value) and the controller's status to ``prog[1]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hydroarm.control._fused_kernel import N_CFG, N_REC, W_REC, afbsmc_step, bsmc_record_step, fbsmc_step
from hydroarm.control.pid import pid_step
from hydroarm.sensors import _measure
from hydroarm.sim import _rigid
from hydroarm.sim._dopri import hold
from hydroarm.sim._rk4 import rk4_steps, state_within

__all__ = ["KINDS", "ClosedLoop", "PackedLaw", "control_period", "loop_for", "loop_kernel_of", "run_periods",
           "step_period"]

#: The compiled laws the loop runs, by the name a controller's ``loop_kernel`` gives.
KINDS = {"bsmc": 0, "fbsmc": 1, "afbsmc": 2, "pid": 3}
K_BSMC, K_FBSMC, K_AFBSMC, K_PID = 0, 1, 2, 3
#: Statuses of :func:`run_periods`: all periods done; the controller's kernel failed at period
#: prog[0] (its status in prog[1]); the state left its bounds after period prog[0] − 1; the
#: error-controlled hold of period prog[0] − 1 gave up.
DONE, CONTROL, DIVERGED, HOLD = 0, 1, 2, 3
#: Column offsets of a log row passed to the kernel: t, STATE, MEAS, REF, CMD.
COL_T, COL_STATE, COL_MEAS, COL_REF, COL_CMD = range(5)


@njit(cache=True)
def control_period(kind, q, qd, p, q_d, qd_d, qdd_d, nominal, K1, eta, fa, ha, fb, hb, cfg, gains, scal, cprm,
                   work, rec, M, C, G, ws, row, cc):
    """The controller's part of one period: its compiled law ``kind`` at the measurement (q, q̇, p)
    and the reference (q_d, q̇_d, q̈_d), the sliding-mode laws with the nominal M, C, G (``M``,
    ``C``, ``G``, ``ws`` scratch), then its record ``rec`` into ``row[cc:]`` (the ``CMD`` block).
    Returns the kernel's status; on one other than 0 the row is not written."""
    if kind == K_PID:
        status = pid_step(q, qd, q_d, qd_d, gains, scal, cprm, work[0], rec)
    else:
        _rigid.mass_coriolis_gravity(nominal, q, qd, M, C, G, ws)
        if kind == K_BSMC:
            status = bsmc_record_step(q, qd, p, q_d, qd_d, qdd_d, M, C, G, K1, eta, gains, scal, cprm, work)
        elif kind == K_FBSMC:
            status = fbsmc_step(q, qd, p, q_d, qd_d, qdd_d, M, C, G, fa, ha, cfg, gains, scal, cprm, work)
        else:
            status = afbsmc_step(q, qd, p, q_d, qd_d, qdd_d, M, C, G, fa, ha, fb, hb, cfg, gains, scal, cprm,
                                 work)
    if status != 0:
        return status
    for r in range(rec.shape[0]):
        for i in range(3):
            row[cc + 3 * r + i] = rec[r, i]
    return 0


@njit(cache=True)
def run_periods(k0, k1, x, rows, cols, noise, s_cfg, s_scal, s_est,
                kind, nominal, K1, eta, fa, ha, fb, hb, cfg, gains, scal, cprm, work, rec,
                prm, fric, spool, body, dt, substeps, adaptive, T, A, E, order, beta, atol, rtol, h_max, limits,
                events, turns, stats, trace, v_bound, p_bound, prog):
    """Periods k0 … k1 − 1 of the closed loop (module docstring); returns a status."""
    ct, cs, cm, cr, cc = cols[COL_T], cols[COL_STATE], cols[COL_MEAS], cols[COL_REF], cols[COL_CMD]
    M = np.empty((3, 3))
    C = np.empty((3, 3))
    G = np.empty(3)
    ws = np.zeros(_rigid.N_WS)
    u = np.empty(3)
    for k in range(k0, k1):
        row = rows[k]
        t = row[ct]
        for j in range(12):
            row[cs + j] = x[j]
        meas = row[cm:cm + 12]
        _measure(t, x, noise[k], s_cfg, s_scal, s_est, meas)
        status = control_period(kind, meas[0:3], meas[3:6], meas[6:12], row[cr:cr + 3], row[cr + 3:cr + 6],
                                row[cr + 6:cr + 9], nominal, K1, eta, fa, ha, fb, hb, cfg, gains, scal, cprm, work,
                                rec, M, C, G, ws, row, cc)
        if status != 0:
            prog[1] = status
            return CONTROL
        for i in range(3):
            u[i] = rec[0, i]
        if adaptive:
            if hold(x, u, T, prm, fric, spool, body, A, E, order, beta, atol, rtol, h_max, limits, events, turns,
                    stats, trace) < 0:
                prog[0] = k + 1
                return HOLD
        else:
            rk4_steps(x, u, dt, substeps, prm, fric, spool, body)
        prog[0] = k + 1
        if not state_within(x, v_bound, p_bound):
            return DIVERGED
    return DONE


def _owner(cls: type, attr: str) -> type | None:
    return next((k for k in cls.__mro__ if attr in k.__dict__), None)


def loop_kernel_of(controller) -> tuple[int, dict] | None:
    """``(kind, arrays)`` of the controller's compiled law (:data:`KINDS` number, its own arrays
    by name), or None when it has none the loop knows: a user's controller, or a subclass that
    changes the law (``update``, ``update_record`` or ``_step`` from a class that is not the one
    defining ``loop_kernel`` or one of its bases)."""
    cls = type(controller)
    get = getattr(controller, "loop_kernel", None)
    if get is None:
        return None
    home = _owner(cls, "loop_kernel")
    for name in ("update", "update_record", "_step"):
        own = _owner(cls, name)
        if own is not None and not issubclass(home, own):
            return None
    kind, arrays = get()
    if kind not in KINDS:
        return None
    return KINDS[kind], arrays


def loop_for(controller, plant, sensors, layout):
    """A :class:`ClosedLoop` for this run, or None when the controller has no compiled law the
    loop knows (:func:`loop_kernel_of`) or the plant records its steps
    (:meth:`~hydroarm.sim.plant.Plant.record_steps`)."""
    if getattr(plant, "trace", None) is not None:
        return None
    law = loop_kernel_of(controller)
    if law is None:
        return None
    try:
        return ClosedLoop(law[0], law[1], plant, sensors, layout)
    except ValueError:  # a nominal model that is not a compiled 3-joint chain
        return None


class ClosedLoop:
    """The arrays of one run's compiled loop; :meth:`run` calls :func:`run_periods`."""

    def __init__(self, kind: int, arrays: dict, plant, sensors, layout) -> None:
        self.kind = kind
        (self.nominal, self.K1, self.eta, self.fa, self.ha, self.fb, self.hb, self.cfg, self.gains, self.scal,
         self.cprm, self.work, self.rec) = law_arrays(kind, arrays)
        self.plant = plant
        self.cols = np.array([layout["t"], layout.block("STATE").start, layout.block("MEAS").start,
                              layout.block("REF").start, layout.block("CMD").start], dtype=np.int64)
        self.s_cfg, self.s_scal, self.s_est = sensors.kernel_args
        self.prog = np.zeros(2, dtype=np.int64)
        #: The period a run stopped at (set by the simulator when a status is not DONE).
        self.failed_at = 0
        self.v_bound = np.ascontiguousarray(plant.bounds[0], dtype=np.float64)
        self.p_bound = float(plant.bounds[1])

    def run(self, k0: int, k1: int, x: np.ndarray, rows: np.ndarray, noise: np.ndarray, dt: float,
            substeps: int) -> int:
        """Periods [k0, k1) with the plant's current payload (``plant.body``); returns the status
        (:data:`DONE`, …), ``prog[0]`` the periods completed. Keeps the plant's integration
        statistics as :meth:`Plant.step <hydroarm.sim.plant.Plant.step>` would."""
        pl = self.plant
        if pl.arm.payload_kg != pl._body_payload:  # changed on the arm directly (as Plant.step does)
            pl.set_payload(pl.arm.payload_kg)
        adaptive = pl.integrator != "rk4"
        T = float(dt) * int(substeps)
        if adaptive:
            A, E, order, beta, atol, rtol = pl._A, pl._E, pl._order, pl._beta, pl._atol, pl.rtol
            h_max = min(pl.max_step, T)
            events = pl.stop_events and pl._stops
            turns = events and _plant_damper_kink()
        else:
            A = E = _NO_TABLE
            order = beta = rtol = h_max = 0.0
            atol = _NO_VEC
            events = turns = False
        self.prog[0] = k0
        self.prog[1] = 0
        status = DONE
        try:
            status = run_periods(k0, k1, x, rows, self.cols, noise, self.s_cfg, self.s_scal, self.s_est,
                                 self.kind, self.nominal, self.K1, self.eta, self.fa, self.ha, self.fb, self.hb,
                                 self.cfg, self.gains, self.scal, self.cprm, self.work, self.rec,
                                 pl.prm, pl.fric, pl.spool, pl.body, float(dt), int(substeps), adaptive, T,
                                 A, E, order, beta, atol, rtol, h_max, pl._limits, events, turns, pl._stats,
                                 _dopri_no_trace(), self.v_bound, self.p_bound, self.prog)
        finally:
            stepped = int(self.prog[0]) - k0  # holds the plant took (a failed hold counts, as in Plant.step)
            pl._holds += stepped
            if not adaptive and stepped:
                pl._rk4_steps += stepped * int(substeps)
                pl._rk4_dt_min = min(pl._rk4_dt_min, float(dt))
        return int(status)


    def hold_message(self, T: float) -> str:
        """What :meth:`Plant.step <hydroarm.sim.plant.Plant.step>` says when a hold of ``T`` [s]
        needs more steps than the error-controlled integrator allows."""
        from hydroarm.sim._dopri import MAX_STEPS_PER_HOLD, S_HMIN

        pl = self.plant
        return (f"{pl.integrator}: more than {MAX_STEPS_PER_HOLD} steps in one hold of {T:g} [s] "
                f"(smallest step {pl._stats[S_HMIN]:.3g} [s])")


def law_arrays(kind: int, arrays: dict) -> tuple:
    """The arguments of :func:`control_period` from ``nominal`` to ``rec`` for a controller's
    ``loop_kernel`` arrays (zeros for those its law does not use); ``work`` and ``rec`` are its
    own arrays (views), so its state advances in place. Raises ValueError for a nominal model
    that is not a compiled 3-joint chain or work arrays that are not C-contiguous float64."""
    z3 = np.zeros(3)
    model = arrays.get("model")
    nominal = _rigid.pack_model(model) if model is not None else np.zeros(_rigid.N_BODY)
    if kind == K_PID:
        work = arrays["state"].reshape(1, 3)  # a view: the controller's own integral
        rec = arrays["rec"]
    else:
        work = arrays["work"]
        rec = work[W_REC:W_REC + N_REC]
    for a in (work, rec):
        if not (a.dtype == np.float64 and a.flags.c_contiguous):
            raise ValueError("a controller's work arrays must be C-contiguous float64")
    return (nominal, arrays.get("K1", z3), arrays.get("eta", z3), arrays.get("fa", np.zeros(1)),
            arrays.get("ha", np.zeros(1, np.int64)), arrays.get("fb", np.zeros(1)),
            arrays.get("hb", np.zeros(1, np.int64)), arrays.get("cfg", np.zeros(N_CFG)), arrays["gains"],
            arrays["scal"], arrays["prm"], work, rec)


#: The float segments of a :class:`PackedLaw`'s ``par``, in order (M, C, G, ws: scratch).
_SEGMENTS = ("nominal", "K1", "eta", "fa", "fb", "cfg", "gains", "scal", "prm", "M", "C", "G", "ws")
S_NOM, S_K1, S_ETA, S_FA, S_FB, S_CFG, S_GAINS, S_SCAL, S_PRM, S_M, S_C, S_G, S_WS = range(len(_SEGMENTS))
#: ``ipar`` header: kind, the CMD block's first column, the rows of ``gains``; from I_SEG the
#: offsets of the float segments in ``par`` (segment s is par[ipar[I_SEG + s]:ipar[I_SEG + s + 1]]);
#: from I_INT those of ``ha`` and ``hb`` in ``ipar`` itself.
I_KIND, I_CMD, I_ROWS = 0, 1, 2
I_SEG = 3
I_INT = I_SEG + len(_SEGMENTS) + 1
_I_HEAD = I_INT + 3


class PackedLaw:
    """A controller's compiled law for :func:`step_period`: its parameters copied into one float
    array ``par`` (and scratch for M, C, G), its integer tables and the offsets into ``ipar``,
    its own ``work`` and ``rec`` (views: the state advances in the controller). The parameters
    are copied once here, so a change to the controller's gains after this is not seen."""

    def __init__(self, kind: int, arrays: dict, cmd_start: int) -> None:
        (nominal, K1, eta, fa, ha, fb, hb, cfg, gains, scal, prm, self.work, self.rec) = law_arrays(kind, arrays)
        gains = np.asarray(gains, dtype=np.float64)
        parts = [nominal, K1, eta, fa, fb, cfg, gains, scal, prm, np.zeros(9), np.zeros(9), np.zeros(3),
                 np.zeros(_rigid.N_WS)]
        parts = [np.asarray(a, dtype=np.float64).reshape(-1) for a in parts]
        seg = np.concatenate([[0], np.cumsum([a.size for a in parts])])
        self.par = np.concatenate(parts)
        ints = [np.asarray(a, dtype=np.int64).reshape(-1) for a in (ha, hb)]
        head = np.zeros(_I_HEAD, dtype=np.int64)
        head[I_KIND], head[I_CMD], head[I_ROWS] = kind, cmd_start, gains.shape[0]
        head[I_SEG:I_SEG + len(seg)] = seg
        head[I_INT:I_INT + 3] = _I_HEAD + np.concatenate([[0], np.cumsum([a.size for a in ints])])
        self.ipar = np.concatenate([head] + ints)
        self.kind = kind


@njit(cache=True)
def step_period(row, q, qd, p, q_d, qd_d, qdd_d, par, ipar, work, rec):
    """:func:`control_period` on a :class:`PackedLaw` (``par``, ``ipar``, ``work``, ``rec``): one
    call per period with few arguments, for a loop that calls it from Python. Returns the status."""
    o = ipar[I_SEG:I_INT]
    h = ipar[I_INT:I_INT + 3]
    return control_period(ipar[I_KIND], q, qd, p, q_d, qd_d, qdd_d, par[o[S_NOM]:o[S_NOM + 1]],
                          par[o[S_K1]:o[S_K1 + 1]], par[o[S_ETA]:o[S_ETA + 1]], par[o[S_FA]:o[S_FA + 1]],
                          ipar[h[0]:h[1]], par[o[S_FB]:o[S_FB + 1]], ipar[h[1]:h[2]], par[o[S_CFG]:o[S_CFG + 1]],
                          par[o[S_GAINS]:o[S_GAINS + 1]].reshape((ipar[I_ROWS], 3)), par[o[S_SCAL]:o[S_SCAL + 1]],
                          par[o[S_PRM]:o[S_PRM + 1]], work, rec, par[o[S_M]:o[S_M + 1]].reshape((3, 3)),
                          par[o[S_C]:o[S_C + 1]].reshape((3, 3)), par[o[S_G]:o[S_G + 1]], par[o[S_WS]:o[S_WS + 1]],
                          row, ipar[I_CMD])


def _plant_damper_kink() -> bool:
    from hydroarm.sim.plant import STOP_DAMPER_KINK

    return STOP_DAMPER_KINK


def _dopri_no_trace() -> np.ndarray:
    from hydroarm.sim.plant import _NO_TRACE

    return _NO_TRACE


_NO_TABLE = np.zeros((1, 1))
_NO_VEC = np.zeros(1)
