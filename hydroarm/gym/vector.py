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

from hydroarm.gym._batch import rk4_batch, rk4_batch_parallel
from hydroarm.gym.env import _TERMS, HydroarmEnv

__all__ = ["BatchVectorEnv", "ReachVectorEnv", "TrackVectorEnv"]

_INFO_FLOATS = ("t", "payload_kg", *(f"reward_{k}" for k in _TERMS))
_INFO_BOOLS = ("diverged", "joint_limit")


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
        self.X = np.zeros((n, e0.x.size))
        for i, env in enumerate(self.envs):
            env.x = self.X[i]
        self.U = np.zeros((n, 3))
        self._prm = self._fric = self._body = None
        self._spool = False
        self._active = np.ones(n, dtype=np.bool_)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._obs = np.zeros((n,) + e0.observation_space.shape, e0.observation_space.dtype)
        self._rew = np.zeros(n)
        self._term = np.zeros(n, dtype=np.bool_)
        self._trunc = np.zeros(n, dtype=np.bool_)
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
        self._fric[i] = p.fric
        self._body[i] = p.body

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
            self._obs[i], info = env.reset(seed=s, options=options)
            self._pack(i)
            infos = self._add_info(infos, info, i)
        self._autoreset[:] = False
        return (self._obs.copy() if self.copy else self._obs), infos

    def step(self, actions):
        actions = np.asarray(actions)
        n = self.num_envs
        envs = self.envs
        active = self._active
        reset_infos = []
        for i in range(n):
            if self._autoreset[i]:
                active[i] = False
                self._obs[i], info = envs[i].reset()
                self._pack(i)
                reset_infos.append((i, info))
            else:
                active[i] = True
                self.U[i] = envs[i].begin_step(actions[i])
        self._kernel(self.X, self.U, self._dt_plant, self._sub, self._prm, self._fric, self._spool, self._body,
                     active)
        infos = {}
        if active.any():
            infos = {k: np.zeros(n) for k in _INFO_FLOATS}
            infos.update({k: np.zeros(n, dtype=np.bool_) for k in _INFO_BOOLS})
        for i in range(n):
            if not active[i]:
                self._rew[i] = 0.0
                self._term[i] = self._trunc[i] = False
                continue
            env = envs[i]
            self._obs[i], self._rew[i], self._term[i], self._trunc[i], info = env.end_step()
            if env.payload_changed:
                self._body[i] = env.plant.body
            for k in _INFO_FLOATS:
                infos[k][i] = info[k]
            for k in _INFO_BOOLS:
                infos[k][i] = info[k]
        if infos:
            mask = active.copy()
            for k in _INFO_FLOATS + _INFO_BOOLS:
                infos["_" + k] = mask
        if reset_infos:  # a reset env reports its reset info (t, payload_kg) only
            reset_mask = active.copy()
            for k in ("t", "payload_kg"):
                infos.setdefault(k, np.zeros(n))
            for i, info in reset_infos:
                reset_mask[i] = True
                for k in ("t", "payload_kg"):
                    infos[k][i] = info[k]
            infos["_t"] = infos["_payload_kg"] = reset_mask
        self._autoreset = self._term | self._trunc
        obs = self._obs.copy() if self.copy else self._obs
        return obs, self._rew.copy(), self._term.copy(), self._trunc.copy(), infos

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
