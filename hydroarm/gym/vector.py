"""A vector environment whose plants advance together, in one compiled call per step.

:class:`BatchVectorEnv` holds ``num_envs`` :class:`~hydroarm.gym.env.HydroarmEnv` whose states are
the rows of one array; a step hands every action to its env (clip, scale to volts), advances all
plants with :func:`hydroarm.gym._batch.rk4_batch` (the same RK4 kernel as ``Plant.step``, so
each env's episode is the one it would have alone: tests/gym/test_vector.py), then lets every
env measure, reward and check termination. The autoreset is Gymnasium's default ``NEXT_STEP``
(an env that ended is reset at the next ``step``, which returns its first observation with a
reward of 0), as :class:`gymnasium.vector.SyncVectorEnv`. ``infos`` are arrays with a boolean
``_key`` mask, as Gymnasium's vector envs give them.
"""

from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hydroarm.gym._batch import begin_batch, finish_batch, outcome_batch, rk4_batch, rk4_batch_parallel
from hydroarm.gym.env import _TERMS, HydroarmEnv

__all__ = ["BatchVectorEnv", "ReachVectorEnv", "TrackVectorEnv"]



class BatchVectorEnv(VectorEnv):
    """``num_envs`` copies of one environment, stepped in one compiled call.

    ``parallel``: spread the plants over numba's threads (default ``False``: on a shared
    machine numba's OpenMP layer spin-waits at every call and was 10× slower than one thread;
    with ``NUMBA_THREADING_LAYER=workqueue`` or ``OMP_WAIT_POLICY=passive`` it is about as fast
    as one thread there, docs/gym.md). Other arguments as for :class:`HydroarmEnv`.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 8, config=None, *, task: str | None = None, randomise: bool = True,
                 parallel: bool = False, copy: bool = True, **overrides) -> None:
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs!r}")
        self.num_envs = n = int(num_envs)
        self.envs = [HydroarmEnv(config, task=task, randomise=randomise, **overrides) for _ in range(n)]
        e0 = self.envs[0]
        self.single_observation_space = e0.observation_space
        self.single_action_space = e0.action_space
        self.observation_space = batch_space(e0.observation_space, n)
        self.action_space = batch_space(e0.action_space, n)
        self.spec = None
        self.render_mode = None
        self.copy = copy
        self._kernel = rk4_batch_parallel if parallel else rk4_batch
        # every env's per-step arrays are rows of batch arrays (its reset fills them in place)
        self.X = np.zeros((n, e0.x.size))
        self.A = np.zeros((n, 3))
        self.A_prev = np.zeros((n, 3))
        self.OBS = np.zeros((n, e0._obs.size))
        self.TERMS = np.zeros((n, e0._terms.size))
        self.NOISE = np.zeros((n, 12))
        self.MEAS = np.zeros((n, 12))
        self.STD = np.zeros((n, 3))
        for i, env in enumerate(self.envs):
            env.x, env._a, env._a_prev, env._obs = self.X[i], self.A[i], self.A_prev[i], self.OBS[i]
            env._terms, env._noise, env._meas, env._std = self.TERMS[i], self.NOISE[i], self.MEAS[i], self.STD[i]
        self.K = np.zeros(n, dtype=np.int64)
        self.NEXT_TICK = np.zeros(n, dtype=np.int64)
        self.STATUS = np.zeros(n, dtype=np.int64)
        self._all = np.arange(n)
        self.PAYLOAD = np.zeros(n)
        self.REF = np.zeros((n, e0.n_steps + 1, 9))
        self._w = e0._w.copy()
        self._times = e0._times
        self._vlim = e0.voltage_limit
        self._reach = e0.task == "reach"
        self.V_BOUND = np.zeros((n, 3))  # each env's divergence bounds, set when it resets (_pack)
        self.P_BOUND = np.zeros(n)
        self._finish_args = (e0._e_scale, e0._lo, e0._hi, e0._p_scale, self.V_BOUND, self.P_BOUND, e0._prev_at)
        self.U = np.zeros((n, 3))
        self._prm = self._fric = self._body = None
        self._spool = False
        self._active = np.ones(n, dtype=np.bool_)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._dtype = e0.observation_space.dtype
        self.n_steps_per_env = e0.n_steps
        self._dt_plant, self._sub = e0.dt_plant, e0.substeps

    # ------------------------------------------------------------------ packing the plants
    def _pack(self, i: int) -> None:
        """Copy env i's plant parameters into the batch arrays (after a reset)."""
        p = self.envs[i].plant
        if self._prm is None:
            n = self.num_envs
            self._prm = np.zeros((n, p.prm.size))
            self._fric = np.zeros((n, p.fric.size))
            self._body = np.zeros((n, p.body.size))
            self._spool = bool(p.spool)
        self._prm[i] = p.prm
        self.V_BOUND[i], self.P_BOUND[i] = self.envs[i]._v_bound, self.envs[i]._p_bound
        self._fric[i] = p.fric
        self._body[i] = p.body
        env = self.envs[i]
        self.REF[i] = env._ref9
        self.K[i] = env._k
        self.NEXT_TICK[i] = env._next_tick
        self.PAYLOAD[i] = env._payload
        self._fast = env._fast_sensors

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        super().reset(seed=seed if isinstance(seed, int) else None)
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} envs")
        infos = {}
        for i, (env, s) in enumerate(zip(self.envs, seeds, strict=True)):
            _, info = env.reset(seed=s, options=options)
            self._pack(i)
            infos = self._add_info(infos, info, i)
        self._autoreset[:] = False
        obs = self.OBS.astype(self._dtype, copy=self.copy or self._dtype != np.float64)
        return obs, infos

    def step(self, actions):
        n = self.num_envs
        envs = self.envs
        active = self._active
        reset_infos = []
        if self._autoreset.any():
            for i in np.flatnonzero(self._autoreset):
                self.OBS[i], info = envs[i].reset()
                self._pack(i)
                reset_infos.append((i, info))
        np.logical_not(self._autoreset, out=active)
        # the normalised command, clipped, and the valve voltages (HydroarmEnv.begin_step, batched)
        actions = np.ascontiguousarray(actions, dtype=np.float64).reshape(n, 3)
        K = self.K
        n_due = begin_batch(actions, self.A, self.U, self._vlim, active, K, self.NEXT_TICK)
        A = self.A
        self._kernel(self.X, self.U, self._dt_plant, self._sub, self._prm, self._fric, self._spool, self._body,
                     active)
        idx = np.flatnonzero(active) if reset_infos else self._all
        due = np.flatnonzero(active & (K >= self.NEXT_TICK)) if n_due else ()
        for i in due:  # payload changes
            env = envs[i]
            env._k = int(K[i])
            env.apply_payload()
            self._body[i] = env.plant.body
            self.NEXT_TICK[i] = env._next_tick
            self.PAYLOAD[i] = env._payload
        for i in idx:  # each env's own sensor noise stream (SensorModel.measure's layout)
            env = envs[i]
            env._k = int(K[i])
            if self._fast:
                env.sensors.rng.standard_normal(12, out=self.NOISE[i])
            else:
                x = self.X[i]
                q_m, v_m, p_m = env.sensors.measure(env.t, x)
                m = self.MEAS[i]
                m[0:3], m[3:6], m[6:12] = q_m, v_m, p_m
        finish_batch(self.X, K, A, self.A_prev, self._fast, self.NOISE, self.STD, self.MEAS, self.REF,
                     *self._finish_args, self.OBS, self.TERMS, active, self.STATUS)
        status = self.STATUS
        if self._reach:  # the tracking term is the end effector's distance to the target
            for i in idx:
                env = envs[i]
                if status[i] != 1:
                    e = (env.arm.ee_position(self.X[i, 0:3]) - env.target) * env._d_scale
                    self.TERMS[i, 0] = e @ e
                else:
                    self.TERMS[i, 0] = 0.0
        rew, term, trunc = np.empty(n), np.empty(n, np.bool_), np.empty(n, np.bool_)
        outcome_batch(self.TERMS, self._w, status, K, self.n_steps_per_env, A, self.A_prev, active, rew, term, trunc)
        infos = {}
        if idx.size:
            mask = active.copy()
            if reset_infos:
                t = np.where(active, self._times[np.minimum(K, self._times.size - 1)], 0.0)
                terms = np.where(active[:, None], self.TERMS, 0.0)
                infos = {"t": t, "_t": mask, "payload_kg": np.where(active, self.PAYLOAD, 0.0), "_payload_kg": mask}
            else:
                terms = self.TERMS
                infos = {"t": self._times[K], "_t": mask, "payload_kg": self.PAYLOAD.copy(), "_payload_kg": mask}
            for j, name in enumerate(_TERMS):
                infos[f"reward_{name}"] = terms[:, j].copy()
                infos[f"_reward_{name}"] = mask
            infos["diverged"] = (status == 1) & active
            infos["_diverged"] = mask
            infos["joint_limit"] = (status == 2) & active
            infos["_joint_limit"] = mask
        if reset_infos:  # a reset env reports its reset info (t, payload_kg) only
            reset_mask = active.copy()
            for k in ("t", "payload_kg"):
                infos.setdefault(k, np.zeros(n))
            for i, info in reset_infos:
                reset_mask[i] = True
                for k in ("t", "payload_kg"):
                    infos[k][i] = info[k]
            infos["_t"] = infos["_payload_kg"] = reset_mask
        self._autoreset = term | trunc
        if self._dtype != np.float64:
            obs = self.OBS.astype(self._dtype)
        else:
            obs = self.OBS.copy() if self.copy else self.OBS
        return obs, rew, term, trunc, infos

    def close_extras(self, **kwargs) -> None:
        for env in self.envs:
            env.close()


class TrackVectorEnv(BatchVectorEnv):
    """The batch vector env of ``hydroarm/Track-v0``."""

    def __init__(self, num_envs: int = 8, config=None, **kwargs) -> None:
        super().__init__(num_envs, config, task="track", **kwargs)


class ReachVectorEnv(BatchVectorEnv):
    """The batch vector env of ``hydroarm/Reach-v0``."""

    def __init__(self, num_envs: int = 8, config=None, **kwargs) -> None:
        super().__init__(num_envs, config, task="reach", **kwargs)
