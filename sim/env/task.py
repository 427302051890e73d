"""The reach task: reward, success and the ``info`` of a step, for one simulation or a batch.

:func:`compute_reward` depends on the goals (and, with a control weight, on ``info``) alone, so
hindsight relabelling can call it on whole batches: ``compute_reward(ag (B, G), dg (B, G), infos)``
equals B calls on single samples, and the step's reward is that function of its goals bit for
bit. :func:`compute_terminated` and :func:`compute_truncated` are gymnasium-robotics' ``GoalEnv``
pair: a step terminates when its simulation diverged (``info["diverged"]``), and the env itself
never truncates (the registration's ``max_episode_steps`` does, through ``TimeLimit``).

Goals are tool positions (G = 3) [m], or with ``task="pose"`` positions and unit quaternions
(w, x, y, z) (G = 7): success is then within ``distance_threshold`` and within
``angle_threshold`` of the goal's orientation, and the dense reward subtracts
``reward_angle_weight`` · angle too.

The info of every step and reset has the same keys:

- ``is_success``: the achieved goal is within the thresholds of the desired one, 1.0 or 0.0
  (a float, as gymnasium-robotics and stable-baselines3's loggers take it);
- ``distance``: the distance between their positions [m];
- ``angle`` (``task="pose"`` only): the rotation angle between their orientations [rad];
- ``tracking_error``: ‖p(q_setpoint) − p_ee‖ at the step's end [m], the servo's lag (0 in
  ``torque`` mode and at a reset);
- ``saturation``: the share of the step's torque samples (servo ticks × joints) at the limit;
- ``ik_failed``: the IK could not reach the commanded pose this step, the setpoint was held;
- ``action_clipped``: the action was clipped (outside [−1, 1], the command box, the joint
  limits);
- ``ik_failures``, ``clipped_actions``: the episode's counts of both (int);
- ``control_cost``: ‖action‖² of the clipped action;
- ``diverged``: the simulation blew up (joint speed bound, MuJoCo reset): the episode terminated;
- ``payload_kg``: this episode's payload mass [kg].
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from ikservo.sim.env import inputs
from ikservo.sim.env.config import ReachConfig
from ikservo.sim.env.core import Outcome, ReachCore
from ikservo.sim.env.pose import angle

Array = npt.NDArray[np.float64]
Info = Mapping[str, Any]


def distance(achieved_goal: npt.ArrayLike, desired_goal: npt.ArrayLike) -> Array:
    """‖achieved − desired‖ over the last axis [m]: (3,) → (), (B, 3) → (B,)."""
    a, d = np.asarray(achieved_goal, np.float64), np.asarray(desired_goal, np.float64)
    gap: Array = np.linalg.norm(a - d, axis=-1)
    return gap


def compute_reward(
    config: ReachConfig, achieved_goal: Any, desired_goal: Any, info: Any
) -> Array:  # fmt: skip
    """The reward of reaching achieved_goal for desired_goal (G,) or (B, G); shape () or (B,).

    Every argument is checked first (:mod:`ikservo.sim.env.inputs`): a mistake is one
    ``ValueError`` naming it.

    Args:
        config: the env's configuration (task, reward type, thresholds, weights).
        achieved_goal: achieved goals [m, quaternion], (G,) or (B, G).
        desired_goal: desired goals, same shape.
        info: None, the step's info, or a sequence of B infos; read only for ``control_cost``
            when ``reward_control_weight`` > 0.
    """
    a, d = inputs.goals(achieved_goal, desired_goal, goal_size(config))
    checked = inputs.infos(info, a.shape)
    cost = inputs.control_costs(checked, a.shape) if config.reward_control_weight > 0 else 0.0
    return goal_reward(config, a, d, cost)


def compute_terminated(
    config: ReachConfig, achieved_goal: Any, desired_goal: Any, info: Any
) -> npt.NDArray[np.bool_]:  # fmt: skip
    """Whether each step terminated, shape () or (B,): its ``info["diverged"]`` (checked goals).

    Args:
        config: the env's configuration (the goals' size).
        achieved_goal: achieved goals, (G,) or (B, G).
        desired_goal: desired goals, same shape.
        info: the step's info, or a sequence of B infos (each with ``diverged``).
    """
    a, _ = inputs.goals(achieved_goal, desired_goal, goal_size(config))
    return inputs.diverged(inputs.infos(info, a.shape), a.shape)


def compute_truncated(
    config: ReachConfig, achieved_goal: Any, desired_goal: Any, info: Any
) -> npt.NDArray[np.bool_]:  # fmt: skip
    """False for each step, shape () or (B,): the env never truncates (``TimeLimit`` does)."""
    a, _ = inputs.goals(achieved_goal, desired_goal, goal_size(config))
    inputs.infos(info, a.shape)
    return np.zeros(a.shape[:-1], dtype=bool)


def goal_size(config: ReachConfig) -> int:
    """G: 3 (a position [m]) or 7 (and a unit quaternion, ``task="pose"``)."""
    return 7 if config.pose else 3


def goal_errors(
    config: ReachConfig, achieved: Array, desired: Array
) -> tuple[Array, Array | None]:  # fmt: skip
    """(distance [m], angle [rad]) between goals (..., G); the angle is None for position goals."""
    if not config.pose:
        return distance(achieved, desired), None
    return distance(achieved[..., :3], desired[..., :3]), angle(achieved[..., 3:], desired[..., 3:])


def succeeded(config: ReachConfig, gap: Array, turn: Array | None) -> npt.NDArray[np.bool_]:
    """Within ``distance_threshold`` (and, for poses, ``angle_threshold``) of the goal."""
    near: npt.NDArray[np.bool_] = gap < config.distance_threshold
    return near if turn is None else near & (turn < config.angle_threshold)


def goal_reward(config: ReachConfig, achieved: Array, desired: Array, cost: Array | float) -> Array:
    """The reward of goals (..., G): the step's and :func:`compute_reward`'s one computation."""
    gap, turn = goal_errors(config, achieved, desired)
    return reward_of(config, gap, cost, turn)


def reward_of(
    config: ReachConfig, gap: Array, cost: Array | float, turn: Array | None = None
) -> Array:  # fmt: skip
    """The reward for distances ``gap`` [m] (shape () or (B,)) and their control costs (same).

    Args:
        config: the env's configuration (reward type, thresholds, weights).
        gap: ‖achieved − desired‖ of the positions [m].
        cost: ‖action‖² per goal (read when ``reward_control_weight`` > 0).
        turn: ``task="pose"``: the angles between the orientations [rad].
    """
    if config.reward_type == "sparse":
        reward: Array = succeeded(config, gap, turn).astype(np.float64) - 1.0
    else:
        reward = -config.reward_dist_weight * gap
        if turn is not None:
            reward = reward - config.reward_angle_weight * turn
    if config.reward_control_weight > 0:
        reward = reward - config.reward_control_weight * cost
    return reward


def info_arrays(core: ReachCore, outcome: Outcome | None) -> dict[str, npt.NDArray[Any]]:
    """Every info key as an array over the N simulations (a reset's: ``outcome`` None)."""
    n, c = core.nsim, core.config
    d, turn = goal_errors(c, core.achieved, core.goal)
    zeros, no = np.zeros(n), np.zeros(n, dtype=bool)
    o = outcome or Outcome(zeros, zeros, no, no, zeros, np.ones(n, dtype=bool))
    return {
        "is_success": succeeded(c, d, turn).astype(np.float64),
        "distance": d,
        **({"angle": turn} if turn is not None else {}),
        "tracking_error": o.tracking_error.copy(),
        "saturation": o.saturation.copy(),
        "ik_failed": o.ik_failed.copy(),
        "action_clipped": o.clipped.copy(),
        "ik_failures": core.ik_failures.copy(),
        "clipped_actions": core.clipped_actions.copy(),
        "control_cost": o.control_cost.copy(),
        "diverged": ~o.alive,
        "payload_kg": core.payload.copy(),
    }


def info_row(arrays: Mapping[str, npt.NDArray[Any]], i: int) -> dict[str, Any]:
    """Simulation i's info as Python scalars (bool, int, float), as a single env returns it."""
    return {k: v[i].item() for k, v in arrays.items()}
