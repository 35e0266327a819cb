"""When the plant sees a command: the simulator's zero-order hold applies the u computed at t_k over
[t_k, t_k+1), from the state measured at t_k.

The reference is an independent loop over the same plant: measure x_k, apply u_k for one period
(``Plant.step``), repeat. The commands are a seeded random table, different every sample, so a
hold that is one period late (u_{k-1} applied over [t_k, t_k+1)), one period early (the plant
stepped before the sample is measured, i.e. u_k applied over [t_{k-1}, t_k)), or that measures
after stepping, moves the logged states away from the reference at the first sample it touches.
"""

import numpy as np
from hydroarm.control import Command, Controller

from hydroarm.sim import build_plant, load_scenario, simulate

N = 40
QUIET = {"duration": N * 1e-3, "sensors.angle_noise_rad": 0.0, "sensors.velocity_noise_rad_s": 0.0,
         "sensors.pressure_noise_Pa": 0.0}


class TableCommand(Controller):
    """u_k = table[k] at t_k = k·dt; keeps the times and measured angles it was given."""

    name = "test-table"

    def __init__(self, dt, table):
        super().__init__(dt)
        self.table = table
        self.seen_t, self.seen_q = [], []

    def reset(self):
        self.seen_t, self.seen_q = [], []

    def update(self, t, measurement, reference):
        k = int(round(t / self.dt))
        self.seen_t.append(t)
        self.seen_q.append(measurement.q.copy())
        return Command(self.table[k])


def test_command_of_t_k_is_held_over_t_k_to_t_k_plus_1():
    sc = load_scenario("paper-sim-sine", QUIET)
    rng = np.random.default_rng(7)
    table = rng.uniform(-6.0, 6.0, (N, 3)) * np.array([1.0, 0.7, 1.3])  # a different u every sample
    ctrl = TableCommand(sc.dt_control, table)
    res = simulate(sc, progress=False, controller=ctrl)

    plant = build_plant(sc)  # the reference loop
    x = plant.initial_state(sc.initial.q, sc.initial.qd)
    states = []
    for k in range(N):
        states.append(x[0:12].copy())
        plant.step(x, table[k], sc.dt_plant, sc.substeps)
    states = np.array(states)

    assert np.array_equal(ctrl.seen_t, np.arange(N) * sc.dt_control)  # u_k computed at t_k ...
    assert np.array_equal(res.u, table)
    assert np.array_equal(np.array(ctrl.seen_q), states[:, 0:3])  # ... from the state at t_k ...
    assert np.array_equal(res.q, states[:, 0:3])  # ... and applied over [t_k, t_k+1)
    assert np.array_equal(res.qd, states[:, 3:6])
    assert np.array_equal(res.p, states[:, 6:12])
    # the table matters: the same plant with the commands one period late ends elsewhere
    late = plant.initial_state(sc.initial.q, sc.initial.qd)
    for k in range(N):
        plant.step(late, table[k - 1] if k else np.zeros(3), sc.dt_plant, sc.substeps)
    assert np.abs(late[6:12] - x[6:12]).max() > 1e3  # [Pa]
