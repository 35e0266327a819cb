"""Closed loops for the controller tests, written here independently of hydroarm.sim.simulate.

Three plants, each driven by a controller through :class:`Measurement` → ``update`` → command:

- ``ideal_torque``: the rigid arm (Pinocchio ABA) driven by τ = J_a x3d, the controller's own
  desired torque, clipped to the URDF effort limits (a torque source with limits); our RK4,
  τ held over the control period. The measured pressures are the (P1, P2) with
  P1 + P2 = Ps + Pr that give x3 = τ/J_a, so the controller's x3 is the applied torque.
- ``ideal_actuator``: Eq. 15–16 as the plant: state (q, q̇, x3) with ẋ3 = F1 q̇ + F2 U (the
  nominal actuator terms from ``ArmActuators.control_terms``, pressures as above), τ = J_a x3.
  Nominal model = plant: no disturbance, so V2 of Eq. 31 applies.
- ``hydraulic``: :class:`hydroarm.sim.plant.Plant` with ``ArmActuators.paper()``.
"""

from __future__ import annotations

import math

import numpy as np
from hydroarm.control.interface import Measurement, Reference

Q0 = np.array([0.1, 0.6, 0.8])  # [rad] Sec. 4 initial state
PS = 100.0e5  # [Pa] Table 4
PR = 2.0e5  # [Pa] Table 4


def sine_reference(t: float):
    """Sec. 4 Case 2: q1d = 60 sin(πt/5 − π/2)°, q2d = 40 sin(…) + 60°, q3d = 60 sin(…) + 90°."""
    w = math.pi / 5.0
    a = w * t - math.pi / 2.0
    amp = np.radians([60.0, 40.0, 60.0])
    off = np.radians([0.0, 60.0, 90.0])
    return Reference(off + amp * math.sin(a), amp * w * math.cos(a), -amp * w * w * math.sin(a))


def pressures_for(acts, q, x3) -> np.ndarray:
    """(6,) chamber pressures with A1 P1 − A2 P2 = x3 and P1 + P2 = Ps + Pr (no range check)."""
    p = np.empty(6)
    for i, act in enumerate(acts.actuators):
        a1, a2 = act.area_1, act.area_2
        p1 = (x3[i] + a2 * (PS + PR)) / (a1 + a2)
        p[2 * i], p[2 * i + 1] = p1, PS + PR - p1
    return p


def _rk4(f, x, h):
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


class Log:
    """Per-sample records as arrays (``log.t``, ``log.q``, ``log.e``, …)."""

    def __init__(self) -> None:
        self._rows: dict[str, list] = {}

    def add(self, **values) -> None:
        for k, v in values.items():
            self._rows.setdefault(k, []).append(np.array(v, dtype=float))

    def __getattr__(self, name):
        try:
            return np.array(self._rows[name])
        except KeyError:
            raise AttributeError(name) from None

    def window(self, name: str, t0: float, t1: float) -> np.ndarray:
        t = self.t
        return getattr(self, name)[(t >= t0) & (t < t1)]


def _record(log, t, ctrl, cmd, q, qd, ref, M):
    d = cmd.diagnostics
    s1 = np.asarray(d.s1)
    s2 = np.asarray(d.s2)
    ups = getattr(ctrl, "upsilon2", np.zeros(3))
    gam = np.array(ctrl.gains.Gamma) if hasattr(ctrl, "gains") else np.zeros(3)
    V1 = 0.5 * s1 @ M @ s1
    V2 = V1 + 0.5 * s2 @ s2 + 0.5 * ups @ (gam * ups)  # Eq. 31
    log.add(t=t, q=q, qd=qd, q_d=ref.q_d, e=q - ref.q_d, u=cmd.u, s1=s1, s2=s2, x3d=d.x3d, sat=d.saturated,
            K1=d.K1, Km=d.Km, d_hat=d.d_hat, ups=ups, V1=V1, V2=V2)


