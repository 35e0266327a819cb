"""Joint PID on valve voltage: the baseline a user compares the sliding mode controllers against.

Per joint i, with e = q − q_d and ė = q̇ − q̇_d::

    u_i = −σ_i (kp_i e_i + ki_i ∫ e_i dt + kd_i ė_i),   σ_i = sign(J_a,i(q_i))

A positive valve command pushes the actuator position y positive (docs/architecture.md); for the
rotary joints that turns q positive (J_a = 1), for the cylinder it closes the elbow
(J_a3 < 0), so σ3 = −1 over the hinge's range. σ comes from the nominal actuator model at the
measured angle. No model of the arm is used; ``model_arm`` is kept for callers that want the
nominal arm (the simulator builds its own from the scenario's controller machine). The command
is clipped to ±voltage_limit [V]; anti-windup by conditional integration: ∫e is held while the
valve is saturated and integrating would push it further.
The integral is a rectangle rule with the current sample. The law is one compiled call
(:func:`pid_step`), which the simulator's compiled loop also runs (:meth:`JointPID.loop_kernel`).
"""

from __future__ import annotations

import math

import numpy as np
from hydroarm.actuators.kernel import actuator_positions
from hydroarm.control.gains import Gains
from hydroarm.control.interface import RECORD_ROWS, Command, Controller, Measurement, Reference, command_from_record
from numba import njit

from hydroarm.errors import MeasurementError, ParameterError

__all__ = ["JointPID"]

OK, BAD_INPUT = 0, 1
_U, _SAT = RECORD_ROWS.index("u"), RECORD_ROWS.index("saturated")


class JointPID(Controller):
    """Independent joint PID controllers on the valve voltages (module docstring).

    Uses ``gains.kp`` [V/rad], ``gains.ki`` [V/(rad·s)], ``gains.kd`` [V·s/rad].
    """

    name = "pid"

    def __init__(self, arm, actuators, dt: float, gains: Gains | None = None, *, voltage_limit: float = 15.0) -> None:
        super().__init__(dt)
        if gains is None:
            gains = Gains.preset("paper-sim")
        if not isinstance(gains, Gains):
            raise ParameterError(f"{type(self).__name__}: gains must be a Gains, got {type(gains).__name__}")
        voltage_limit = float(voltage_limit)
        if not (math.isfinite(voltage_limit) and voltage_limit > 0.0):
            raise ParameterError(f"voltage_limit must be finite and > 0 [V], got {voltage_limit!r}")
        prm = getattr(actuators, "packed_params", None)
        if prm is None:
            raise ParameterError(f"actuators must be a hydroarm.actuators.ArmActuators, got {type(actuators).__name__}")
        self._arm = arm
        self._actuators = actuators
        self._prm = np.ascontiguousarray(prm, dtype=np.float64)
        self._gains = gains
        self._voltage_limit = voltage_limit
        self._g = np.array([gains.kp, gains.ki, gains.kd], dtype=np.float64)
        self._scal = np.array([voltage_limit, self.dt])
        self._integral = np.zeros(3)
        self._rec = np.zeros((len(RECORD_ROWS), 3))

    @property
    def model_arm(self):
        return self._arm

    @property
    def gains(self) -> Gains:
        return self._gains

    @property
    def voltage_limit(self) -> float:
        return self._voltage_limit

    @property
    def integral(self) -> np.ndarray:
        """∫ e dt per joint [rad·s] (a copy)."""
        return self._integral.copy()

    def reset(self) -> None:
        self._integral[:] = 0.0

    def update(self, t: float, measurement: Measurement, reference: Reference) -> Command:
        return command_from_record(self.update_record(t, measurement, reference))

    def update_record(self, t: float, measurement: Measurement, reference: Reference) -> np.ndarray:
        """:meth:`update` as a record (rows ``interface.RECORD_ROWS``, shape (8, 3): u [V], the
        diagnostics, zero but ``saturated``), overwritten by the next call."""
        status = pid_step(measurement.q, measurement.qd, reference.q_d, reference.qd_d, self._g, self._scal,
                          self._prm, self._integral, self._rec)
        if status != OK:
            self.loop_error(status, t, measurement, reference)
        return self._rec

    def loop_error(self, status: int, t, measurement, reference) -> None:
        """Raise what a kernel status other than OK means at sample time t [s] (the exception
        :meth:`update` raises), for :meth:`update_record` and the compiled loop."""
        q, qd = measurement.q.tolist(), measurement.qd.tolist()
        raise MeasurementError(f"{self.name}: non-finite input at t = {t!r} [s]: q={q}, qd={qd}, "
                               f"q_d={reference.q_d.tolist()}, qd_d={reference.qd_d.tolist()}")

    def loop_kernel(self) -> tuple[str, dict]:
        """The compiled law and the arrays it works on, for a loop that runs many periods in one
        compiled call (:mod:`hydroarm.sim._loop`): the same :func:`pid_step` as :meth:`update`."""
        return "pid", {"gains": self._g, "scal": self._scal, "prm": self._prm, "state": self._integral,
                       "rec": self._rec}


@njit(cache=True)
def pid_step(q, qd, q_d, qd_d, gains, scal, prm, integral, rec):
    """One sample of the joint PID (module docstring) into ``rec`` (rows U and saturated);
    ``gains`` rows kp, ki, kd, ``scal`` = [voltage limit [V], dt [s]], ``integral`` ∫e dt
    (3,), advanced. Returns OK, or BAD_INPUT (nothing changed) if an input is not finite."""
    for i in range(3):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i]) and math.isfinite(q_d[i])
                and math.isfinite(qd_d[i])):
            return BAD_INPUT
    y = np.empty(3)
    ja = np.empty(3)
    actuator_positions(q, prm, y, ja)
    umax, dt = scal[0], scal[1]
    for i in range(3):
        kp, ki, kd = gains[0, i], gains[1, i], gains[2, i]
        sigma = 1.0 if ja[i] >= 0.0 else -1.0
        e = q[i] - q_d[i]
        ed = qd[i] - qd_d[i]
        old = integral[i]
        new = old + dt * e
        v = -sigma * (kp * e + ki * new + kd * ed)
        sat = 0.0
        if v > umax or v < -umax:
            # the integral's step moves u by −σ ki dt e; hold it if that deepens the saturation
            if (v > umax and -sigma * e > 0.0) or (v < -umax and -sigma * e < 0.0):
                new = old
                v = -sigma * (kp * e + ki * new + kd * ed)
            if v > umax or v < -umax:
                sat = 1.0
                v = umax if v > 0.0 else -umax
        integral[i] = new
        rec[_U, i] = v
        rec[_SAT, i] = sat
    return OK
