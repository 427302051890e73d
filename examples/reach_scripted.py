"""A scripted policy for ``ikservo/PumaReach-v0``: move the commanded tool point to the goal.

The ``ee_delta`` observation ends with the commanded tool point and the joint setpoint, so the
policy steps the command straight at the goal, ``max_ee_step`` at a time, and then holds it; the
servo follows. Run it (from the repository, with the project installed)::

    python examples/reach_scripted.py --episodes 100

It prints the share of goals reached at the end of the episode (``info["is_success"]``).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import numpy.typing as npt

ENV_ID = (
    "ikservo:ikservo/PumaReach-v0"  # the module prefix: gymnasium imports ikservo, which registers
)
COMMAND = slice(18, 21)  # the commanded tool point [m]: env.unwrapped.observation_layout


def policy(
    obs: dict[str, npt.NDArray[np.float64]], max_ee_step: float = 0.02
) -> npt.NDArray[np.float32]:
    """The action (3,) that moves the commanded tool point toward the goal by at most a step."""
    step = (obs["desired_goal"] - obs["observation"][COMMAND]) / max_ee_step
    return np.clip(step, -1.0, 1.0).astype(np.float32)


def success_rate(episodes: int, seed: int = 0, **kwargs: object) -> float:
    """The share of ``episodes`` seeded episodes (seed, seed + 1, ...) that end at the goal."""
    env = gym.make(ENV_ID, **kwargs)
    assert env.unwrapped.observation_layout["command_position"] == COMMAND  # type: ignore[attr-defined]
    reached = 0
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            done = terminated or truncated
        reached += bool(info["is_success"])
    env.close()
    return reached / episodes


def main() -> None:
    """Run the policy and print its success rate."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rate = success_rate(args.episodes, args.seed)
    print(f"scripted policy: {rate:.1%} of {args.episodes} goals reached (seeds {args.seed}..)")


if __name__ == "__main__":
    main()
