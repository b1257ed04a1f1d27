"""The brake-guidance environment with Stable-Baselines3 (PPO), for those who have it.

    pip install stable-baselines3       # not a dependency of friwalk-mj; not run in CI
    python examples/train_sb3.py --steps 200000 --out ppo_brakes

Stable-Baselines3 takes the environment as it is (Gymnasium's API). Its policies are not
controllers of ``friwalk league`` (they need PyTorch at run time); the numpy policy of
``examples/train_brake_policy.py`` is. The episode family, reward and observation are those of
docs/gym.md; the ideal plant keeps an episode fast.
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import friwalk_mj.envs
from friwalk_mj.envs import EpisodeFamily


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=200_000, help="environment steps")
    parser.add_argument("--envs", type=int, default=2, help="environments in subprocesses")
    parser.add_argument("--out", default="ppo_brakes", help="where the model is saved")
    args = parser.parse_args()

    kwargs = {
        "scenario": "paper-cooperative",
        "overrides": ["plant=unicycle", "duration=40"],
        "episodes": EpisodeFamily(kinds=("cooperative", "uncooperative")),
    }
    vec = make_vec_env(
        friwalk_mj.envs.ENV_ID, n_envs=args.envs, env_kwargs=kwargs, vec_env_cls=SubprocVecEnv
    )
    model = PPO("MlpPolicy", vec, n_steps=2048, batch_size=256, verbose=1, seed=0)
    model.learn(total_timesteps=args.steps)
    model.save(args.out)

    env = gymnasium.make(friwalk_mj.envs.ENV_ID, **kwargs)
    obs, _ = env.reset(seed=1, options={"fixed": True})
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(np.asarray(action))
        total += float(reward)
        done = terminated or truncated
    print(f"paper-cooperative as it is: return {total:.2f}, metrics {info['metrics']}")


if __name__ == "__main__":
    main()
