"""The closed loop: plant (RK4 at dt_plant) + sensors + controller on a zero-order hold at dt_control.

``simulate(scenario, progress=True, viz=False)`` builds the plant (its own arm with the payload
schedule and any model error, its own actuator parameters), the controller with its nominal model
(the nominal URDF without payload and the paper's nominal actuators), the seeded sensor model and
the reference, then runs. At each control sample t_k = k·dt_control: the payload is set for
[t_k, t_k+1) (schedule times lie on the control grid, so changes fall exactly on step
boundaries), the sensors measure, the controller computes u, the sample is logged, and the plant
advances dt_control / dt_plant RK4 steps with u held. A NaN, an infinite value or a state past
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
from pathlib import Path

import numpy as np

from hydroarm import __version__
from hydroarm.errors import Interrupted, ScenarioError, SimulationDiverged, interrupt_handled
from hydroarm.sim import _rigid
from hydroarm.sim._rk4 import sample_terms, state_within
from hydroarm.sim.metrics import run_facts
from hydroarm.sim.plant import Plant
from hydroarm.sim.reference import callable_name, check_within_limits, evaluate_callable, evaluate_reference
from hydroarm.sim.result import SERIES, Result, check_memory
from hydroarm.sim.sensors import SensorModel

__all__ = ["build_controller", "build_plant", "resolve_urdf", "simulate"]

#: Physical bounds that stop a run (docs/parameters.md): |q̇| [rad/s] and pressure [Pa].
VELOCITY_BOUND = 20.0
PRESSURE_BOUND = 1.0e8

#: [s] of wall time between progress lines when stderr is not a terminal.
PROGRESS_INTERVAL = 10.0


def resolve_urdf(name: str) -> Path:
    """A shipped URDF name (``hydroarm.urdf``) or a path."""
    from hydroarm import urdf

    if name in urdf.VARIANTS:
        return urdf.path(name)
    p = Path(name).expanduser()
    if not p.is_file():
        raise ScenarioError(f"URDF {name!r} is neither a shipped variant ({', '.join(urdf.VARIANTS)}) nor a file")
    return p


def _scale_masses(arm, factor: float) -> None:
    import pinocchio as pin

    if factor == 1.0:
        return
    for i in range(1, arm.model.njoints):
        I = arm.model.inertias[i] if i != arm._payload_joint else arm._base_inertia
        scaled = pin.Inertia(I.mass * factor, I.lever, I.inertia * factor)
        if i == arm._payload_joint:
            arm._base_inertia = scaled
        else:
            arm.model.inertias[i] = scaled
    arm.set_payload(arm.payload_kg)


def build_plant(scenario) -> Plant:
    """The plant of a scenario (its arm, with mass error, and its actuators, with parameter error)."""
    from hydroarm.actuators import ArmActuators
    from hydroarm.arm import load_arm

    arm = load_arm(resolve_urdf(scenario.arm.urdf), payload_kg=scenario.payload.masses[0])
    _scale_masses(arm, scenario.arm.mass_scale)
    pl = scenario.plant
    acts = ArmActuators.paper(spool_dynamics=pl.valve_dynamics)
    changes = {}
    if pl.bulk_modulus_scale != 1.0:
        changes["bulk_modulus"] = acts.fluid.bulk_modulus * pl.bulk_modulus_scale
    if pl.flow_gain_scale != 1.0:
        for i, v in enumerate(acts.valves, start=1):
            changes[f"valve_{i}__flow_gain"] = v.flow_gain * pl.flow_gain_scale
    if pl.supply_bar != 100.0:  # the relief cracks 10 % above supply, as for the paper's 100 bar
        changes["supply_pressure"] = pl.supply_bar * 1e5
        changes["cracking_pressure"] = 1.1 * pl.supply_bar * 1e5
    if changes:
        acts = acts.replace(**changes)
    return Plant(arm, acts, joint_friction=pl.joint_friction)


def build_controller(scenario, name: str | None = None):
    """The scenario's controller with its own nominal model (no payload, nominal actuators)."""
    from hydroarm import control
    from hydroarm.actuators import ArmActuators
    from hydroarm.arm import load_arm

    c = scenario.controller
    model = load_arm(resolve_urdf(c.urdf))
    return control.make_controller(
        name or c.name, arm=model, actuators=ArmActuators.paper(), dt=scenario.dt_control,
        preset=c.preset, gains=c.gains, voltage_limit=c.voltage_limit,
    )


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
             realtime: bool = True, reference=None) -> Result:
    """Run a scenario; returns a :class:`Result` (raises SimulationDiverged with ``.result`` kept).

    ``reference``: a Python callable ``f(t) -> (q_d, qd_d, qdd_d)`` (t a float [s]; three
    3-vectors in rad, rad/s, rad/s²) used instead of the scenario's ``[reference]``; it is
    sampled once per control period before the run, and the saved scenario records
    ``reference.type = "user"`` with the callable's name. The reference (on every control sample)
    and the initial pose must lie within the plant URDF's joint limits (ScenarioError otherwise).
    """
    from hydroarm.control import Measurement, Reference

    sc = scenario
    if reference is not None:
        sc = _with_user_reference(sc, reference)
    plant = build_plant(sc)
    ctrl = controller if controller is not None else build_controller(sc, controller_name)
    sensors = SensorModel(sc.sensors, sc.dt_control, sc.seed)
    check_memory(sc)
    N = sc.n_control
    t = np.arange(N) * sc.dt_control
    q_d, qd_d, qdd_d = _reference_samples(sc, t, plant.arm, reference)
    if sc.initial.start == "reference":
        x = plant.initial_state(q_d[0], np.zeros(3))
    else:
        x = plant.initial_state(sc.initial.q, sc.initial.qd)
    arm = plant.arm
    nominal = getattr(ctrl, "model_arm", None)
    nominal_body = _compiled_body(nominal) if plant.body is not None else None
    terms = np.empty((3, 3))

    log = {k: np.zeros((N,) if c == 0 else (N, c)) for k, (c, _, _) in SERIES.items()}
    log["t"][:] = t
    log["q_d"][:], log["qd_d"][:], log["qdd_d"][:] = q_d, qd_d, qdd_d
    pay_times = list(zip(sc.payload.times, sc.payload.masses))
    next_pay = 1
    ctrl.reset()
    sensors.reset(x[0:3])
    view = _start_view(viz, arm, realtime)
    bar = _progress(N, progress and sc.duration * 0.2 > 1.0, f"{sc.name} [{getattr(ctrl, 'name', 'controller')}]",
                    sc.dt_control)
    status, message, k_end = "completed", "", N
    wall0, cpu0 = time.perf_counter(), time.process_time()
    qd_measured = sensors.measures_velocity
    dt, sub = sc.dt_plant, sc.substeps
    k = 0
    try:
        for k in range(N):
            tk = t[k]
            while next_pay < len(pay_times) and tk >= pay_times[next_pay][0] - 1e-12:
                plant.set_payload(pay_times[next_pay][1])
                next_pay += 1
            q, v, p = x[0:3], x[3:6], x[6:12]
            q_m, v_m, p_m = sensors.measure(q, v, p)
            cmd = ctrl.update(tk, Measurement(tk, q_m, v_m, p_m, qd_measured), Reference(q_d[k], qd_d[k], qdd_d[k]))
            u = np.asarray(cmd.u, float)
            if not np.isfinite(u).all():
                raise SimulationDiverged(f"t = {tk:.4f} [s]: controller returned a non-finite command u = {u}")
            _log_sample(log, k, x, u, q_m, cmd.diagnostics, plant, nominal, arm.payload_kg, nominal_body, terms)
            plant.step(x, u, dt, sub)
            if not state_within(x, VELOCITY_BOUND, PRESSURE_BOUND):
                _check(x, tk + sc.dt_control)
            if view is not None:
                view.update(tk, x[0:3], q_d[k], arm.payload_kg, force=(k == N - 1))
            if bar is not None:
                bar.update(1)
    except SimulationDiverged as exc:
        status, message, k_end = "diverged", str(exc), k + 1
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM raised as Interrupted: keep samples [0, k)
        interrupt_handled()
        signum = getattr(exc, "signum", 2)
        status, k_end = "interrupted", k
        message = f"{str(exc) or 'interrupted (SIGINT)'} at t = {k * sc.dt_control:.4f} [s]"
    finally:
        if bar is not None:
            bar.close()
        if view is not None and viz is True:  # a view the caller passed in stays open
            view.close()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    series = {key: val[:k_end] for key, val in log.items()}
    _kinematics(series, arm)
    meta = {"controller": getattr(ctrl, "name", type(ctrl).__name__), "wall_time_s": wall, "cpu_time_s": cpu,
            "hydroarm_version": __version__, "scenario": sc.name, **run_facts(arm, ctrl)}
    result = Result(series, sc.to_toml(), status, message, meta)
    if status == "interrupted":
        err = Interrupted(message, signum)
        err.result = result
        raise err
    if status != "completed":
        err = SimulationDiverged(message)
        err.result = result
        raise err
    return result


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


