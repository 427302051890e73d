"""The random-policy baseline of ``ikservo/PumaReach-v0``: uniform actions, the same episodes.

    python examples/reach_random.py --episodes 100

It prints the share of goals reached at the end of the episode and the mean final distance, the
floor a learned policy has to beat (compare ``reach_scripted.py``, the ceiling).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

ENV_ID = "ikservo:ikservo/PumaReach-v0"


def main() -> None:
    """Run uniform random actions and print the success rate and the final distance."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = gym.make(ENV_ID)
    env.action_space.seed(args.seed)
    reached, distances = 0, []
    for k in range(args.episodes):
        env.reset(seed=args.seed + k)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            done = terminated or truncated
        reached += bool(info["is_success"])
        distances.append(info["distance"])
    print(
        f"random policy: {reached / args.episodes:.1%} of {args.episodes} goals reached, "
        f"final distance {np.mean(distances):.3f} m mean"
    )


if __name__ == "__main__":
    main()
