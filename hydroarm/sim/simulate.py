"""The closed loop: plant (RK4 at dt_plant) + sensors + controller on a zero-order hold at dt_control.

``simulate(scenario, progress=True, viz=False)`` builds the plant (its own arm with the payload
schedule and any model error, its own actuator parameters), the controller with its nominal model
(the scenario's controller machine: its URDF without payload and its hydraulics, see
:mod:`hydroarm.sim.machine`), the seeded sensor model and the reference, then runs. At each
control sample t_k = k·dt_control: the payload is set for [t_k, t_k+1) (schedule times lie on
the control grid, so changes fall exactly on step boundaries), the sensors measure, the
controller computes u, the sample is logged, and the plant advances dt_control / dt_plant RK4
steps with u held. A NaN, an infinite value or a state past
its physical bound stops the run with :class:`~hydroarm.errors.SimulationDiverged`; the result
up to then is kept (``result.status == "diverged"``) and attached to the exception.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from hydroarm import __version__
from hydroarm.errors import ScenarioError, SimulationDiverged
from hydroarm.sim import _rigid
from hydroarm.sim._rk4 import sample_terms, state_within
from hydroarm.sim.machine import controller_machine, plant_machine, resolve_urdf, resolved_scenario
from hydroarm.sim.metrics import run_facts
from hydroarm.sim.plant import Plant
from hydroarm.sim.reference import callable_name, check_within_limits, evaluate_callable, evaluate_reference
from hydroarm.sim.result import SERIES, Result
from hydroarm.sim.sensors import SensorModel

__all__ = ["build_controller", "build_nominal", "build_plant", "divergence_bounds", "resolve_urdf", "simulate"]

#: Divergence bounds from the machine (docs/parameters.md): a run stops when a joint is faster
#: than VELOCITY_BOUND_FACTOR × the largest unloaded speed its valve gives at supply pressure
#: over the joint's range, or a chamber pressure exceeds PRESSURE_BOUND_FACTOR × the relief's
#: cracking pressure (or anything is NaN / inf).
VELOCITY_BOUND_FACTOR = 3.0
PRESSURE_BOUND_FACTOR = 10.0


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


def build_controller(scenario, name: str | None = None):
    """The scenario's controller with its own nominal model (no payload, nominal actuators)."""
    from hydroarm import control

    c = scenario.controller
    model, acts = build_nominal(scenario)
    return control.make_controller(
        name or c.name, arm=model, actuators=acts, dt=scenario.dt_control,
        preset=c.preset, gains=c.gains, voltage_limit=c.voltage_limit,
    )


def _progress(total: int, enabled: bool, desc: str):
    if not enabled or not sys.stderr.isatty():
        return None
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
    N = sc.n_control
    t = np.arange(N) * sc.dt_control
    q_d, qd_d, qdd_d = _reference_samples(sc, t, plant.arm, reference)
    if sc.initial.start == "reference":
        x = plant.initial_state(q_d[0], np.zeros(3))
    else:
        x = plant.initial_state(sc.initial.q, sc.initial.qd)
    arm = plant.arm
    nominal, nominal_acts = build_nominal(sc)
    nominal_body = _compiled_body(nominal)
    terms = np.empty((3, 3))

    log = {k: np.zeros((N,) if c == 0 else (N, c)) for k, (c, _, _) in SERIES.items()}
    log["t"][:] = t
    log["q_d"][:], log["qd_d"][:], log["qdd_d"][:] = q_d, qd_d, qdd_d
    pay_times = list(zip(sc.payload.times, sc.payload.masses, strict=True))
    next_pay = 1
    ctrl.reset()
    sensors.reset(x[0:3])
    view = _start_view(viz, arm, realtime)
    bar = _progress(N, progress and sc.duration * 0.2 > 1.0, f"{sc.name} [{getattr(ctrl, 'name', 'controller')}]")
    status, message, k_end = "completed", "", N
    wall0, cpu0 = time.perf_counter(), time.process_time()
    qd_measured = sensors.measures_velocity
    dt, sub = sc.dt_plant, sc.substeps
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
            _log_sample(log, k, x, u, q_m, cmd.diagnostics, plant, nominal, arm.payload_kg, nominal_body, terms,
                        nominal_acts)
            plant.step(x, u, dt, sub)
            if not state_within(x, *plant.bounds):
                _check(x, tk + sc.dt_control, *plant.bounds)
            if view is not None:
                view.update(tk, x[0:3], q_d[k], arm.payload_kg, force=(k == N - 1))
            if bar is not None:
                bar.update(1)
    except SimulationDiverged as exc:
        status, message, k_end = "diverged", str(exc), k + 1
    finally:
        if bar is not None:
            bar.close()
        if view is not None and viz is True:  # a view the caller passed in stays open
            view.close()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    series = {key: val[:k_end] for key, val in log.items()}
    _kinematics(series, arm)
    meta = {"controller": getattr(ctrl, "name", type(ctrl).__name__), "wall_time_s": wall, "cpu_time_s": cpu,
            "hydroarm_version": __version__, "scenario": sc.name, "integration": plant.integration_stats(),
            **run_facts(arm, ctrl)}
    result = Result(series, resolved_scenario(sc).to_toml(), status, message, meta)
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


def _log_sample(log, k, x, u, q_m, diag, plant, nominal, payload, nominal_body=None, terms=None, nominal_acts=None):
    log["q"][k] = x[0:3]
    log["qd"][k] = x[3:6]
    log["q_meas"][k] = q_m
    log["p"][k] = x[6:12]
    log["u"][k] = u
    log["payload_kg"][k] = payload
    if nominal_body is not None:  # (None for a nominal arm that is not a 3-joint serial chain)
        # one compiled call: τ, x3 and the true load torque d of Eq. 2 (as the branch below)
        nominal_prm = plant.prm if nominal_acts is None else nominal_acts.packed_params
        sample_terms(x, plant.prm, plant.fric, plant.spool, plant.body, nominal_body, nominal_prm, terms)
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
            # J_a and x3 are the nominal actuators' (the controller's terms), the pressures the plant's
            qdd = plant.arm.forward_dynamics(x[0:3], x[3:6], tau)
            acts = plant.actuators if nominal_acts is None else nominal_acts
            _, ja = acts.actuator_positions(x[0:3])
            log["tau_load"][k] = nominal.inverse_dynamics(x[0:3], x[3:6], qdd) - ja * acts.actuator_forces(x[6:12])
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
