"""The closed loop: plant (RK4 at dt_plant) + sensors + controller on a zero-order hold at dt_control.

``simulate(scenario, progress=True, viz=False)`` builds the plant (its own arm with the payload
schedule and any model error, its own actuator parameters), the controller with its nominal model
(the nominal URDF without payload and the paper's nominal actuators), the seeded sensor model and
the reference, then runs. At each control sample t_k = k·dt_control: the payload is set for
[t_k, t_k+1) (schedule times lie on the control grid, so changes fall exactly on step
boundaries), the sensors measure (:class:`hydroarm.sensors.SensorModel`), the controller computes
u and the sample is logged (:class:`hydroarm.sim.step.ControlStep`, the step the rig loop runs
too), and the plant advances dt_control / dt_plant RK4 steps with u held. The log is one row per
sample (:data:`hydroarm.sim.step.SIM_COLUMNS`); τ, x3, the true load torque of Eq. 2 and the
end-effector positions are computed from the logged states after the loop, in compiled passes. A NaN, an infinite value or a state past
its physical bound stops the run with :class:`~hydroarm.errors.SimulationDiverged`; the result
up to then is kept (``result.status == "diverged"``) and attached to the exception.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from hydroarm import __version__
from hydroarm.errors import ScenarioError, SimulationDiverged
from hydroarm.sensors import SensorModel
from hydroarm.sim._rk4 import state_within
from hydroarm.sim.plant import Plant
from hydroarm.sim.reference import evaluate_reference
from hydroarm.sim.result import Result
from hydroarm.sim.step import (
    SIM_COLUMNS,
    ControlStep,
    Layout,
    ee_positions,
    plant_terms,
    unchecked_measurement,
    unchecked_reference,
)

__all__ = ["build_controller", "build_plant", "check_period", "nominal_arm", "resolve_urdf", "simulate"]

#: Physical bounds that stop a run (docs/parameters.md): |q̇| [rad/s] and pressure [Pa].
VELOCITY_BOUND = 20.0
PRESSURE_BOUND = 1.0e8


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


def build_controller(scenario, name=None, dt: float | None = None):
    """The scenario's controller (or ``name``: a registered name or ``module:Class``) at period
    ``dt`` [s] (default the scenario's dt_control), with its own nominal model (no payload,
    nominal actuators). The one factory of the simulator and the rig loop."""
    from hydroarm import control
    from hydroarm.actuators import ArmActuators
    from hydroarm.arm import load_arm

    c = scenario.controller
    model = load_arm(resolve_urdf(c.urdf))
    return control.make_controller(
        name or c.name, arm=model, actuators=ArmActuators.paper(),
        dt=scenario.dt_control if dt is None else float(dt),
        preset=c.preset, gains=c.gains, voltage_limit=c.voltage_limit,
    )


def nominal_arm(scenario, controller):
    """The controller's nominal arm for the true load torque of Eq. 2: its ``model_arm``, else the
    scenario's ``controller.urdf`` without payload."""
    arm = getattr(controller, "model_arm", None)
    if arm is not None:
        return arm
    from hydroarm.arm import load_arm

    return load_arm(resolve_urdf(scenario.controller.urdf))


def check_period(controller, dt: float, what: str) -> None:
    """A controller's period ``controller.dt`` [s] must be the loop's ``dt`` [s]."""
    cdt = getattr(controller, "dt", None)
    try:
        ok = cdt is not None and abs(float(cdt) - dt) <= 1e-9 * dt + 1e-12
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ScenarioError(f"controller period dt = {cdt!r} [s] differs from {what} = {dt:g} [s]")


def _progress(total: int, enabled: bool, desc: str):
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="sample", unit_scale=True, leave=False, mininterval=0.25)


def simulate(scenario, progress: bool = True, viz=False, controller=None, controller_name: str | None = None,
             realtime: bool = True) -> Result:
    """Run a scenario; returns a :class:`Result` (raises SimulationDiverged with ``.result`` kept).

    ``controller``: a controller object to run instead of the scenario's (anything with ``dt``
    [s], ``reset()`` and ``update(t, measurement, reference)``, see
    :class:`hydroarm.control.Controller`); its ``dt`` must be the scenario's dt_control.
    ``controller_name``: a registered name or ``module:Class`` instead of the scenario's.
    """
    sc = scenario
    plant = build_plant(sc)
    ctrl = controller if controller is not None else build_controller(sc, controller_name)
    check_period(ctrl, sc.dt_control, "the scenario's dt_control")
    sensors = SensorModel.from_scenario(sc)
    N = sc.n_control
    t = np.arange(N) * sc.dt_control
    q_d, qd_d, qdd_d = evaluate_reference(sc.reference, t, arm=plant.arm, q_start=np.asarray(sc.initial.q))
    x = plant.initial_state(sc.initial.q, sc.initial.qd)
    arm = plant.arm
    nominal = nominal_arm(sc, ctrl)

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
    pay_times = list(zip(sc.payload.times, sc.payload.masses))
    next_pay = 1
    ctrl.reset()
    sensors.reset()
    view = _start_view(viz, arm, realtime)
    bar = _progress(N, progress and sc.duration * 0.2 > 1.0, f"{sc.name} [{getattr(ctrl, 'name', 'controller')}]")
    status, message, k_end = "completed", "", N
    wall0 = time.perf_counter()
    qd_measured = sensors.measures_velocity
    dt, sub = sc.dt_plant, sc.substeps
    measure, (s_cfg, s_scal, s_est) = sensors.kernel, sensors.kernel_args
    noise = sensors.noise_rows(N)  # the stream of N samples, drawn at once
    seen = meas.view()
    seen.flags.writeable = False  # the controller gets read-only views of the measurement rows
    next_change = pay_times[1][0] - 1e-12 if len(pay_times) > 1 else np.inf
    k = 0
    try:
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
            if not state_within(x, VELOCITY_BOUND, PRESSURE_BOUND):
                _check(x, tk + sc.dt_control)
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
    rows = rows[:k_end]
    # the payload of [t_k, t_k+1), as set in the loop (PayloadSchedule.mass_at)
    at = np.searchsorted(np.asarray(sc.payload.times), t[:k_end] + 1e-12, side="right") - 1
    rows[:, layout["payload_kg"]] = np.asarray(sc.payload.masses)[at]
    terms = plant_terms(plant, nominal, rows[:, layout.block("STATE")], rows[:, layout["payload_kg"]])
    rows[:, layout["tau"]], rows[:, layout["x3"]], rows[:, layout["tau_load"]] = (
        terms[:, 0], terms[:, 1], terms[:, 2])
    series = layout.series(rows, k_end)
    _kinematics(series, arm)
    wall = time.perf_counter() - wall0  # the loop and the log's columns computed after it
    meta = {"controller": getattr(ctrl, "name", type(ctrl).__name__), "wall_time_s": wall,
            "hydroarm_version": __version__, "scenario": sc.name}
    result = Result(series, sc.to_toml(), status, message, meta)
    if status != "completed":
        err = SimulationDiverged(message)
        err.result = result
        raise err
    return result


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


def _kinematics(series, arm):
    series["ee"] = ee_positions(arm, series["q"])
    series["ee_d"] = ee_positions(arm, series["q_d"])
