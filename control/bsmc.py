"""Backstepping sliding mode control, BSMC (paper Sec. 3.1, Eq. 17–29; "SMC" in Sec. 4).

Two cascaded loops per joint i (arrays of shape (3,), elementwise unless a matrix is written):

**Outer loop** (Eq. 17–21), on the rigid arm with the controller's own nominal model M, C, G
(a Pinocchio :class:`~hydroarm.arm.Arm` without payload; C in Christoffel form, so Ṁ − 2C is
skew)::

    e = q − q_d,  s1 = ė + λ e,  x2s = q̇_d − λ e,  ẋ2s = q̈_d − λ ė
    τ_d = M ẋ2s + C x2s + G − K1 s1 − η sign(s1)          x3d = τ_d / J_a

with J_a = (1, 1, J_a3(q3)) (joint torque τ = J_a x3; J_a3 < 0: extending the cylinder closes the
elbow). x3 is the actuator coordinate: a torque [N·m] for joints 1–2, the cylinder force [N]
for joint 3.

**Inner loop** (Eq. 24–29), with the nominal actuator terms of Eq. 15–16
(ẋ3 = F1 q̇ + F2 U + Δ2, x3 = A1 P1 − A2 P2 from the measured pressures)::

    s2 = x3 − x3d,  υ2 = ∫ s2 dt
    U = F2⁻¹ (ẋ3d − F1 q̇ − K2 s2 − Γ υ2 − J_a s1 − η2 sign(s2))

*Cross term (erratum).* The seed prints "− s1" (and "− F1" for "− F1 x2"). With τ = J_a x3 the
outer loop gives ``M ṡ1 = J_a s2 − K1 s1 − η sign(s1) − C s1 + d``, so
``V̇1 = s1ᵀ J_a s2 − s1ᵀ K1 s1 − …`` (the paper's Eq. 27 prints ``s1ᵀ s2``, i.e. J = I). In
``V̇2 = V̇1 + s2ᵀ (ṡ2 + Γ υ2)`` (Eq. 32) the coupling cancels only if the inner law contains
``− J_a s1``: then ``V̇2 = −s1ᵀ K1 s1 − s2ᵀ K2 s2 − η|s1| − η2|s2| + s1ᵀ d + s2ᵀ Δ2`` (Eq. 33).
For joints 1–2 (J_a = 1) both agree; for the cylinder J_a3 = −0.010 … −0.075 [m/rad], so the
printed term has the wrong sign and 13–100× the size; V̇2 then keeps (J_a3 − 1) s1,3 s2,3, which
leaves the quadratic form negative definite while (1 − J_a3)² < 4 K1 K2 (true for every preset),
so only the proof's identity fails. ``gains.cross_term = "corrected"`` (default) uses −J_a s1,
``"printed"`` −s1 (docs/paper-notes.md, C5; ``tests/control/test_bsmc.py``).

**ẋ3d** (not said in the paper): backward difference of x3d over the control period, through a
first-order low-pass with cutoff ``gains.xd_cutoff_hz`` (discretised exactly:
``ẋ_k = ẋ_{k−1} + (1 − e^{−2π f_c dt}) (Δx3d/dt − ẋ_{k−1})``; ``inf`` = raw difference), zero on
the first sample after :meth:`~BSMC.reset`. An analytic derivative would need q̈; a command
filter would change s2 to the filtered x3d. The difference keeps Eq. 24 as printed and costs a
lag of about 1/(2π f_c) on a feed-forward term that is small in tracking (x3d changes at tens of
N·m/s on the sine reference).

**Anti-windup** on υ2: conditional integration with a partial step. Integrating s2 moves U by
−Γ dt s2 / F2. When this sample's step would leave the unsaturated U past ±voltage_limit on
the side it pushes towards, υ2 advances only up to the value that puts U on the limit (not at
all if U was past it already); a step that pulls U back from the limit is taken in full. So υ2
cannot grow while the valve is saturated, and after a long saturation (blocked arm, reaching
phase) the loop resumes from a υ2 no larger than the limit needed. Chosen over back-calculation
because it needs no extra gain and leaves υ2 untouched when the saturation comes from the
other terms (a large K2 s2 or ẋ3d).

**sign() and boundary layer.** ``phi1``/``phi2`` = 0 gives sign() as printed (sign(0) = 1);
φ > 0 gives sat(s/φ). At a sampled 1 [kHz] loop the relay term η2 sign(s2) makes x3 jump by
about η2 dt per sample (10 [N·m] for joints 1–2, 100 [N] for the cylinder with the paper's η2):
chattering (±0.5 [V] on the command at the same tracking error). The ``"hydroarm"`` and
``"paper-exp"`` presets use boundary layers (φ1 = 0.05 [rad/s]; φ2 = 4 η2 dt, so the layer's
linear gain η2/φ2 = 250 [1/s] keeps (K2 + η2/φ2) dt = 0.55 < 2); ``"paper-sim"`` keeps sign()
as printed. The paper-reproduction runs should use ``"hydroarm"``: docs/parameters.md,
Controllers.

**Saturation**: U is clipped to ±voltage_limit [V]; ``Diagnostics.saturated`` flags the joints
whose unclipped U (with this sample's full integration step) was past it.

The law is evaluated in one compiled call (:mod:`hydroarm.control._bsmc_kernel`, composed with
the fuzzy systems and the observer in :mod:`hydroarm.control._fused_kernel`); M, C, G come
from ``pin.crba``, ``pin.computeCoriolisMatrix`` and ``pin.computeGeneralizedGravity`` on the
controller's own model/data.

References
----------
Truong et al., Appl. Sci. 9(16) 3290 (2019), Sec. 3.1. J.-J. E. Slotine, W. Li, *Applied
Nonlinear Control* (1991), Sec. 7.1 (boundary layer).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from hydroarm.control import _bsmc_kernel as _k
from hydroarm.control import _fused_kernel as _f
from hydroarm.control.gains import Gains
from hydroarm.control.interface import Command, Controller, Measurement, Reference, command_from_record

from hydroarm.errors import MeasurementError, ParameterError, SimulationDiverged

__all__ = ["BSMC"]


class BSMC(Controller):
    """Backstepping sliding mode controller with fixed outer gains K1, η (module docstring).

    Parameters
    ----------
    arm
        The controller's nominal :class:`~hydroarm.arm.Arm` (no payload); a separate object from
        the plant's. Exposed as :attr:`model_arm`.
    actuators
        Nominal :class:`~hydroarm.actuators.ArmActuators` for the Eq. 15–16 terms.
    dt
        Control period [s].
    gains
        A :class:`~hydroarm.control.gains.Gains` (default: preset ``"paper-sim"``).
    voltage_limit
        Valve command saturation [V], > 0.
    """

    name = "bsmc"

    def __init__(self, arm, actuators, dt: float, gains: Gains | None = None, *, voltage_limit: float = 15.0) -> None:
        super().__init__(dt)
        if gains is None:
            gains = Gains.preset("paper-sim")
        if not isinstance(gains, Gains):
            raise ParameterError(f"{type(self).__name__}: gains must be a Gains, got {type(gains).__name__}")
        voltage_limit = float(voltage_limit)
        if not (math.isfinite(voltage_limit) and voltage_limit > 0.0):
            raise ParameterError(f"voltage_limit must be finite and > 0 [V], got {voltage_limit!r}")
        model = getattr(arm, "model", None)
        if model is None or getattr(model, "nv", None) != 3 or not callable(getattr(arm, "mass_matrix", None)):
            raise ParameterError(f"arm must be a hydroarm.arm.Arm with 3 joints, got {type(arm).__name__}")
        prm = getattr(actuators, "packed_params", None)
        if prm is None:
            raise ParameterError(f"actuators must be a hydroarm.actuators.ArmActuators, got {type(actuators).__name__}")
        self._arm = arm
        self._model = model
        self._data = model.createData()  # own workspace: the Arm's data may be used elsewhere
        self._actuators = actuators
        self._prm = np.ascontiguousarray(prm, dtype=np.float64)
        self._gains = gains
        self._voltage_limit = voltage_limit
        g = np.empty((_k.N_GAINS, 3))
        g[_k.G_LAMBDA] = gains.lambda_
        g[_k.G_PHI1] = gains.phi1
        g[_k.G_K2] = gains.K2
        g[_k.G_GAMMA] = gains.Gamma
        g[_k.G_ETA2] = gains.eta2
        g[_k.G_PHI2] = gains.phi2
        self._g = g
        scal = np.empty(_k.N_SCAL)
        scal[_k.S_DT] = self.dt
        fc = gains.xd_cutoff_hz
        scal[_k.S_CF] = 1.0 if math.isinf(fc) else -math.expm1(-2.0 * math.pi * fc * self.dt)
        scal[_k.S_UMAX] = voltage_limit
        scal[_k.S_FLOOR] = float(actuators.xi_floor_pressure)
        scal[_k.S_CORRECTED] = 1.0 if gains.cross_term == "corrected" else 0.0
        self._scal = scal
        self._K1 = np.array(gains.K1, dtype=np.float64)
        self._eta = np.array(gains.eta, dtype=np.float64)
        self._zero = np.zeros(3)
        # one work array for the compiled step (_fused_kernel); the blocks are views into it
        self._work = np.zeros((_f.N_WORK, 3))
        self._state = self._work[_f.WORK.slice("STATE")]
        self._out = self._work[_f.WORK.slice("OUT")]
        self._rec = self._work[_f.WORK.slice("REC")]
        self._obs = self._work[_f.WORK.slice("OBS")]
        self._cfg = np.zeros(_f.N_CFG)
        self.reset()

    # ---- description -------------------------------------------------------------------------
    @property
    def model_arm(self):
        """The controller's nominal arm (no payload); the simulator uses it for the true load torque."""
        return self._arm

    @property
    def actuators(self):
        """The nominal actuator parameters of Eq. 15–16."""
        return self._actuators

    @property
    def gains(self) -> Gains:
        return self._gains

    @property
    def voltage_limit(self) -> float:
        """Valve command saturation [V]."""
        return self._voltage_limit

    @property
    def upsilon2(self) -> np.ndarray:
        """The inner-loop integral υ2 = ∫ s2 dt [N·m·s, N·m·s, N·s] (a copy)."""
        return self._state[_k.X_UPS].copy()

    @property
    def x3d_rate(self) -> np.ndarray:
        """The filtered ẋ3d of the last sample [N·m/s, N·m/s, N/s] (a copy)."""
        return self._out[_k.O_DX3D].copy()

    # ---- interface ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Zero υ2, the ẋ3d filter (and the observer of AFBSMC); the next sample starts them afresh."""
        self._work[:] = 0.0
        self._state[_k.X_FIRST, 0] = 1.0

    def _step(self, q, qd, p, reference: Reference, M, C, G) -> int:
        """One compiled sample into ``self._rec``; returns the kernel's status. BSMC: the fixed
        gains. The subclasses schedule K1 and η (FBSMC) and add the observer (AFBSMC)."""
        return _f.bsmc_record_step(q, qd, p, reference.q_d, reference.qd_d, reference.qdd_d, M, C, G, self._K1,
                                   self._eta, self._g, self._scal, self._prm, self._work)

    def update(self, t: float, measurement: Measurement, reference: Reference) -> Command:
        """One control step (Eq. 17–29); raises MeasurementError on a non-finite input."""
        return command_from_record(self.update_record(t, measurement, reference))

    def update_record(self, t: float, measurement: Measurement, reference: Reference) -> np.ndarray:
        """:meth:`update` as the compiled record (rows ``interface.RECORD_ROWS``, shape (8, 3)): the
        controller's own array, overwritten by the next call (the loops copy it into their log)."""
        q = measurement.q
        qd = measurement.qd
        model, data = self._model, self._data
        try:
            M = pin.crba(model, data, q)
            C = pin.computeCoriolisMatrix(model, data, q, qd)
            G = pin.computeGeneralizedGravity(model, data, q)
        except (TypeError, ValueError, RuntimeError) as exc:
            raise MeasurementError(f"{self.name}: bad measurement at t = {t!r} [s]: {exc}") from None
        status = self._step(q, qd, measurement.p, reference, M, C, G)
        if status != _k.OK:
            self.loop_error(status, t, measurement, reference)
        return self._rec

    def loop_kernel(self) -> tuple[str, dict]:
        """The compiled law and the arrays it works on, for a loop that runs many periods in one
        compiled call (:mod:`hydroarm.sim._loop`): the kernel's name (``"bsmc"``, ``"fbsmc"``,
        ``"afbsmc"``) and this controller's own arrays (``work`` holds its state and record, so
        :meth:`update` carries on from where that loop stopped), with ``model`` the nominal
        Pinocchio model whose M, C, G the loop computes as :meth:`update_record` does."""
        return "bsmc", {"model": self._model, "K1": self._K1, "eta": self._eta, "gains": self._g,
                        "scal": self._scal, "prm": self._prm, "work": self._work}

    def loop_error(self, status: int, t, measurement, reference) -> None:
        """Raise what a kernel status other than OK means at sample time t [s] (the exception
        :meth:`update` raises), for :meth:`update_record` and the compiled loop."""
        if status == _k.BAD_INPUT:
            bad = [f"{name}={np.asarray(v)}" for name, v in (
                ("q", measurement.q), ("qd", measurement.qd), ("p", measurement.p), ("q_d", reference.q_d),
                ("qd_d", reference.qd_d), ("qdd_d", reference.qdd_d)) if not np.isfinite(np.asarray(v, float)).all()]
            raise MeasurementError(f"{self.name}: non-finite input at t = {t!r} [s]: {', '.join(bad)}")
        if status == _f.BAD_OBSERVER:
            raise MeasurementError(f"{self.name}: observer estimate is not finite at t = {t!r} [s] "
                                   f"(q = {np.asarray(measurement.q)}, p = {np.asarray(measurement.p)})")
        raise SimulationDiverged(f"{self.name}: non-finite valve command at t = {t!r} [s] "
                                 f"(x3d = {self._out[_k.O_X3D]}, q = {np.asarray(measurement.q)})")

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, dt={self.dt!r}, voltage_limit={self._voltage_limit!r})"
