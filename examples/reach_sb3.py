"""Train SAC + HER (stable-baselines3) on ``ikservo/PumaReach-v0``, then measure its success rate.

Needs the ``rl`` extra (stable-baselines3 and torch; not in ``make test``, not run in CI)::

    make rl                         # torch 2.13.0, then requirements-rl.lock, into .venv
    .venv/bin/python examples/reach_sb3.py --steps 100000

SAC on the Dict observation with hindsight experience replay (the ``future`` strategy, four
relabelled goals per transition, rewards recomputed by the env's vectorized ``compute_reward``);
hyperparameters as the RL Baselines3 Zoo's for FetchReach. After training, the deterministic
policy runs ``--eval-episodes`` seeded episodes (seeds 10000, 10001, ...): the share that end at
the goal (``info["is_success"]``) and the mean final distance are printed.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import SAC, HerReplayBuffer

ENV_ID = "ikservo:ikservo/PumaReach-v0"
EVAL_SEED = 10_000


def make_model(env: gym.Env[Any, Any], seed: int, verbose: int = 0) -> SAC:
    """SAC + HER on ``env`` with the RL Baselines3 Zoo's FetchReach hyperparameters.

    The one place they are written: ``benchmarks/learn.py`` trains with this too.
    """
    return SAC(
        "MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_rate=1e-3, buffer_size=1_000_000, batch_size=256, gamma=0.95, tau=0.05,
        learning_starts=1000, policy_kwargs={"net_arch": [64, 64]}, seed=seed, verbose=verbose,
    )  # fmt: skip


def evaluate(model: SAC, episodes: int) -> tuple[float, float]:
    """(share of seeded episodes the deterministic policy ends at the goal, mean final distance)."""
    env = gym.make(ENV_ID)
    reached, distance = 0, 0.0
    for k in range(episodes):
        obs, info = env.reset(seed=EVAL_SEED + k)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        reached += bool(info["is_success"])
        distance += info["distance"]
    return reached / episodes, distance / episodes


def main() -> None:
    """Train, evaluate, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000, help="environment steps to train")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--save", default="", help="where to save the trained model (.zip)")
    parser.add_argument("--verbose", type=int, default=0, help="1: SB3's progress log")
    args = parser.parse_args()
    torch.set_num_threads(1)  # small networks: threads cost more than they give
    model = make_model(gym.make(ENV_ID), args.seed, args.verbose)
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps, log_interval=20)
    wall = time.perf_counter() - start
    rate, distance = evaluate(model, args.eval_episodes)
    print(
        f"SAC + HER after {args.steps} steps ({wall:.0f} s, seed {args.seed}): "
        f"{rate:.1%} of {args.eval_episodes} evaluation goals reached, "
        f"final distance {distance * 100:.1f} cm mean"
    )
    if args.save:
        model.save(args.save)


if __name__ == "__main__":
    main()
