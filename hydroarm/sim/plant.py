"""The simulated plant: Pinocchio arm + three hydraulic actuators + supply, integrated by RK4.

State ``x = [q (3) rad, q̇ (3) rad/s, p (6) Pa, x_spool (0 or 6) V, V/s]``. The plant has its own
arm (with the runtime payload and any mass error) and its own actuator parameters, separate from
the controller's nominal ones. :meth:`Plant.step` advances one control period of ``substeps``
classic RK4 steps of ``dt`` with the valve command held (zero-order hold); :meth:`Plant.derivative`
is the same right-hand side in plain numpy for :func:`integrate_reference` (scipy ``solve_ivp``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hydroarm.sim import _rigid, _rk4

__all__ = ["Plant", "integrate_reference", "rk4_rigid"]


#: End stops at the joint limits (docs/parameters.md): stiffness [N·m/rad] and damping [N·m·s/rad].
#: ω = sqrt(k / J) ≈ 700 [rad/s] for joint 3 without payload, so RK4 at 1e-4 s is far from its bound.
STOP_STIFFNESS = 1.0e5
STOP_DAMPING = 300.0


class Plant:
    """Rigid arm + actuators. ``arm`` is a :class:`hydroarm.arm.Arm`, ``actuators`` an
    :class:`hydroarm.actuators.ArmActuators`; ``joint_friction`` extra viscous friction
    [N·m·s/rad]. The joint limits of the arm are mechanical end stops (stiff spring + damper)."""

    def __init__(self, arm, actuators, joint_friction=(0.0, 0.0, 0.0), stops: bool = True) -> None:
        self.arm = arm
        self.body = _rigid.pack_model(arm.model)
        self._body_payload = arm.payload_kg
        self.actuators = actuators
        self.prm = np.ascontiguousarray(actuators.packed_params, dtype=np.float64)
        k, c = (STOP_STIFFNESS, STOP_DAMPING) if stops else (0.0, 0.0)
        self.fric = np.concatenate([np.asarray(joint_friction, float), arm.lower_limits, arm.upper_limits, [k, c]])
        self.spool = actuators.n_spool_states > 0
        self.n = 12 + actuators.n_spool_states

    def set_payload(self, kg: float) -> None:
        """Change the payload at the end effector [kg] (the arm's model and the compiled copy)."""
        self.arm.set_payload(kg)
        self.body = _rigid.pack_model(self.arm.model)
        self._body_payload = self.arm.payload_kg

    def initial_state(self, q, qd, hold_torque=None) -> np.ndarray:
        """A state at (q, q̇) with chamber pressures that hold ``hold_torque`` (default: gravity)."""
        q = np.asarray(q, float)
        tau = self.arm.gravity(q) if hold_torque is None else np.asarray(hold_torque, float)
        x = np.zeros(self.n)
        x[0:3] = q
        x[3:6] = qd
        x[6:12] = self.actuators.initial_pressures(q, tau)
        return x

    def torques(self, x) -> np.ndarray:
        """Joint torques of the actuators minus joint friction and end-stop torques [N·m] at x
        (the compiled kernel)."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        tau = np.empty(3)
        _rk4.evaluate(x, np.zeros(3), self.prm, self.fric, self.spool, np.empty(3), np.empty(3), tau,
                      np.empty(self.n - 6))
        return tau

    def actuator_forces(self, x) -> np.ndarray:
        """x3 = A1 P1 − A2 P2 per actuator [N·m, N·m, N] at state x."""
        return self.actuators.actuator_forces(x[6:12])

    def acceleration(self, x) -> np.ndarray:
        """q̈ [rad/s²] at state x (ABA with the plant's current payload)."""
        return self.arm.forward_dynamics(x[0:3], x[3:6], self.torques(x))

    def derivative(self, x, u) -> np.ndarray:
        """ẋ for a held valve command u [V] (plain numpy + kernel; for reference integration)."""
        x = np.asarray(x, float)
        dx = np.empty(self.n)
        dx[0:3] = x[3:6]
        dx[3:6] = self.acceleration(x)
        if self.spool:
            dp, dxs = self.actuators.derivatives(x[0:3], x[3:6], x[6:12], x[12:18], u)
            dx[6:12] = dp
            dx[12:18] = dxs
        else:
            dx[6:12] = self.actuators.pressure_derivatives(x[0:3], x[3:6], x[6:12], u)
        return dx

    def step(self, x, u, dt: float, substeps: int) -> None:
        """Advance x in place by ``substeps`` RK4 steps of ``dt`` [s] with u [V] held.

        A payload changed on ``self.arm`` is picked up here (the compiled copy is re-packed).
        """
        u = np.ascontiguousarray(u, dtype=np.float64)
        if self.arm.payload_kg != self._body_payload:  # changed on the arm directly
            self.set_payload(self.arm.payload_kg)
        _rk4.rk4_steps(x, u, float(dt), int(substeps), self.prm, self.fric, self.spool, self.body)


def integrate_reference(plant: Plant, x0, u_of_t, t_end: float, rtol: float = 1e-9, atol=None,
                        method: str = "Radau", t_eval=None):
    """Adaptive reference solution (scipy ``solve_ivp``) of the plant for a command ``u_of_t(t)``.

    For accuracy checks of the fixed-step RK4. ``atol`` defaults to 1e-12 on angles and
    velocities and 1e-3 [Pa] on pressures.
    """
    from scipy.integrate import solve_ivp

    if atol is None:
        atol = np.concatenate([np.full(6, 1e-12), np.full(6, 1e-3), np.full(plant.n - 12, 1e-9)])
    sol = solve_ivp(lambda t, x: plant.derivative(x, u_of_t(t)), (0.0, t_end), np.asarray(x0, float),
                    method=method, rtol=rtol, atol=atol, t_eval=t_eval, dense_output=False)
    if not sol.success:
        raise RuntimeError(f"reference integration failed: {sol.message}")
    return sol


def rk4_rigid(arm, q, v, tau_of, dt: float, steps: int):
    """The rigid arm alone under joint torques ``tau_of(q, v)`` [N·m]: classic RK4, no end stops.

    Returns (q, v) after ``steps`` steps of ``dt`` [s]; used for energy and observer checks.
    """
    q = np.asarray(q, float).copy()
    v = np.asarray(v, float).copy()
    model, data = arm.model, arm.data

    def acc(qq, vv):
        return pin.aba(model, data, qq, vv, tau_of(qq, vv)).copy()

    for _ in range(steps):
        a1 = acc(q, v)
        q2, v2 = q + 0.5 * dt * v, v + 0.5 * dt * a1
        a2 = acc(q2, v2)
        q3, v3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2
        a3 = acc(q3, v3)
        q4, v4 = q + dt * v3, v + dt * a3
        a4 = acc(q4, v4)
        q = q + dt / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return q, v