def _compiled_body(nominal):
    """The nominal arm as a compiled body (hydroarm.sim._rigid) for the load torque, or None
    where it is not a 3-joint serial Pinocchio chain (then the log uses Pinocchio)."""
    model = getattr(nominal, "model", None)
    if model is None or not callable(getattr(nominal, "inverse_dynamics", None)):
        return None
    try:
        return _rigid.pack_model(model)
    except (ValueError, AttributeError, TypeError):
        return None


def _check(x, t):
    """Raise SimulationDiverged naming what is wrong with x (called when state_within fails)."""
    if not np.isfinite(x).all():
        bad = ["q1", "q2", "q3", "qd1", "qd2", "qd3", "P1_1", "P2_1", "P1_2", "P2_2", "P1_3", "P2_3"]
        names = bad + [f"xs{i}" for i in range(len(x) - 12)]
        which = [names[i] for i in np.nonzero(~np.isfinite(x))[0]]
        raise SimulationDiverged(f"t = {t:.4f} [s]: state not finite ({', '.join(which)})")
    v = np.abs(x[3:6])
    if v.max() > VELOCITY_BOUND:
        j = int(np.argmax(v))
        raise SimulationDiverged(f"t = {t:.4f} [s]: joint {j + 1} velocity {x[3 + j]:.4g} [rad/s] is past "
                                 f"the bound ±{VELOCITY_BOUND:g} [rad/s]")
    p = x[6:12]
    if p.max() > PRESSURE_BOUND or p.min() < -PRESSURE_BOUND:
        j = int(np.argmax(np.abs(p)))
        raise SimulationDiverged(f"t = {t:.4f} [s]: chamber pressure {j} = {p[j]:.4g} [Pa] is past the bound")


