"""hydroarm/Track-v0: AFBSMC as the baseline policy, and a small learned agent if one can be trained.

    python examples/gym_baseline.py                 # evaluates AFBSMC (and a closed valve) on 3 seeds
    python examples/gym_baseline.py --train 20000   # + trains SAC for 20,000 steps if stable-baselines3
                                                    #   is installed (pip install 'hydroarm[gym-train]')

The learned policy and AFBSMC are evaluated on the same seeds: the same payload schedules, plant
parameters and sensor noise (docs/gym.md). Episodes are ``--episode-s`` long (default 2 s).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys

import gymnasium as gym
import numpy as np

import hydroarm.gym  # noqa: F401  (registers hydroarm/Track-v0 and hydroarm/Reach-v0)
from hydroarm.gym import ControllerPolicy, evaluate


def _table(name: str, rows: list[dict]) -> str:
    ret = np.mean([r["return"] for r in rows])
    rmse = np.mean([r["rmse_deg"] for r in rows])
    ended = sum(r["terminated"] for r in rows)
    return f"{name:>12}  mean return {ret:12.1f}   mean RMSE {rmse:7.3f} deg   terminated {ended}/{len(rows)}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episode-s", type=float, default=2.0, help="episode length [s] (default 2)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="evaluation seeds")
    ap.add_argument("--train", type=int, default=0, metavar="STEPS",
                    help="train SAC (stable-baselines3) for STEPS env steps, if it is installed")
    args = ap.parse_args(argv)
    if args.episode_s <= 0:
        print(f"gym_baseline: --episode-s must be > 0 [s], got {args.episode_s:g}", file=sys.stderr)
        return 2

    env = gym.make("hydroarm/Track-v0", episode_s=args.episode_s)
    print(f"hydroarm/Track-v0, {args.episode_s:g} s episodes, seeds {args.seeds}")
    print(_table("afbsmc", evaluate(env, ControllerPolicy(env, "afbsmc"), args.seeds)))
    print(_table("closed valve", evaluate(env, lambda obs: np.zeros(3), args.seeds)))

    if args.train:
        if importlib.util.find_spec("stable_baselines3") is None:
            print("stable-baselines3 is not installed (pip install 'hydroarm[gym-train]'): no agent trained")
            return 0
        from stable_baselines3 import SAC

        train_env = gym.make("hydroarm/Track-v0", episode_s=args.episode_s, dtype="float32", obs_normalise=True)
        model = SAC("MlpPolicy", train_env, seed=0, verbose=0)
        model.learn(total_timesteps=args.train)
        eval_env = gym.make("hydroarm/Track-v0", episode_s=args.episode_s, dtype="float32", obs_normalise=True)

        def agent(obs):
            return model.predict(obs, deterministic=True)[0]

        print(_table(f"SAC {args.train}", evaluate(eval_env, agent, args.seeds)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
