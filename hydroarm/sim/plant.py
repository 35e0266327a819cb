"""The simulated plant: Pinocchio arm + three hydraulic actuators + supply, integrated by RK4
or by an error-controlled embedded Runge–Kutta pair.

State ``x = [q (3) rad, q̇ (3) rad/s, p (6) Pa, x_spool (0 or 6) V, V/s]``. The plant has its own
arm (with the runtime payload and any mass error) and its own actuator parameters, separate from
the controller's nominal ones. :meth:`Plant.step` advances one control period with the valve
command held (zero-order hold): ``substeps`` classic RK4 steps of ``dt`` (the default,
``integrator="rk4"``), or, after :meth:`Plant.set_integrator`, one error-controlled pass over
the period (:mod:`hydroarm.sim._dopri`). :meth:`Plant.derivative` is the same right-hand side in
plain numpy for :func:`integrate_reference` (scipy ``solve_ivp``); :func:`replay_reference`
integrates it along a logged command sequence.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hydroarm.sim import _dopri, _rigid, _rk4

__all__ = ["DEFAULT_STUDY_INTEGRATOR", "INTEGRATORS", "Plant", "integrate_reference", "replay_reference",
           "rk4_rigid"]

#: Plant integrators: classic RK4 at a fixed step, or an embedded pair of :mod:`hydroarm.sim._dopri`.
INTEGRATORS = ("rk4", "dopri5", "bs3", "dop853", "vern7")
#: The integrator a study (many runs) uses unless it says otherwise: Verner 7(6) at the default
#: tolerances is at least as accurate as RK4 at 1e-4 s on the paper's cases and the stop case,
#: mostly in one step of 10 evaluations per 1 ms hold (RK4: 40; DOP853: 12; Dormand–Prince
#: 5(4) needs ~3 steps, 20 evaluations, for that accuracy; docs/integration.md).
DEFAULT_STUDY_INTEGRATOR = "vern7"
#: Default tolerances of the error-controlled integrators (docs/integration.md): relative, and
#: absolute per state kind [rad, rad/s, Pa, V]; the spool velocities get atol_spool · ω_v. Set
#: for Verner 7(6) by accuracy parity with RK4 at 1e-4 s: three times looser and it is less
#: accurate than RK4 in q on the sawtooth case's start. DOP853 needs rtol 3e-8 (atol / 3.3) for
#: parity: at these it is less accurate than RK4 in q̇ there.
DEFAULT_RTOL = 1e-7
DEFAULT_ATOL = {"angle": 1e-9, "velocity": 1e-7, "pressure": 0.1, "spool": 1e-7}


#: End stops at the joint limits (docs/parameters.md): stiffness [N·m/rad], damping [N·m·s/rad]
#: and the onset depth [rad] over which both blend in (C¹ at contact, so RK4 keeps its order
#: through an impact). ω = sqrt(k / J) ≈ 700 [rad/s] for joint 3 without payload, so RK4 at
#: 1e-4 s is far from its bound.
STOP_STIFFNESS = 1.0e5
STOP_DAMPING = 300.0
STOP_ONSET = 2.0e-3
#: Whether the stop law has a kink where q̇ turns round inside a stop (a damper acting only while
#: pressing in); the error-controlled integrators then locate those turns (hydroarm.sim._dopri).
#: The law above damps both ways and is C¹, so there is no such kink.
STOP_DAMPER_KINK = False


class Plant:
    """Rigid arm + actuators. ``arm`` is a :class:`hydroarm.arm.Arm`, ``actuators`` an
    :class:`hydroarm.actuators.ArmActuators`; ``joint_friction`` extra viscous friction
    [N·m·s/rad]. The joint limits of the arm are mechanical end stops: past a limit by δ [rad],
    the stop pushes back with k δ0 P(δ/δ0) + c w(δ/δ0) q̇_in (``_rk4._stop_torque``), a spring and
    a damper that blend in over the onset depth δ0 so that the torque is C¹ at contact."""

    def __init__(self, arm, actuators, joint_friction=(0.0, 0.0, 0.0), stops: bool = True) -> None:
        self.arm = arm
        self.body = _rigid.pack_model(arm.model)
        self._body_payload = arm.payload_kg
        self.actuators = actuators
        self.prm = np.ascontiguousarray(actuators.packed_params, dtype=np.float64)
        k, c = (STOP_STIFFNESS, STOP_DAMPING) if stops else (0.0, 0.0)
        self.fric = _rk4.pack_fric(joint_friction, arm.lower_limits, arm.upper_limits, k, c, STOP_ONSET)
        self.spool = actuators.n_spool_states > 0
        self.n = 12 + actuators.n_spool_states
        self._a1 = np.array([a.area_1 for a in actuators.actuators])
        self._a2 = np.array([a.area_2 for a in actuators.actuators])
        self._limits = np.concatenate([arm.lower_limits, arm.upper_limits]).astype(np.float64)
        self._stops = stops
        self.set_integrator("rk4")

    def set_integrator(self, method: str = "rk4", rtol: float = DEFAULT_RTOL, atol=None, max_step: float = 1e-3,
                       stop_events: bool = True, controller: str = "pi") -> None:
        """Choose how :meth:`step` integrates: ``"rk4"`` (fixed steps of the ``dt`` passed to
        step) or an error-controlled pair (``"vern7"``, ``"dop853"``, ``"dopri5"``, ``"bs3"``) with relative tolerance
        ``rtol``, absolute tolerances ``atol`` per state kind (dict with keys angle [rad],
        velocity [rad/s], pressure [Pa], spool [V]; missing keys take :data:`DEFAULT_ATOL`),
        steps ≤ ``max_step`` [s], stop-crossing events on or off, and the ``"pi"`` or
        ``"elementary"`` step-size controller. Resets the integration statistics."""
        if method not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {method!r}")
        if controller not in ("pi", "elementary"):
            raise ValueError(f"controller must be 'pi' or 'elementary', got {controller!r}")
        if not (0.0 < rtol < 1.0) or not (max_step > 0.0):
            raise ValueError(f"need 0 < rtol < 1 and max_step > 0 [s], got rtol = {rtol!r}, max_step = {max_step!r}")
        tol = dict(DEFAULT_ATOL)
        unknown = set(atol or {}) - set(tol)
        if unknown:
            raise ValueError(f"atol: unknown state kind {sorted(unknown)[0]!r}; valid: {', '.join(tol)}")
        tol.update(atol or {})
        if min(tol.values()) <= 0.0:
            raise ValueError(f"atol must be > 0 for every state kind, got {tol}")
        self.integrator = method
        self.rtol, self.atol, self.max_step = float(rtol), tol, float(max_step)
        self.stop_events, self.step_controller = bool(stop_events), controller
        a = np.empty(self.n)
        a[0:3], a[3:6], a[6:12] = tol["angle"], tol["velocity"], tol["pressure"]
        if self.spool:
            a[12:15] = tol["spool"]
            a[15:18] = tol["spool"] * np.array([v.spool_natural_frequency for v in self.actuators.valves])
        self._atol = a
        if method != "rk4":
            _, self._A, _, self._E, self._order = _dopri.TABLEAUX[method]
        self._beta = 0.04 if controller == "pi" else 0.0
        self.trace = None
        self.reset_stats()

    def reset_stats(self) -> None:
        """Zero the integration statistics (:meth:`integration_stats`)."""
        self._stats = np.zeros(_dopri.N_STATS)
        self._stats[_dopri.S_HMIN] = np.inf
        self._rk4_steps = 0
        self._rk4_dt_min = np.inf
        self._holds = 0

    def record_steps(self, rows_per_hold: int = 64) -> None:
        """Keep every step of the error-controlled integrator in :attr:`trace`: a list of
        (hold index, end time in the hold [s], step [s], kind 0/1/2 = accepted / rejected by the
        error test / retried at a stop contact or turn) arrays, one per hold."""
        self.trace = []
        self._trace_buf = np.zeros((rows_per_hold, 3))

    def integration_stats(self) -> dict:
        """What the integrator did since the last reset: steps, rejections, right-hand-side
        evaluations, smallest step. A fixed RK4 reports no tolerance and no rejections."""
        if self.integrator == "rk4":
            return {"integrator": "rk4", "steps": self._rk4_steps, "rhs_evals": 4 * self._rk4_steps,
                    "smallest_step_s": float(self._rk4_dt_min) if self._rk4_steps else None,
                    "holds": self._holds}
        s = self._stats
        return {"integrator": self.integrator, "rtol": self.rtol, "atol": dict(self.atol),
                "max_step_s": self.max_step, "controller": self.step_controller, "stop_events": self.stop_events,
                "steps": int(s[_dopri.S_ACCEPTED]), "rejected_steps": int(s[_dopri.S_REJECTED]),
                "stop_crossing_retries": int(s[_dopri.S_EVENT]), "rhs_evals": int(s[_dopri.S_RHS]),
                "smallest_step_s": float(s[_dopri.S_HMIN]) if s[_dopri.S_ACCEPTED] else None,
                "largest_step_s": float(s[_dopri.S_HMAX]) if s[_dopri.S_ACCEPTED] else None,
                "forced_steps": int(s[_dopri.S_FORCED]), "holds": self._holds}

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

    def derivative_compiled(self, x, u) -> np.ndarray:
        """ẋ as the integrators see it (:func:`hydroarm.sim._rk4.derivative`, one compiled call)."""
        if self.arm.payload_kg != self._body_payload:
            self.set_payload(self.arm.payload_kg)
        x = np.ascontiguousarray(x, dtype=np.float64)
        dx = np.empty(self.n)
        _rk4.derivative(x, np.ascontiguousarray(u, dtype=np.float64), self.prm, self.fric, self.spool, self.body, dx,
                        np.empty(3), np.empty(3), np.empty(3), np.empty(self.n - 6), np.empty(3), np.zeros(_rigid.N_WS))
        return dx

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
        """Advance x in place by one hold of ``substeps`` × ``dt`` [s] with u [V] held: RK4 steps
        of ``dt``, or the error-controlled integrator over the whole hold (:meth:`set_integrator`).

        A payload changed on ``self.arm`` is picked up here (the compiled copy is re-packed).
        """
        u = np.ascontiguousarray(u, dtype=np.float64)
        self._holds += 1
        if self.arm.payload_kg != self._body_payload:  # changed on the arm directly
            self.set_payload(self.arm.payload_kg)
        if self.integrator != "rk4":
            self._hold(x, u, float(dt) * int(substeps))
            return
        _rk4.rk4_steps(x, u, float(dt), int(substeps), self.prm, self.fric, self.spool, self.body)
        self._rk4_steps += int(substeps)
        self._rk4_dt_min = min(self._rk4_dt_min, float(dt))

    def _hold(self, x, u, T: float) -> None:
        from hydroarm.errors import SimulationDiverged

        buf = self._trace_buf if self.trace is not None else _NO_TRACE
        rows = _dopri.hold(x, u, T, self.prm, self.fric, self.spool, self.body, self._A, self._E, self._order,
                           self._beta, self._atol, self.rtol, min(self.max_step, T), self._limits,
                           self.stop_events and self._stops, self.stop_events and self._stops and STOP_DAMPER_KINK,
                           self._stats, buf)
        if rows < 0:
            raise SimulationDiverged(f"{self.integrator}: more than {_dopri.MAX_STEPS_PER_HOLD} steps in one "
                                     f"hold of {T:g} [s] (smallest step {self._stats[_dopri.S_HMIN]:.3g} [s])")
        if self.trace is not None:
            rec = np.empty((rows, 4))
            rec[:, 0] = self._holds - 1
            rec[:, 1:] = buf[:rows]
            self.trace.append(rec)


_NO_TRACE = np.zeros((0, 3))


def integrate_reference(plant: Plant, x0, u_of_t, t_end: float, rtol: float = 1e-9, atol=None,
                        method: str = "Radau", t_eval=None, rhs: str = "numpy"):
    """Adaptive reference solution (scipy ``solve_ivp``) of the plant for a command ``u_of_t(t)``.

    For accuracy checks of the plant integrators. ``atol`` defaults to 1e-12 on angles and
    velocities and 1e-3 [Pa] on pressures. ``rhs="numpy"``: :meth:`Plant.derivative` (pin.aba);
    ``"compiled"``: :meth:`Plant.derivative_compiled`, the same equations about 10× faster.
    """
    from scipy.integrate import solve_ivp

    if atol is None:
        atol = np.concatenate([np.full(6, 1e-12), np.full(6, 1e-3), np.full(plant.n - 12, 1e-9)])
    f = plant.derivative_compiled if rhs == "compiled" else plant.derivative
    sol = solve_ivp(lambda t, x: f(x, u_of_t(t)), (0.0, t_end), np.asarray(x0, float),
                    method=method, rtol=rtol, atol=atol, t_eval=t_eval, dense_output=False)
    if not sol.success:
        raise RuntimeError(f"reference integration failed: {sol.message}")
    return sol


#: The tight reference of the accuracy checks: LSODA at this rtol, atol 1e-14 [rad, rad/s], 1e-5 [Pa],
#: 1e-12 [V, V/s]. At rtol 1e-10 LSODA itself is off by ~1e-11 rad on the experiment cases (against
#: Radau and DOP853 at rtol 1e-11 to 1e-13, which agree to 1e-14 rad), as much as RK4 at 1e-4 s there.
REFERENCE_RTOL = 1e-12


def reference_atol(n: int) -> np.ndarray:
    """Absolute tolerances of :func:`replay_reference` for a state of size n."""
    return np.concatenate([np.full(6, 1e-14), np.full(6, 1e-5), np.full(n - 12, 1e-12)])


def replay_reference(plant: Plant, x0, u, T: float, payload=None, rtol: float = REFERENCE_RTOL,
                     method: str = "LSODA", atol=None, rhs: str = "numpy"):
    """States at the hold boundaries of the plant driven by the held commands ``u`` (n, 3) [V],
    each held for ``T`` [s], integrated by :func:`integrate_reference` hold by hold (restarted
    where the command jumps). ``payload`` (n,) [kg] sets the plant's payload for each hold;
    ``atol`` defaults to :func:`reference_atol`. Returns (n + 1, plant.n): x0, then the state
    after each hold."""
    u = np.asarray(u, float)
    if atol is None:
        atol = reference_atol(plant.n)
    out = np.empty((len(u) + 1, plant.n))
    out[0] = x = np.asarray(x0, float)
    for k, uk in enumerate(u):
        if payload is not None and plant.arm.payload_kg != payload[k]:
            plant.set_payload(float(payload[k]))
        sol = integrate_reference(plant, x, lambda t, uk=uk: uk, T, rtol=rtol, atol=atol, method=method, rhs=rhs)
        out[k + 1] = x = sol.y[:, -1]
    return out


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
