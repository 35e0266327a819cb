"""The closed loop: plant (RK4 at dt_plant) + sensors + controller on a zero-order hold at dt_control.

``simulate(scenario, progress=True, viz=False)`` builds the plant (its own arm with the payload
schedule and any model error, its own actuator parameters), the controller with its nominal model
(the scenario's controller machine: its URDF without payload and its hydraulics, see
:mod:`hydroarm.sim.machine`), the seeded sensor model and the reference, then runs. At each
control sample t_k = k·dt_control: the payload is set for [t_k, t_k+1) (schedule times lie on
the control grid, so changes fall exactly on step boundaries), the sensors measure
(:class:`hydroarm.sensors.SensorModel`), the controller computes u and the sample is logged
(:class:`hydroarm.sim.step.ControlStep`, the step the rig loop runs too), and the plant advances
one control period with u held (RK4 at dt_plant, or the scenario's error-controlled integrator).
For the built-in controllers these periods run in compiled blocks (:mod:`hydroarm.sim._loop`, up
to :data:`BLOCK` periods per call, Python between blocks for payload changes, progress, the live
view and Ctrl-C); ``simulate(..., compiled=False)`` and any other controller run them one Python
iteration each. The log is one row per sample (:data:`hydroarm.sim.step.SIM_COLUMNS`); τ, x3, the true load
torque of Eq. 2 and the end-effector positions are computed from the logged states after the
loop, in compiled passes. A NaN, an infinite value or a state past
its physical bound stops the run with :class:`~hydroarm.errors.SimulationDiverged`; the result
up to then is kept (``result.status == "diverged"``) and attached to the exception. Ctrl-C
(KeyboardInterrupt) or SIGTERM (when the caller turned it into
:class:`~hydroarm.errors.Interrupted`, as the CLI does) during the loop does the same: the samples
before the stop are kept (``result.status == "interrupted"``) and attached to the
:class:`~hydroarm.errors.Interrupted` raised.

Before anything is allocated, the run's memory is estimated
(:func:`~hydroarm.sim.result.log_bytes`: the log holds every series of
:data:`~hydroarm.sim.result.SERIES` for every control sample, about 0.7 kB per sample) and a run
that would not fit in the memory available is refused with a
:class:`~hydroarm.errors.ScenarioError` giving the size. Progress goes to stderr: a tqdm bar on a
terminal; elsewhere (a log file, a notebook) a start line with the simulated duration and a line
every :data:`PROGRESS_INTERVAL` seconds of wall time.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from hydroarm import __version__
from hydroarm.errors import Interrupted, ScenarioError, SimulationDiverged, interrupt_handled
from hydroarm.sensors import SensorModel
from hydroarm.sim import _loop
from hydroarm.sim._rk4 import state_within
from hydroarm.sim.machine import controller_machine, plant_machine, resolve_urdf, resolved_scenario
from hydroarm.sim.metrics import run_facts
from hydroarm.sim.plant import Plant
from hydroarm.sim.reference import callable_name, check_within_limits, evaluate_callable, evaluate_reference
from hydroarm.sim.result import Result, check_memory
from hydroarm.sim.step import (
    SIM_COLUMNS,
    ControlStep,
    Layout,
    ee_positions,
    plant_terms,
    unchecked_measurement,
    unchecked_reference,
)

__all__ = ["build_controller", "build_nominal", "build_plant", "check_period", "divergence_bounds", "resolve_urdf",
           "simulate"]

#: Divergence bounds from the machine (docs/parameters.md): a run stops when a joint is faster
#: than VELOCITY_BOUND_FACTOR × the largest unloaded speed its valve gives at supply pressure
#: over the joint's range, or a chamber pressure exceeds PRESSURE_BOUND_FACTOR × the relief's
#: cracking pressure (or anything is NaN / inf).
VELOCITY_BOUND_FACTOR = 3.0
PRESSURE_BOUND_FACTOR = 10.0

#: [s] of wall time between progress lines when stderr is not a terminal.
PROGRESS_INTERVAL = 10.0


def divergence_bounds(plant) -> tuple[np.ndarray, float]:
    """(|q̇| bound per joint (3,) [rad/s], |P| bound [Pa]) of a plant's machine."""
    from hydroarm.actuators.hydraulics import joint_figures

    figs = joint_figures(plant.actuators, plant.arm.lower_limits, plant.arm.upper_limits)
    v = np.array([VELOCITY_BOUND_FACTOR * f.max_speed for f in figs])
    return v, PRESSURE_BOUND_FACTOR * plant.actuators.relief.cracking_pressure


