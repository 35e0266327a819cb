"""A controller of your own in the simulator: a joint PD on valve voltage.

Run from the repository's root::

    python examples/custom_pd.py --duration 5
    hydroarm run paper-sim-sine --controller examples.custom_pd:JointPD --set controller.gains.kp=[30,30,20]

What a controller gets and gives (docs/controllers.md): ``update(t, measurement, reference)`` is
called once per period ``dt`` [s] with the sample time t [s], a
:class:`~hydroarm.control.Measurement` (q [rad], qd [rad/s], p [Pa]: the six chamber pressures
P1_1, P2_1, P1_2, P2_2, P1_3, P2_3) and a :class:`~hydroarm.control.Reference` (q_d [rad],
qd_d [rad/s], qdd_d [rad/s²]); it returns a :class:`~hydroarm.control.Command` with three valve
voltages u [V], held over [t, t + dt).

The sign that matters: a positive command opens joints 1 and 2 (q grows) but *closes* the elbow
(q3 falls): the cylinder extends, and its Jacobian J_a3 = dy/dq3 is negative. So a PD has the
opposite sign on joint 3; with the same sign it pushes the elbow away from the reference.
"""

from __future__ import annotations

import argparse

import numpy as np
from hydroarm.control import Command, Controller, Diagnostics

#: sign of d(joint angle)/d(valve command) per joint: + for the rotary actuators, − for the cylinder
COMMAND_SIGN = np.array([1.0, 1.0, -1.0])


class JointPD(Controller):
    """u_i = σ_i (−kp_i e_i − kd_i ė_i), e = q − q_d, σ = (+1, +1, −1), clipped to ±voltage_limit.

    ``gains``: a dict with ``kp`` [V/rad] and ``kd`` [V·s/rad], a number or three (the scenario's
    ``controller.gains`` table, passed as is); missing keys keep the defaults below.
    """

    name = "joint-pd"

    def __init__(self, dt: float, gains: dict | None = None, voltage_limit: float = 15.0) -> None:
        super().__init__(dt)
        gains = dict(gains or {})
        self.kp = np.broadcast_to(np.asarray(gains.pop("kp", [30.0, 30.0, 20.0]), dtype=float), (3,)).copy()
        self.kd = np.broadcast_to(np.asarray(gains.pop("kd", [0.3, 0.3, 0.2]), dtype=float), (3,)).copy()
        if gains:
            raise ValueError(f"JointPD: unknown gains {sorted(gains)} (it takes kp and kd)")
        if np.any(self.kp < 0) or np.any(self.kd < 0):
            raise ValueError(f"JointPD: kp and kd are magnitudes (>= 0), got kp={self.kp}, kd={self.kd}")
        self.voltage_limit = float(voltage_limit)

    def reset(self) -> None:
        pass  # no internal state

    def update(self, t, measurement, reference) -> Command:
        e = measurement.q - reference.q_d
        ed = measurement.qd - reference.qd_d
        u = COMMAND_SIGN * (-self.kp * e - self.kd * ed)
        lim = self.voltage_limit
        return Command(np.clip(u, -lim, lim), Diagnostics(saturated=np.abs(u) > lim))


def main(argv=None) -> int:
    import hydroarm
    from hydroarm import control

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-sim-sine")
    ap.add_argument("--duration", type=float, default=5.0, help="[s]")
    args = ap.parse_args(argv)

    sc = hydroarm.load_scenario(args.scenario, overrides={"duration": args.duration})
    # 1. an object: simulate() runs it (its dt must be the scenario's dt_control)
    res = hydroarm.simulate(sc, progress=False, controller=JointPD(sc.dt_control))
    # 2. a name: registered, it works wherever a controller name does (scenarios, the CLI, compare)
    control.register("joint-pd", JointPD, replace=True)
    named = hydroarm.load_scenario(args.scenario, overrides={
        "duration": args.duration, "controller.name": "joint-pd",
        "controller.gains": {"kp": [30.0, 30.0, 20.0], "kd": [0.3, 0.3, 0.2]}})
    res2 = hydroarm.simulate(named, progress=False)
    assert np.array_equal(res.u, res2.u)
    rmse = res.metrics()["rmse_deg"]
    print(f"{sc.name} with JointPD for {args.duration:g} s: RMSE per joint "
          f"{', '.join(f'{x:.3f}' for x in rmse)} [deg]; max |u| {np.abs(res.u).max():.2f} [V]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
