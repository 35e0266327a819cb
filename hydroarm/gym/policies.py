"""hydroarm's controllers as policies: observation → normalised action through ``update``.

:class:`ControllerPolicy` reads the measured q, q̇, p and the reference q_d, q̇_d, q̈_d out of an
observation (the env's :attr:`~hydroarm.gym.env.HydroarmEnv.obs_layout`), calls the controller's
``update(t, Measurement, Reference)`` and returns u / voltage_limit. The controller is the one
the simulator builds for the env's scenario (:func:`hydroarm.sim.simulate.build_controller`:
nominal arm without payload, nominal actuators), so a learned policy and AFBSMC are compared
on the same seeds. It keeps the sample time itself (one ``dt`` per call after :meth:`reset`).
"""

from __future__ import annotations

import numpy as np

from hydroarm.control import Measurement, Reference
from hydroarm.sim.simulate import build_controller

__all__ = ["ControllerPolicy", "evaluate"]


class ControllerPolicy:
    """``policy(obs) -> action`` for one env (``env.unwrapped`` is read for its layout).

    ``name``: a controller of :data:`hydroarm.control.CONTROLLERS` (default: the scenario's).
    Call :meth:`reset` at the start of every episode.
    """

    def __init__(self, env, name: str | None = None, controller=None) -> None:
        env = env.unwrapped
        self.layout = env.obs_layout
        self.dt = env.dt
        self.voltage_limit = env.voltage_limit
        self.p_scale = env.supply_pressure if env.config.obs_normalise else 1.0
        self.qd_measured = env.scenario.sensors.velocity == "measured"
        self.controller = controller if controller is not None else build_controller(env.scenario, name)
        self.name = getattr(self.controller, "name", type(self.controller).__name__)
        self.reset()

    def reset(self) -> None:
        self.controller.reset()
        self._k = 0

    def __call__(self, obs) -> np.ndarray:
        o = np.asarray(obs, np.float64)
        L = self.layout
        t = self._k * self.dt
        p = o[L["p"]] * self.p_scale if self.p_scale != 1.0 else o[L["p"]]
        m = Measurement(t, o[L["q"]], o[L["qd"]], p, self.qd_measured)
        r = Reference(o[L["q_d"]], o[L["qd_d"]], o[L["qdd_d"]])
        cmd = self.controller.update(t, m, r)
        self._k += 1
        return np.asarray(cmd.u, np.float64) / self.voltage_limit


def evaluate(env, policy, seeds, max_steps: int | None = None) -> list[dict]:
    """Run one episode per seed; per episode: return, steps, RMSE of the true joint error
    [deg] (Track) or final distance [m] (Reach), and whether it terminated."""
    out = []
    base = env.unwrapped
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        if hasattr(policy, "reset"):
            policy.reset()
        ret, n, err2, term = 0.0, 0, 0.0, False
        while True:
            obs, r, term, trunc, _ = env.step(policy(obs))
            ret += r
            n += 1
            e = base.x[0:3] - base.reference[0][base._k]
            err2 += float(e @ e)
            if term or trunc or (max_steps is not None and n >= max_steps):
                break
        row = {"seed": int(s), "return": ret, "steps": n, "terminated": bool(term),
               "rmse_deg": float(np.degrees(np.sqrt(err2 / (3 * n))))}
        if base.target is not None:
            row["final_distance_m"] = float(np.linalg.norm(base.arm.ee_position(base.x[0:3]) - base.target))
        out.append(row)
    return out
