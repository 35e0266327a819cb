"""A reference plant that takes the rigid-body acceleration from ``pin.aba`` at every RK4 stage.

The simulator's :class:`~hydroarm.sim.plant.Plant` runs whole control periods in one compiled
call, with its own RNEA-based forward dynamics (hydroarm.sim._rigid). This plant keeps the same
state, actuators, friction and end stops (it evaluates them with the same compiled
``_rk4.evaluate``) but integrates in Python with Pinocchio's articulated-body algorithm for q̈,
so comparing the two checks the compiled rigid-body dynamics and the compiled RK4 loop.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hydroarm.sim import _rk4
from hydroarm.sim.plant import Plant


class PinocchioPlant(Plant):
    """:class:`Plant` whose :meth:`step` is classic RK4 in Python with ``pin.aba`` per stage."""

    def _slope(self, x, u):
        qs, vs, tau, dh = np.empty(3), np.empty(3), np.empty(3), np.empty(self.n - 6)
        _rk4.evaluate(x, u, self.prm, self.fric, self.spool, qs, vs, tau, dh)
        a = pin.aba(self.arm.model, self.arm.data, qs, vs, tau)
        return np.concatenate([vs, a, dh])

    def step(self, x, u, dt: float, substeps: int) -> None:
        u = np.ascontiguousarray(u, dtype=np.float64)
        for _ in range(substeps):
            k1 = self._slope(x, u)
            k2 = self._slope(x + 0.5 * dt * k1, u)
            k3 = self._slope(x + 0.5 * dt * k2, u)
            k4 = self._slope(x + dt * k3, u)
            x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