def _scale_masses(arm, factor: float) -> None:
    import pinocchio as pin

    if factor == 1.0:
        return
    for i in range(1, arm.model.njoints):
        inertia = arm.model.inertias[i] if i != arm._payload_joint else arm._base_inertia
        scaled = pin.Inertia(inertia.mass * factor, inertia.lever, inertia.inertia * factor)
        if i == arm._payload_joint:
            arm._base_inertia = scaled
        else:
            arm.model.inertias[i] = scaled
    arm.set_payload(arm.payload_kg)


def build_plant(scenario) -> Plant:
    """The plant of a scenario: its machine (hydroarm.sim.machine: URDF, hydraulics, overrides,
    checked), the arm's mass error, and the divergence bounds (``plant.bounds``)."""
    m = plant_machine(scenario)
    _scale_masses(m.arm, scenario.arm.mass_scale)
    plant = Plant(m.arm, m.actuators, joint_friction=scenario.plant.joint_friction)
    plant.bounds = divergence_bounds(plant)
    ig = scenario.integrator
    plant.set_integrator(ig.method, rtol=ig.rtol, atol=ig.atol, max_step=ig.max_step, stop_events=ig.stop_events,
                         controller=ig.step_controller)
    return plant


def build_nominal(scenario):
    """(arm, actuators) of the controller's nominal machine (no payload), from the scenario."""
    m = controller_machine(scenario)
    return m.arm, m.actuators


def build_controller(scenario, name=None, dt: float | None = None):
    """The scenario's controller (or ``name``: a registered name or ``module:Class``) at period
    ``dt`` [s] (default the scenario's dt_control), with its own nominal model (no payload,
    nominal actuators). The one factory of the simulator and the rig loop."""
    from hydroarm import control

    c = scenario.controller
    model, acts = build_nominal(scenario)
    return control.make_controller(
        name or c.name, arm=model, actuators=acts,
        dt=scenario.dt_control if dt is None else float(dt),
        preset=c.preset, gains=c.gains, voltage_limit=c.voltage_limit,
    )


def check_period(controller, dt: float, what: str) -> None:
    """A controller's period ``controller.dt`` [s] must be the loop's ``dt`` [s]."""
    cdt = getattr(controller, "dt", None)
    try:
        ok = cdt is not None and abs(float(cdt) - dt) <= 1e-9 * dt + 1e-12
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ScenarioError(f"controller period dt = {cdt!r} [s] differs from {what} = {dt:g} [s]")


class _LineProgress:
    """Progress for a stderr that is not a terminal: a start line, then one line every
    ``interval`` seconds of wall time (the clock is read once per 1000 samples)."""

    def __init__(self, total: int, desc: str, dt: float, interval: float | None = None) -> None:
        self.total, self.desc, self.dt = total, desc, dt
        self.interval = PROGRESS_INTERVAL if interval is None else interval
        self.n = 0
        self.t0 = self.last = time.perf_counter()
        print(f"{desc}: simulating {total * dt:g} [s] ({total} control samples) ...", file=sys.stderr, flush=True)

    def update(self, k: int = 1) -> None:
        self.n += k
        if self.n % 1000 == 0:
            now = time.perf_counter()
            if now - self.last >= self.interval:
                self.last = now
                rate = self.n * self.dt / (now - self.t0)
                left = (self.total - self.n) * self.dt / rate if rate > 0 else float("nan")
                print(f"{self.desc}: {self.n * self.dt:g} of {self.total * self.dt:g} [s] simulated "
                      f"({100 * self.n / self.total:.0f} %), about {left:.0f} [s] left", file=sys.stderr, flush=True)

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool, desc: str, dt: float = 1.0):
    if not enabled:
        return None
    if not sys.stderr.isatty():
        return _LineProgress(total, desc, dt)
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="sample", unit_scale=True, leave=False, mininterval=0.25)


