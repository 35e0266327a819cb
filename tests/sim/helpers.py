"""Test controllers for the simulator: simple, independent of hydroarm.control's laws."""

from __future__ import annotations

import numpy as np
from hydroarm.control import Command, Controller


class ProfileCommand(Controller):
    """Open loop: u(t) from a function; records the measurements it was given."""

    name = "profile"

    def __init__(self, dt, u_of_t, model_arm=None):
        super().__init__(dt)
        self.u_of_t = u_of_t
        self.model_arm = model_arm
        self.seen = []

    def reset(self):
        self.seen = []

    def update(self, t, measurement, reference):
        self.seen.append(np.concatenate([measurement.q, measurement.qd, measurement.p]))
        return Command(np.asarray(self.u_of_t(t), float))


class JointPD(Controller):
    """A plain PD on valve voltage, enough to keep the hydraulic arm near its reference."""

    name = "test-pd"

    def __init__(self, dt, kp=(60.0, 60.0, -60.0), kd=(2.0, 2.0, -2.0)):
        super().__init__(dt)
        self.kp, self.kd = np.asarray(kp), np.asarray(kd)

    def reset(self):
        pass

    def update(self, t, m, r):
        u = -self.kp * (m.q - r.q_d) - self.kd * (m.qd - r.qd_d)
        return Command(np.clip(u, -15.0, 15.0))
