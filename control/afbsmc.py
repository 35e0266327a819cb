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
update, shared). Steps 1–4 and the law run in one compiled call
(:func:`hydroarm.control._fused_kernel.afbsmc_step`, with the observer's corrected-variant step);
:attr:`AFBSMC.observer` is the same observer object, brought up to the latest sample's state when
read.

References
----------
Truong et al., Appl. Sci. 9(16) 3290 (2019), Sec. 3.2–3.3, Table 2, Eq. 35. W.-H. Chen et al.,
IEEE Trans. Ind. Electron. 47(4), 932–938 (2000).
"""

from __future__ import annotations

from hydroarm.control import _fused_kernel as _f
from hydroarm.control.fbsmc import FBSMC, _check_fls
from hydroarm.control.fuzzy import JointFuzzySystems, load_fls2
from hydroarm.control.gains import Gains
from hydroarm.control.observer import DisturbanceObserver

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
        self._fb, self._hb = self._fls2.kernel_pack
        self._cfg[_f.C_FF] = float(self.gains.d_hat_feedforward)
        self._cfg[_f.C_ALPHA] = float(self.gains.alpha)
        self._cfg[_f.C_EXACT] = 1.0 if observer_method == "exact" else 0.0

    @property
    def observer(self) -> DisturbanceObserver:
        """The observer (gain, discretisation), holding the state of the latest sample."""
        st = self._obs
        if st[_f.B_FLAG, 0] != 0.0:
            self._observer.set_state(st[_f.B_DHAT], st[_f.B_QD], st[_f.B_M:_f.B_M + 3], st[_f.B_N])
        return self._observer

    @property
    def fls2(self) -> JointFuzzySystems:
        return self._fls2

    def _step(self, q, qd, p, reference, M, C, G) -> int:
        return _f.afbsmc_step(q, qd, p, reference.q_d, reference.qd_d, reference.qdd_d, M, C, G,
                              self._fa, self._ha, self._fb, self._hb, self._cfg, self._g, self._scal,
                              self._prm, self._work)

    def loop_kernel(self) -> tuple[str, dict]:
        """:meth:`BSMC.loop_kernel <hydroarm.control.bsmc.BSMC.loop_kernel>` for
        :func:`~hydroarm.control._fused_kernel.afbsmc_step`."""
        arrays = super().loop_kernel()[1]
        arrays.update(fb=self._fb, hb=self._hb)
        return "afbsmc", arrays