def simulate(scenario, progress: bool = True, viz=False, controller=None, controller_name: str | None = None,
             realtime: bool = True, reference=None, compiled: bool = True) -> Result:
    """Run a scenario; returns a :class:`Result` (raises SimulationDiverged with ``.result`` kept).

    ``reference``: a Python callable ``f(t) -> (q_d, qd_d, qdd_d)`` (t a float [s]; three
    3-vectors in rad, rad/s, rad/s²) used instead of the scenario's ``[reference]``; it is
    sampled once per control period before the run, and the saved scenario records
    ``reference.type = "user"`` with the callable's name. The reference (on every control sample)
    and the initial pose must lie within the plant URDF's joint limits (ScenarioError otherwise).

    ``controller``: a controller object to run instead of the scenario's (anything with ``dt``
    [s], ``reset()`` and ``update(t, measurement, reference)``, see
    :class:`hydroarm.control.Controller`); its ``dt`` must be the scenario's dt_control.
    ``controller_name``: a registered name or ``module:Class`` instead of the scenario's.

    ``compiled``: run the built-in controllers' periods in compiled blocks
    (:mod:`hydroarm.sim._loop`; the same series to round-off, several times less time around the
    plant); False runs every controller through the Python loop, one call per period.
    """
    sc = scenario
    if reference is not None:
        sc = _with_user_reference(sc, reference)
    plant = build_plant(sc)
    ctrl = controller if controller is not None else build_controller(sc, controller_name)
    check_period(ctrl, sc.dt_control, "the scenario's dt_control")
    sensors = SensorModel.from_scenario(sc)
    check_memory(sc)
    N = sc.n_control
    t = np.arange(N) * sc.dt_control
    q_d, qd_d, qdd_d = _reference_samples(sc, t, plant.arm, reference)
    if sc.initial.start == "reference":
        x = plant.initial_state(q_d[0], np.zeros(3))
    else:
        x = plant.initial_state(sc.initial.q, sc.initial.qd)
    arm = plant.arm
    nominal = build_nominal(sc)  # the true load torque of Eq. 2 is against the scenario's nominal machine

    layout = Layout(SIM_COLUMNS)
    rows = np.zeros((N, layout.width))
    rows[:, layout["t"]] = t
    ref = rows[:, layout.block("REF")]
    ref[:, 0:3], ref[:, 3:6], ref[:, 6:9] = q_d, qd_d, qdd_d
    if not np.isfinite(ref).all():
        raise ScenarioError(f"reference {sc.reference.type!r} is not finite on the run's time grid")
    q_ro, qd_ro, qdd_ro = (np.array(a) for a in (q_d, qd_d, qdd_d))
    for a in (q_ro, qd_ro, qdd_ro):
        a.setflags(write=False)
    states = rows[:, layout.block("STATE")]
    meas = rows[:, layout.block("MEAS")]
    control = ControlStep(ctrl, layout).run
    pay_times = list(zip(sc.payload.times, sc.payload.masses, strict=True))
    next_pay = 1
    ctrl.reset()
    sensors.reset()
    status, message, k_end = "completed", "", N
    wall0, cpu0 = time.perf_counter(), time.process_time()
    qd_measured = sensors.measures_velocity
    dt, sub = sc.dt_plant, sc.substeps
    measure, (s_cfg, s_scal, s_est) = sensors.kernel, sensors.kernel_args
    noise = sensors.noise_rows(N)  # the stream of N samples, drawn at once
    seen = meas.view()
    seen.flags.writeable = False  # the controller gets read-only views of the measurement rows
    next_change = pay_times[1][0] - 1e-12 if len(pay_times) > 1 else np.inf
    k = 0
    view = bar = None
    loop = _loop.loop_for(ctrl, plant, sensors, layout) if compiled else None
    try:  # (the view and the progress start inside: an interrupt from here on keeps the samples so far)
        view = _start_view(viz, arm, realtime)
        bar = _progress(N, progress and sc.duration * 0.2 > 1.0, f"{sc.name} [{getattr(ctrl, 'name', 'controller')}]",
                        sc.dt_control)
        if loop is not None:
            k = _run_compiled(loop, ctrl, plant, x, rows, noise, t, sc, pay_times, seen, qd_measured,
                              (q_ro, qd_ro, qdd_ro), view, bar, q_d)
        else:
            for k, tk in enumerate(t.tolist()):
                if tk >= next_change:
                    while next_pay < len(pay_times) and tk >= pay_times[next_pay][0] - 1e-12:
                        plant.set_payload(pay_times[next_pay][1])
                        next_pay += 1
                    next_change = pay_times[next_pay][0] - 1e-12 if next_pay < len(pay_times) else np.inf
                states[k] = x[0:12]
                measure(tk, x, noise[k], s_cfg, s_scal, s_est, meas[k])
                u = control(rows[k], tk, unchecked_measurement(tk, seen[k], qd_measured),
                            unchecked_reference(q_ro[k], qd_ro[k], qdd_ro[k]))
                plant.step(x, u, dt, sub)
                if not state_within(x, *plant.bounds):
                    _check(x, tk + sc.dt_control, *plant.bounds)
                if view is not None:
                    view.update(tk, x[0:3], q_d[k], arm.payload_kg, force=(k == N - 1))
                if bar is not None:
                    bar.update(1)
    except SimulationDiverged as exc:
        if loop is not None:
            k = loop.failed_at
        status, message, k_end = "diverged", str(exc), k + 1
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM raised as Interrupted: keep samples [0, k)
        interrupt_handled()
        if loop is not None:
            k = int(loop.prog[0])  # the periods the compiled loop completed
        signum = getattr(exc, "signum", 2)
        status, k_end = "interrupted", k
        message = f"{str(exc) or 'interrupted (SIGINT)'} at t = {k * sc.dt_control:.4f} [s]"
    finally:
        if bar is not None:
            bar.close()
        if view is not None and viz is True:  # a view the caller passed in stays open
            view.close()
    rows = rows[:k_end]
    # the payload of [t_k, t_k+1), as set in the loop (PayloadSchedule.mass_at)
    at = np.searchsorted(np.asarray(sc.payload.times), t[:k_end] + 1e-12, side="right") - 1
    rows[:, layout["payload_kg"]] = np.asarray(sc.payload.masses)[at]
    terms = plant_terms(plant, nominal, rows[:, layout.block("STATE")], rows[:, layout["payload_kg"]])
    rows[:, layout["tau"]], rows[:, layout["x3"]], rows[:, layout["tau_load"]] = (
        terms[:, 0], terms[:, 1], terms[:, 2])
    series = layout.series(rows, k_end)
    _kinematics(series, arm)
    # the loop and the log's columns computed after it
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    meta = {"controller": getattr(ctrl, "name", type(ctrl).__name__), "wall_time_s": wall, "cpu_time_s": cpu,
            "hydroarm_version": __version__, "scenario": sc.name, "integration": plant.integration_stats(),
            **run_facts(arm, ctrl)}
    result = Result(series, resolved_scenario(sc).to_toml(), status, message, meta)
    if status == "interrupted":
        err = Interrupted(message, signum)
        err.result = result
        raise err
    if status != "completed":
        err = SimulationDiverged(message)
        err.result = result
        raise err
    return result


