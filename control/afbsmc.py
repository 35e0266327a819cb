"""Adaptive fuzzy backstepping sliding mode control, AFBSMC (paper Sec. 3.2–3.3, Eq. 35; "AFSMC").

The FBSMC of :mod:`hydroarm.control.fbsmc` plus the nonlinear disturbance observer
(:class:`~hydroarm.control.observer.DisturbanceObserver`, Sec. 3.3) and fuzzy system 2
(Table 2). At every sample:

1. ``K1 = FLS1(e, ė)`` (Table 1).
2. The observer advances one period with the nominal model at the measured state and the joint
   torque the controller infers from the measured pressures, ``τ = J_a (A1 P1 − A2 P2)``,
   averaged over the period's two samples (the torque is held nowhere: pressures move
   continuously, and the trapezoid is the period's mean to second order). Actuator friction
   is not in this τ, so d̂ estimates the load torque *plus* friction and model error, which is
   what the outer loop has to reject. The observer starts at d̂ = 0 on the first sample
   after :meth:`~AFBSMC.reset`.
3. ``Km = FLS2(d̂)`` (Table 2; the pairing of τ̂_load_j with τ̂_load_i is the FLS 2 file's) and
   ``K1* = K1 + Km``, ``η = eta_ratio·K1*`` (Eq. 35).
4. Optional feed-forward: ``τ_d −= d_hat_feedforward · d̂`` (the seed says the observed load
   torque "is added to compensate the control input signal", but Eq. 35 only uses it through
   Km and the text says "only the magnitude of the torques load is considered"). The paper
   presets use 0 (Eq. 35 as printed); ``"hydroarm"`` uses 1 (docs/parameters.md).

``Diagnostics.K1`` is FLS 1's output and ``Diagnostics.Km`` the boost: the gain used is their sum.

The observer has the controller's nominal arm as its model and is handed the M and C q̇ + G this
controller has already computed for the sample (one CRBA, Coriolis and gravity evaluation per
update, shared).

References
----------
Truong et al., Appl. Sci. 9(16) 3290 (2019), Sec. 3.2–3.3, Table 2, Eq. 35. W.-H. Chen et al.,
IEEE Trans. Ind. Electron. 47(4), 932–938 (2000).
"""

from __future__ import annotations

import numpy as np

from hydroarm.control import _bsmc_kernel as _k
from hydroarm.control.fbsmc import FBSMC, _check_fls
from hydroarm.control.fuzzy import JointFuzzySystems, load_fls2
from hydroarm.control.gains import Gains
from hydroarm.control.observer import DisturbanceObserver
from hydroarm.errors import MeasurementError

__all__ = ["AFBSMC"]


class AFBSMC(FBSMC):
    """FBSMC + disturbance observer + FLS 2: K1* = K1 + Km (Eq. 35), optional d̂ feed-forward.

    ``observer_method`` is the observer's discretisation (``"exact"`` or ``"implicit"``); the
    observer gain is ``gains.alpha`` [kg·m²/s].
    """

    name = "afbsmc"

    def __init__(self, arm, actuators, dt: float, gains: Gains | None = None, *, voltage_limit: float = 15.0,
                 fls1: JointFuzzySystems | None = None, fls2: JointFuzzySystems | None = None,
                 observer_method: str = "exact") -> None:
        super().__init__(arm, actuators, dt, gains, voltage_limit=voltage_limit, fls1=fls1)
        self._fls2 = _check_fls("fls2", load_fls2() if fls2 is None else fls2)
        self._observer = DisturbanceObserver(arm, self.gains.alpha, self.dt, method=observer_method)
        self._M = np.zeros((3, 3))
        self._n = np.zeros(3)
        self._ff = self.gains.d_hat_feedforward
        self._tau = np.zeros(3)
        self._tau_prev = np.zeros(3)
        self._tau_mean = np.zeros(3)
        self._started = False

    @property
    def observer(self) -> DisturbanceObserver:
        return self._observer

    @property
    def fls2(self) -> JointFuzzySystems:
        return self._fls2

    def reset(self) -> None:
        super().reset()
        self._started = False

    def _outer_gains(self, measurement, reference, M, C, G):
        q, qd = measurement.q, measurement.qd
        K1 = self._fuzzy_k1(q, qd, reference)  # raises MeasurementError on NaN
        _k.model_terms(M, C, G, qd, self._M, self._n)
        tau = self._tau
        _k.joint_torques(q, measurement.p, self._prm, tau)
        obs = self._observer
        if not self._started:
            if not _k.finite(measurement.p):
                raise MeasurementError(f"{self.name}: non-finite pressures {np.asarray(measurement.p)} [Pa]")
            obs.reset(q, qd)
            d_hat = np.zeros(3)
            self._started = True
        else:
            np.add(self._tau_prev, tau, out=self._tau_mean)
            self._tau_mean *= 0.5
            d_hat = obs.update(q, qd, self._tau_mean, M=self._M, n=self._n)
        self._tau_prev[:] = tau
        Km = self._fls2(d_hat, d_hat)
        K1s = K1 + Km  # Eq. 35
        d_ff = d_hat * self._ff if self._ff else self._zero
        return K1s, self._eta_ratio * K1s, K1, Km, d_hat, d_ff
