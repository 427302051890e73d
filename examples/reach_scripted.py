"""A scripted policy for the reach envs: move the commanded tool pose straight to the goal.

The ``ee_delta`` observation holds the commanded tool point (and, for pose goals, the commanded
orientation): the policy steps the command at the goal, ``max_ee_step`` (and
``max_rotation_step``) at a time, and then holds it; the servo follows. Run it (from the
repository, with the project installed)::

    python examples/reach_scripted.py --episodes 100
    python examples/reach_scripted.py --env-id ikservo/PumaPoseReach-v0 --model stanford

It prints the share of goals reached at the end of the episode (``info["is_success"]``).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import mujoco
import numpy as np
import numpy.typing as npt

ENV_ID = "ikservo/PumaReach-v0"
PREFIX = "ikservo:"  # the module prefix: gymnasium imports ikservo, which registers the ids
Array = npt.NDArray[np.float64]


def rotation_to(goal: Array, command: Array) -> Array:
    """The world-frame rotation vector (3,) [rad] turning quaternion ``command`` into ``goal``."""
    inverse, turn, w = np.empty(4), np.empty(4), np.empty(3)
    mujoco.mju_negQuat(inverse, command)
    mujoco.mju_mulQuat(turn, goal, inverse)
    mujoco.mju_quat2Vel(w, turn, 1.0)
    return w


def policy(
    obs: dict[str, Array], layout: dict[str, slice], max_ee_step: float = 0.02,
    max_rotation_step: float = 0.1,
) -> npt.NDArray[np.float32]:  # fmt: skip
    """The action that moves the commanded pose toward the goal by at most a step.

    Args:
        obs: the env's Dict observation.
        layout: the env's ``observation_layout`` (name → slice of ``obs["observation"]``).
        max_ee_step: the env's largest tool move per step [m].
        max_rotation_step: the env's largest rotation per step [rad] (pose goals).
    """
    goal, seen = obs["desired_goal"], obs["observation"]
    step = (goal[:3] - seen[layout["command_position"]]) / max_ee_step
    if "command_orientation" in layout:  # a pose goal: rotate the command too
        turn = rotation_to(goal[3:], seen[layout["command_orientation"]]) / max_rotation_step
        step = np.concatenate([step, turn])
    return np.clip(step, -1.0, 1.0).astype(np.float32)


def success_rate(
    episodes: int, seed: int = 0, env_id: str = ENV_ID, **kwargs: object
) -> float:  # fmt: skip
    """The share of ``episodes`` seeded episodes (seed, seed + 1, ...) that end at the goal."""
    env = gym.make(PREFIX + env_id, **kwargs)
    layout = env.unwrapped.observation_layout  # type: ignore[attr-defined]
    reached = 0.0
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs, layout))
            done = terminated or truncated
        reached += info["is_success"]
    env.close()
    return reached / episodes


def main() -> None:
    """Run the policy and print its success rate."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env-id", default=ENV_ID, help="a registered id (default: %(default)s)")
    parser.add_argument("--model", default="puma560", help="the arm: puma560, stanford, arm4dof")
    args = parser.parse_args()
    rate = success_rate(args.episodes, args.seed, args.env_id, model=args.model)
    print(
        f"scripted policy on {args.env_id} ({args.model}): {rate:.1%} of {args.episodes} goals "
        f"reached (seeds {args.seed}..)"
    )


if __name__ == "__main__":
    main()