def _log_sample(log, k, x, u, q_m, diag, plant, nominal, payload, nominal_body=None, terms=None):
    log["q"][k] = x[0:3]
    log["qd"][k] = x[3:6]
    log["q_meas"][k] = q_m
    log["p"][k] = x[6:12]
    log["u"][k] = u
    log["payload_kg"][k] = payload
    if nominal_body is not None:  # (only made for a compiled plant)
        # one compiled call: τ, x3 and the true load torque d of Eq. 2 (as the branch below)
        sample_terms(x, plant.prm, plant.fric, plant.spool, plant.body, nominal_body, terms)
        log["tau"][k] = terms[0]
        log["x3"][k] = terms[1]
        log["tau_load"][k] = terms[2]
    else:
        tau = plant.torques(x)
        log["tau"][k] = tau
        x3 = plant.actuator_forces(x)
        log["x3"][k] = x3
        if nominal is not None:
            # true load torque d of Eq. 2: what the nominal model needs beyond the hydraulic torque
            # J_a (A1 P1 − A2 P2); friction and end stops are part of d, as F_s, ΔF_d are in Eq. 2
            qdd = plant.arm.forward_dynamics(x[0:3], x[3:6], tau)
            _, ja = plant.actuators.actuator_positions(x[0:3])
            log["tau_load"][k] = nominal.inverse_dynamics(x[0:3], x[3:6], qdd) - ja * x3
    if diag is not None:
        for name in ("x3d", "d_hat", "K1", "Km", "s1", "s2", "saturated"):
            val = getattr(diag, name, None)
            if val is not None:
                log[name][k] = val


def _kinematics(series, arm):
    n = len(series["t"])
    ee = np.empty((n, 3))
    ee_d = np.empty((n, 3))
    for i in range(n):
        ee[i] = arm.ee_position(series["q"][i])
        ee_d[i] = arm.ee_position(series["q_d"][i])
    series["ee"], series["ee_d"] = ee, ee_d