#: Periods per compiled block: progress, the live view and Ctrl-C are served between blocks.
BLOCK = 1000
#: [s] of simulated time per compiled block while a live view is open (its frames, its pacing).
VIEW_BLOCK_S = 0.02


def _run_compiled(loop, ctrl, plant, x, rows, noise, t, sc, pay_times, seen, qd_measured, refs, view, bar, q_d):
    """The periods of a run in compiled blocks (:mod:`hydroarm.sim._loop`), split at payload
    changes (the plant's body is re-packed between blocks) and every :data:`BLOCK` periods;
    raises what the Python loop raises, with ``loop.failed_at`` the period it failed at.
    Returns the index of the last period, as the Python loop leaves ``k``."""
    N = len(t)
    tl = t.tolist()
    noise = np.ascontiguousarray(noise)
    block = max(1, round(VIEW_BLOCK_S / sc.dt_control)) if view is not None else BLOCK
    dt_c = sc.dt_control
    next_pay = 1
    next_change = pay_times[1][0] - 1e-12 if len(pay_times) > 1 else np.inf
    k = 0
    while k < N:
        if tl[k] >= next_change:
            while next_pay < len(pay_times) and tl[k] >= pay_times[next_pay][0] - 1e-12:
                plant.set_payload(pay_times[next_pay][1])
                next_pay += 1
            next_change = pay_times[next_pay][0] - 1e-12 if next_pay < len(pay_times) else np.inf
        k1 = min(N, (k // block + 1) * block, int(np.searchsorted(t, next_change, side="left")))
        status = loop.run(k, k1, x, rows, noise, sc.dt_plant, sc.substeps)
        done = int(loop.prog[0])
        if status != _loop.DONE:
            loop.failed_at = done if status == _loop.CONTROL else done - 1
            kf = loop.failed_at
            if status == _loop.CONTROL:
                q_ro, qd_ro, qdd_ro = refs
                ctrl.loop_error(int(loop.prog[1]), tl[kf], unchecked_measurement(tl[kf], seen[kf], qd_measured),
                                unchecked_reference(q_ro[kf], qd_ro[kf], qdd_ro[kf]))
            elif status == _loop.HOLD:
                raise SimulationDiverged(loop.hold_message(sc.dt_plant * sc.substeps))
            else:
                _check(x, tl[kf] + dt_c, *plant.bounds)
            raise SimulationDiverged(f"t = {tl[kf] + dt_c:.4f} [s]: the compiled loop stopped (status {status}, "
                                     f"controller status {int(loop.prog[1])})")
        if view is not None:
            view.update(tl[done - 1], x[0:3], q_d[done - 1], plant.arm.payload_kg, force=(done == N))
        if bar is not None:
            bar.update(done - k)
        k = done
    return N - 1


def _with_user_reference(sc, f):
    import dataclasses

    if not callable(f):
        raise ScenarioError(f"simulate(reference=...): expected a callable t -> (q_d, qd_d, qdd_d), got {f!r}")
    ref = dataclasses.replace(sc.reference, type="user", source=callable_name(f))
    return dataclasses.replace(sc, reference=ref)


def _reference_samples(sc, t, arm, f):
    """q_d, q̇_d, q̈_d on the control grid, checked against the plant's joint limits."""
    if f is not None:
        q_d, qd_d, qdd_d = evaluate_callable(f, t)
    else:
        q_d, qd_d, qdd_d = evaluate_reference(sc.reference, t, arm=arm, q_start=np.asarray(sc.initial.q))
    lo, hi = arm.lower_limits, arm.upper_limits
    if sc.initial.start == "state":
        check_within_limits(np.asarray(sc.initial.q), [0.0], lo, hi, what="initial.q")
    check_within_limits(q_d, t, lo, hi, what=f"reference ({sc.reference.source or sc.reference.type})")
    return q_d, qd_d, qdd_d


def _start_view(viz, arm, realtime):
    if not viz:
        return None
    if viz is not True:  # an object with update/close supplied by the caller
        return viz
    from hydroarm.viz import LiveView

    view = LiveView.try_start(arm, realtime=realtime)
    if view is not None:
        print(f"live view: {view.url}", file=sys.stderr, flush=True)
    return view


_STATE_NAMES = ["q1", "q2", "q3", "qd1", "qd2", "qd3", "P1_1", "P2_1", "P1_2", "P2_2", "P1_3", "P2_3"]


def _check(x, t, v_bound, p_bound):
    """Raise SimulationDiverged naming what is wrong with x and the bound it crossed (called
    when state_within fails)."""
    names = _STATE_NAMES + [f"xs{i}" for i in range(len(x) - 12)]
    if not np.isfinite(x).all():
        which = [names[i] for i in np.nonzero(~np.isfinite(x))[0]]
        raise SimulationDiverged(f"t = {t:.4f} [s]: state not finite ({', '.join(which)})")
    v = np.abs(x[3:6]) / np.asarray(v_bound)
    if v.max() > 1.0:
        j = int(np.argmax(v))
        raise SimulationDiverged(
            f"t = {t:.4f} [s]: joint {j + 1} velocity {x[3 + j]:.4g} [rad/s] is past the bound ±{v_bound[j]:.4g} "
            f"[rad/s] ({VELOCITY_BOUND_FACTOR:g} × the largest unloaded speed its valve gives)")
    p = x[6:12]
    if np.abs(p).max() > p_bound:
        j = int(np.argmax(np.abs(p)))
        raise SimulationDiverged(f"t = {t:.4f} [s]: chamber pressure {names[6 + j]} = {p[j]:.4g} [Pa] is past "
                                 f"the bound ±{p_bound:.4g} [Pa] ({PRESSURE_BOUND_FACTOR:g} × the relief's "
                                 f"cracking pressure)")


def _kinematics(series, arm):
    series["ee"] = ee_positions(arm, series["q"])
    series["ee_d"] = ee_positions(arm, series["q_d"])
