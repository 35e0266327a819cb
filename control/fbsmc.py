"""Fuzzy backstepping sliding mode control, FBSMC (paper Sec. 3.2; "FSMC" in Sec. 4).

The BSMC of :mod:`hydroarm.control.bsmc` with the outer gains scheduled at every sample by
fuzzy system 1 (Table 1): each joint's ``K1_i = FLS1_i(e_i, ė_i)`` [N·m·s/rad] and the robust
gain ``η = K1 / 1000`` (``gains.eta_ratio``, paper: 1/1000) [N·m]. The fixed ``gains.K1`` and
``gains.eta`` are not used. FLS 1 is a :class:`~hydroarm.control.fuzzy.JointFuzzySystems`
(default: the shipped ``control/data/fls1_gain_k1.toml``; pass ``fls1=load_fls1(path)`` for a
user's file). The inner loop, ẋ3d, anti-windup and boundary layers are BSMC's.

References
----------
Truong et al., Appl. Sci. 9(16) 3290 (2019), Sec. 3.2, Table 1.
"""

from __future__ import annotations

from hydroarm.control import _fused_kernel as _f
from hydroarm.control.bsmc import BSMC
from hydroarm.control.fuzzy import JointFuzzySystems, load_fls1
from hydroarm.control.gains import Gains

from hydroarm.errors import ParameterError

__all__ = ["FBSMC"]


def _check_fls(name: str, fls) -> JointFuzzySystems:
    if not isinstance(fls, JointFuzzySystems) or fls.n_joints != 3:
        raise ParameterError(f"{name} must be a JointFuzzySystems for 3 joints, got {fls!r}")
    return fls


class FBSMC(BSMC):
    """BSMC with K1 from FLS 1 (Table 1) and η = eta_ratio·K1 (module docstring)."""

    name = "fbsmc"

    def __init__(self, arm, actuators, dt: float, gains: Gains | None = None, *, voltage_limit: float = 15.0,
                 fls1: JointFuzzySystems | None = None) -> None:
        super().__init__(arm, actuators, dt, gains, voltage_limit=voltage_limit)
        self._fls1 = _check_fls("fls1", load_fls1() if fls1 is None else fls1)
        self._eta_ratio = float(self.gains.eta_ratio)
        self._cfg[_f.C_ETA_RATIO] = self._eta_ratio
        self._fa, self._ha = self._fls1.kernel_pack

    @property
    def fls1(self) -> JointFuzzySystems:
        return self._fls1

    def _step(self, q, qd, p, reference, M, C, G) -> int:
        return _f.fbsmc_step(q, qd, p, reference.q_d, reference.qd_d, reference.qdd_d, M, C, G,
                             self._fa, self._ha, self._cfg, self._g, self._scal, self._prm, self._work)

    def loop_kernel(self) -> tuple[str, dict]:
        """:meth:`BSMC.loop_kernel <hydroarm.control.bsmc.BSMC.loop_kernel>` for
        :func:`~hydroarm.control._fused_kernel.fbsmc_step`."""
        arrays = super().loop_kernel()[1]
        arrays.update(fa=self._fa, ha=self._ha, cfg=self._cfg)
        return "fbsmc", arrays