def ideal_torque(ctrl, arm, acts, T: float, dt: float = 1e-3, substeps: int = 4, reference=sine_reference):
    """Run ``ctrl`` on the ideal-torque arm for T [s] from Q0 (module docstring)."""
    q, qd = Q0.copy(), np.zeros(3)
    lim = arm.effort_limits
    tau = np.clip(arm.gravity(q), -lim, lim)
    ctrl.reset()
    log = Log()
    h = dt / substeps
    for k in range(int(round(T / dt))):
        t = k * dt
        _, ja = acts.actuator_positions(q)
        p = pressures_for(acts, q, tau / ja)
        ref = reference(t)
        cmd = ctrl.update(t, Measurement(t, q, qd, p), ref)
        _record(log, t, ctrl, cmd, q, qd, ref, arm.mass_matrix(q))
        _, ja = acts.actuator_positions(q)
        tau = np.clip(ja * np.asarray(cmd.diagnostics.x3d), -lim, lim)
        x = np.concatenate([q, qd])
        for _ in range(substeps):
            x = _rk4(lambda x, tau=tau: np.concatenate([x[3:], arm.forward_dynamics(x[:3], x[3:], tau)]), x, h)
        q, qd = x[:3], x[3:]
    return log


def ideal_actuator(ctrl, arm, acts, T: float, dt: float = 1e-3, substeps: int = 10, reference=sine_reference,
                   q0=Q0):
    """Run ``ctrl`` on the Eq. 15–16 plant (module docstring) from q0, at rest, holding gravity."""
    q, qd = np.array(q0, float), np.zeros(3)
    _, ja = acts.actuator_positions(q)
    x3 = arm.gravity(q) / ja
    ctrl.reset()
    log = Log()
    h = dt / substeps

    def f(x, u):
        q, qd, x3 = x[0:3], x[3:6], x[6:9]
        _, ja = acts.actuator_positions(q)
        p = pressures_for(acts, q, x3)
        terms = acts.control_terms(q, qd, p, u)
        return np.concatenate([qd, arm.forward_dynamics(q, qd, ja * x3), terms.F1 * qd + terms.F2 * u])

    for k in range(int(round(T / dt))):
        t = k * dt
        ref = reference(t)
        cmd = ctrl.update(t, Measurement(t, q, qd, pressures_for(acts, q, x3)), ref)
        _record(log, t, ctrl, cmd, q, qd, ref, arm.mass_matrix(q))
        u = np.asarray(cmd.u)
        x = np.concatenate([q, qd, x3])
        for _ in range(substeps):
            x = _rk4(lambda x, u=u: f(x, u), x, h)
        q, qd, x3 = x[0:3], x[3:6], x[6:9]
    return log


def hydraulic(ctrl, plant, T: float, dt: float = 1e-3, h: float = 1e-4, reference=sine_reference, q0=Q0,
              block=None):
    """Run ``ctrl`` on the hydraulic plant for T [s] from q0 at rest (pressures holding gravity).

    ``block = (t0, t1)`` holds the joints where they are over [t0, t1) (a blocked arm: velocities
    zeroed and angles restored after every control period, pressures free).
    """
    x = plant.initial_state(q0, np.zeros(3))
    ctrl.reset()
    log = Log()
    sub = int(round(dt / h))
    held = None
    for k in range(int(round(T / dt))):
        t = k * dt
        ref = reference(t)
        q, qd, p = x[0:3].copy(), x[3:6].copy(), x[6:12].copy()
        cmd = ctrl.update(t, Measurement(t, q, qd, p), ref)
        _record(log, t, ctrl, cmd, q, qd, ref, plant.arm.mass_matrix(q))
        log.add(p=p)
        plant.step(x, np.asarray(cmd.u), h, sub)
        if block is not None and block[0] <= t < block[1]:
            held = q.copy() if held is None else held
            x[0:3] = held
            x[3:6] = 0.0
        if not np.isfinite(x).all():
            raise AssertionError(f"plant state not finite at t = {t:.3f} [s]: {x}")
    return log
