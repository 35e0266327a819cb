"""Gymnasium environments of the hydraulic arm (docs/gym.md). Importing this registers:

- ``hydroarm/Track-v0`` (:class:`~hydroarm.gym.env.TrackEnv`): follow the scenario's joint
  reference under a payload schedule;
- ``hydroarm/Reach-v0`` (:class:`~hydroarm.gym.env.ReachEnv`): bring the end effector to a
  Cartesian target carrying an unknown payload.

``gymnasium.make_vec(id, num_envs)`` gives the :class:`~hydroarm.gym.vector.BatchVectorEnv` of the
task (all plants in one compiled call); ``vectorization_mode="sync"``/``"async"`` give
Gymnasium's own vector envs of single envs. Needs the ``gym`` extra
(``pip install hydroarm[gym]``).
"""

from __future__ import annotations

try:
    import gymnasium
except ModuleNotFoundError as exc:  # pragma: no cover - depends on the install
    raise ModuleNotFoundError("hydroarm.gym needs gymnasium: pip install 'hydroarm[gym]'") from exc

from hydroarm.gym.config import EnvConfig, make_config
from hydroarm.gym.env import HydroarmEnv, ReachEnv, TrackEnv
from hydroarm.gym.policies import ControllerPolicy, evaluate

__all__ = ["ENV_IDS", "BatchVectorEnv", "ControllerPolicy", "EnvConfig", "HydroarmEnv", "ReachEnv", "TrackEnv",
           "evaluate", "make_config"]

ENV_IDS = ("hydroarm/Track-v0", "hydroarm/Reach-v0")


def __getattr__(name: str):
    if name == "BatchVectorEnv":  # compiles the batch kernel on first use
        from hydroarm.gym.vector import BatchVectorEnv

        return BatchVectorEnv
    raise AttributeError(f"module 'hydroarm.gym' has no attribute {name!r}")


def _register() -> None:
    for env_id, name in (("hydroarm/Track-v0", "Track"), ("hydroarm/Reach-v0", "Reach")):
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=f"hydroarm.gym.env:{name}Env",
                               vector_entry_point=f"hydroarm.gym.vector:{name}VectorEnv")


_register()
