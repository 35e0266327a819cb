"""Gymnasium environments of the hydraulic arm: ``Track`` (follow a joint reference under a payload
schedule) and ``Reach`` (bring the end effector to a Cartesian target carrying an unknown payload).

One :meth:`HydroarmEnv.step` is one control period of the scenario (``dt_control``, 1 ms for the
paper's cases): the normalised action a ∈ [−1, 1]³ becomes the valve voltages u = a ·
voltage_limit, held while the plant advances ``dt_control / dt_plant`` classic RK4 steps
(:meth:`hydroarm.sim.plant.Plant.step`). The order of one period is the simulator's
(:func:`hydroarm.simulate`): the plant steps with u held, the payload of the new sample time is
set, the sensors measure, and the observation is built from that measurement, so an episode of a
policy that computes u from the observation with a controller's ``update`` is the simulator's run.

Observation (a Box of ``config.dtype``, layout in :attr:`HydroarmEnv.obs_layout`): measured
q [rad], q̇ [rad/s], chamber pressures [Pa] (or in units of the supply pressure), the reference
q_d, q̇_d, q̈_d, for Reach the target [m], and the previous normalised command. Rewards and the
randomisation are in docs/gym.md.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hydroarm.errors import ScenarioError
from hydroarm.gym._batch import finish_step
from hydroarm.gym.config import EnvConfig, Randomisation, make_config
from hydroarm.schema import build, to_dict
from hydroarm.sensors import SensorModel
from hydroarm.sim.plant import Plant
from hydroarm.sim.reference import evaluate_reference
from hydroarm.sim.scenario import load_scenario
from hydroarm.sim.simulate import build_plant, divergence_bounds

__all__ = ["HydroarmEnv", "ReachEnv", "TrackEnv"]

_ZERO3 = np.zeros(3)
_NEVER = 1 << 62
#: Observation-space bounds on velocity [rad/s] and pressure [Pa]: above every machine's
#: divergence bounds (hydroarm.sim.simulate.divergence_bounds: a few times the fastest unloaded
#: joint speed, ten times the relief pressure), so an observation inside a running episode lies in the space.
OBS_VELOCITY_BOUND = 1.0e4
OBS_PRESSURE_BOUND = 1.0e10
_TERMS = ("tracking", "valve_travel", "effort", "saturation", "divergence")


class HydroarmEnv(gym.Env):
    """The arm as a Gymnasium environment; ``config`` as for :func:`hydroarm.gym.make_config`.

    ``reset(seed=s, options=...)`` options (each for this episode only):
    ``"randomise"``: a dict of :class:`~hydroarm.gym.config.Randomisation` fields over the
    config's; ``"payload_schedule"``: ``{"times": [...], "masses": [...]}`` [s, kg];
    ``"sensor_seed"``: the sensor noise generator's seed (default: drawn from the episode's
    generator); ``"target"``: Reach's target [m] (default: drawn).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(self, config: EnvConfig | dict | str | None = None, *, task: str | None = None,
                 randomise: bool = True, render_mode: str | None = None, **overrides) -> None:
        self.config = c = make_config(config, task=task, randomise=randomise, **overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ScenarioError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        sc = load_scenario(c.scenario, overrides={**c.scenario_overrides, "duration": c.episode_s})
        self.scenario = sc
        self.task = c.task
        self.dt = sc.dt_control
        self.dt_plant = sc.dt_plant
        self.substeps = sc.substeps
        self.n_steps = sc.n_control
        self.voltage_limit = float(sc.controller.voltage_limit)
        base = build_plant(sc)
        self.arm = base.arm  # the plant's arm (mass error applied), shared by every episode's plant
        self._acts0 = base.actuators
        self._fric0 = np.asarray(sc.plant.joint_friction, float)
        self.supply_pressure = float(base.actuators.supply.supply_pressure)
        self._q0 = np.asarray(sc.initial.q, float)
        self._qd0 = np.asarray(sc.initial.qd, float)
        self._lo = self.arm.lower_limits - math.radians(c.joint_limit_margin_deg)
        self._hi = self.arm.upper_limits + math.radians(c.joint_limit_margin_deg)
        self._e_scale = 1.0 / math.radians(c.tracking_scale_deg)
        self._d_scale = 1.0 / c.reach.distance_scale_m
        self._w = np.array([getattr(c.reward, k) for k in _TERMS])
        self._wl = self._w.tolist()
        self._times = np.arange(self.n_steps + 1) * self.dt
        self._tl = self._times.tolist()
        self._ref_fixed = self._ref9 = None
        if self.task == "track":  # the same reference every episode: evaluated once
            self._ref_fixed = evaluate_reference(sc.reference, self._times, arm=self.arm, q_start=self._q0)
        # observation layout
        names = [("q", 3), ("qd", 3), ("p", 6), ("q_d", 3), ("qd_d", 3), ("qdd_d", 3)]
        if self.task == "reach":
            names.append(("target", 3))
        if c.obs_previous_action:
            names.append(("previous_action", 3))
        self.obs_layout: dict[str, slice] = {}
        i = 0
        for name, n in names:
            self.obs_layout[name] = slice(i, i + n)
            i += n
        self._dtype = np.dtype(c.dtype)
        self._p_scale = 1.0 / self.supply_pressure if c.obs_normalise else 1.0
        # bounds: what the divergence check lets through (twice, for the noise), and loose ones
        # for the reference (its own, the task's) and the target
        bound = {"q": 4 * math.pi, "qd": OBS_VELOCITY_BOUND, "p": OBS_PRESSURE_BOUND * self._p_scale,
                 "q_d": 4 * math.pi, "qd_d": 1e6, "qdd_d": 1e6, "target": 10.0, "previous_action": 1.0}
        high = np.concatenate([np.full(sl.stop - sl.start, bound[name]) for name, sl in self.obs_layout.items()])
        high = high.astype(self._dtype)
        self.observation_space = spaces.Box(-high, high, shape=(i,), dtype=self._dtype)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=self._dtype)
        self._obs = np.zeros(i)
        self._prev_at = self.obs_layout["previous_action"].start if c.obs_previous_action else -1
        self._noise = np.zeros(12)
        self._meas = np.zeros(12)
        self._std = np.zeros(3)
        self._terms = np.zeros(len(_TERMS))
        self._fast_sensors = True
        # state (a buffer the vector env of hydroarm.gym.vector may replace by a row of its batch)
        self.x = np.zeros(12 + self._acts0.n_spool_states)
        self.plant: Plant | None = None
        self._u = np.zeros(3)
        self._a = np.zeros(3)
        self._a_prev = np.zeros(3)
        self._k = 0
        self._view = None
        self._browser = None
        self._figure = None
        self.payload_changed = False  # set when the payload changed in the last step (vector env)

    # ------------------------------------------------------------------ episode set-up
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"randomise", "payload_schedule", "sensor_seed", "target"}
        if unknown:
            raise ScenarioError(f"reset options: unknown key {sorted(unknown)[0]!r}; valid: randomise, "
                                f"payload_schedule, sensor_seed, target")
        r = self.config.randomise
        if options.get("randomise"):
            r = build(Randomisation, {**to_dict(r), **options["randomise"]}, "randomise")
        rng = self.np_random
        # every draw is made, in this order, whatever the ranges: the stream layout is fixed
        n_pay = r.payload_changes
        masses = rng.uniform(r.payload_kg[0], r.payload_kg[1], n_pay + 1)
        ticks = np.sort(rng.choice(np.arange(1, self.n_steps), size=min(n_pay, self.n_steps - 1), replace=False))
        flow = rng.uniform(r.flow_gain_scale[0], r.flow_gain_scale[1], 3)
        beta = rng.uniform(r.bulk_modulus_scale[0], r.bulk_modulus_scale[1])
        fric = rng.uniform(r.joint_friction[0], r.joint_friction[1], 3)
        noise = rng.uniform(r.sensor_noise_scale[0], r.sensor_noise_scale[1])
        dq0 = rng.uniform(-1.0, 1.0, 3) * math.radians(r.initial_q_deg)
        qt = rng.uniform(np.radians(self.config.reach.target_low_deg), np.radians(self.config.reach.target_high_deg))
        sensor_seed = int(rng.integers(0, 2**63 - 1))
        if "sensor_seed" in options:
            sensor_seed = int(options["sensor_seed"])

        if "payload_schedule" in options:
            ps = options["payload_schedule"]
            self._pay_times = [float(t) for t in ps["times"]]
            self._pay_masses = [float(m) for m in ps["masses"]]
            if len(self._pay_times) != len(self._pay_masses) or not self._pay_times or self._pay_times[0] != 0.0:
                raise ScenarioError("reset options: payload_schedule needs times starting at 0 [s] and one "
                                    "mass [kg] per time")
        elif r.payload_schedule == "random":
            self._pay_times = [0.0] + [float(k * self.dt) for k in ticks]
            self._pay_masses = [float(m) for m in masses[: len(self._pay_times)]]
        else:
            self._pay_times = list(self.scenario.payload.times)
            self._pay_masses = list(self.scenario.payload.masses)
        self.episode_params = {"flow_gain_scale": flow, "bulk_modulus_scale": beta, "joint_friction": fric,
                               "sensor_noise_scale": noise, "payload_times": self._pay_times,
                               "payload_masses": self._pay_masses, "sensor_seed": sensor_seed}

        acts = self._acts0
        changes = {f"valve_{i + 1}__flow_gain": v.flow_gain * flow[i] for i, v in enumerate(acts.valves)
                   if flow[i] != 1.0}
        if beta != 1.0:
            changes["bulk_modulus"] = acts.fluid.bulk_modulus * beta
        if changes:
            acts = acts.replace(**changes)
        self.arm.set_payload(self._pay_masses[0])
        self._payload = float(self._pay_masses[0])
        self.plant = Plant(self.arm, acts, joint_friction=self._fric0 + fric)
        self._v_bound, self._p_bound = divergence_bounds(self.plant)  # the simulator's, for this machine
        # sample index of each change (times on the control grid; a change between samples acts
        # from the next sample on, as in the simulator)
        self._pay_ticks = [int(math.ceil(t / self.dt - 1e-9)) for t in self._pay_times]
        self._next_pay = 1
        self._next_tick = self._pay_ticks[1] if len(self._pay_ticks) > 1 else _NEVER

        s = self.scenario.sensors
        if noise != 1.0:
            s = dataclasses.replace(s, angle_noise_rad=s.angle_noise_rad * noise,
                                    velocity_noise_rad_s=s.velocity_noise_rad_s * noise,
                                    pressure_noise_Pa=s.pressure_noise_Pa * noise)
        self.sensors = SensorModel.from_scenario(dataclasses.replace(self.scenario, sensors=s), seed=sensor_seed)

        q0, qd0 = self._q0, self._qd0
        if self.task == "track" and self.config.initial == "reference":
            q0, qd0 = self._ref_fixed[0][0], self._ref_fixed[1][0]
        q0 = np.clip(q0 + dq0, self.arm.lower_limits, self.arm.upper_limits)
        self.x[:] = self.plant.initial_state(q0, qd0)
        if self.task == "track":
            self._ref = self._ref_fixed
            self.target = None
        else:
            if "target" in options:
                self.target = np.asarray(options["target"], float)
                qt = self.arm.ik(self.target, q0=qt)
            self.target = self.arm.ee_position(qt)
            ref = dataclasses.replace(self.scenario.reference, type="joint-step", step_times=(0.0, self.dt),
                                      step_targets_deg=(tuple(np.degrees(q0)), tuple(np.degrees(qt))),
                                      blend=self.config.reach.move_s)
            self._ref = evaluate_reference(ref, self._times)
        self._k = 0
        self._a_prev[:] = 0.0
        self._a[:] = 0.0
        self._u[:] = 0.0
        if self.task != "track" or self._ref9 is None:  # (Track's reference is the same every episode)
            self._ref9 = np.ascontiguousarray(np.hstack(self._ref))
        if self.target is not None:
            self._obs[21:24] = self.target
        self.sensors.reset()
        sec = self.sensors
        # noise only (no encoder counts, ADC codes or velocity estimate): the batch kernel adds it
        sm = self.sensors
        self._fast_sensors = sm.measures_velocity and sm.encoder is None and sm.adc is None
        self._std[:] = sec.angle_noise_rad, sec.velocity_noise_rad_s, sec.pressure_noise_Pa
        self.payload_changed = False
        self._finish()
        if self.render_mode == "human":
            self.render()
        return self._obs.astype(self._dtype), {"t": 0.0, "payload_kg": self._payload}

    # ------------------------------------------------------------------ one control period
    def step(self, action):
        u = self.begin_step(action)
        self.plant.step(self.x, u, self.dt_plant, self.substeps)
        return self.end_step()

    def begin_step(self, action) -> np.ndarray:
        """The valve voltages [V] for a normalised action (clipped to [−1, 1])."""
        a = self._a
        a[:] = action
        np.minimum(a, 1.0, out=a)
        np.maximum(a, -1.0, out=a)
        np.multiply(a, self.voltage_limit, out=self._u)
        return self._u

    def end_step(self):
        """After the plant advanced one period: payload, measurement, reward, termination."""
        self._k += 1
        k = self._k
        self.payload_changed = False
        if k >= self._next_tick:
            self.apply_payload()
        status = self._finish()
        terms = self._terms
        terminated = status != 0
        if self.target is not None:  # Reach: the tracking term is the end effector's distance
            e = (self.arm.ee_position(self.x[0:3]) - self.target) * self._d_scale if status != 1 else _ZERO3
            terms[0] = e @ e
        tl = terms.tolist()
        w = self._wl
        reward = -(w[0] * tl[0] + w[1] * tl[1] + w[2] * tl[2] + w[3] * tl[3] + w[4] * tl[4])
        self._a, self._a_prev = self._a_prev, self._a  # this command is the next step's previous one
        truncated = (k >= self.n_steps) and not terminated
        info = {"t": self._tl[k], "payload_kg": self._payload, "reward_tracking": tl[0], "reward_valve_travel": tl[1],
                "reward_effort": tl[2], "reward_saturation": tl[3], "reward_divergence": tl[4],
                "diverged": status == 1, "joint_limit": status == 2}
        if self.render_mode == "human":
            self.render()
        return self._obs.astype(self._dtype), reward, terminated, truncated, info

    def apply_payload(self) -> None:
        """Set the payload of the current sample time (schedule times lie on the control grid)."""
        while self._k >= self._next_tick:
            self.plant.set_payload(self._pay_masses[self._next_pay])
            self._payload = self._pay_masses[self._next_pay]
            self._next_pay += 1
            self._next_tick = self._pay_ticks[self._next_pay] if self._next_pay < len(self._pay_ticks) else _NEVER
            self.payload_changed = True

    def _finish(self) -> int:
        """Measure (the sensor model's noise stream) and fill the observation and reward terms."""
        x = self.x
        if self._fast_sensors:  # SensorModel.measure without quantisation or velocity estimate
            self._noise[:] = self.sensors.rng.standard_normal(12)
        else:
            q_m, v_m, p_m = self.sensors.measure(self.t, x)
            self._meas[0:3], self._meas[3:6], self._meas[6:12] = q_m, v_m, p_m
        return finish_step(x, self._k, self._a, self._a_prev, self._fast_sensors, self._noise, self._std,
                           self._meas, self._ref9, self._e_scale, self._lo, self._hi, self._p_scale,
                           self._v_bound, self._p_bound, self._prev_at, self._obs, self._terms)

    @property
    def t(self) -> float:
        """Time of the current sample [s]."""
        return float(self._times[self._k])

    @property
    def reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_d, q̇_d, q̈_d of the episode, each (n_steps + 1, 3) [rad, rad/s, rad/s²]."""
        return self._ref

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode (gym.make(..., render_mode='rgb_array'))")
            return None
        from hydroarm.gym import render as _render

        q_d = self._ref[0][self._k] if self.plant is not None else self._q0
        q = self.x[0:3] if self.plant is not None else self._q0
        if self.render_mode == "human":
            if self._view is None:
                self._view = _render.start_view(self.arm, realtime=True)
            if self._view is not None:
                self._view.update(self.t, q, q_d, self.arm.payload_kg, force=self._k == self.n_steps)
            return None
        return _render.rgb_frame(self, q, q_d)

    def close(self):
        from hydroarm.gym import render as _render

        _render.close(self)
        super().close()


class TrackEnv(HydroarmEnv):
    """``hydroarm/Track-v0``: follow the scenario's joint reference under a payload schedule."""

    def __init__(self, config=None, **kwargs) -> None:
        super().__init__(config, task="track", **kwargs)


class ReachEnv(HydroarmEnv):
    """``hydroarm/Reach-v0``: bring the end effector to a Cartesian target with an unknown payload."""

    def __init__(self, config=None, **kwargs) -> None:
        super().__init__(config, task="reach", **kwargs)
