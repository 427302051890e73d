"""The reach task: reward, success and the ``info`` of a step, for one simulation or a batch.

:func:`compute_reward` depends on the goals (and, with a control weight, on ``info``) alone, so
hindsight relabelling can call it on whole batches: ``compute_reward(ag (B, 3), dg (B, 3), infos)``
equals B calls on single samples.

The info of every step and reset has the same keys:

- ``is_success``: the tool point is within ``distance_threshold`` of the goal (bool);
- ``distance``: that distance [m];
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
    """The reward of reaching achieved_goal for desired_goal (3,) or (B, 3); shape () or (B,).

    Every argument is checked first (:mod:`ikservo.sim.env.inputs`): a mistake is one
    ``ValueError`` naming it.

    Args:
        config: the env's configuration (reward type, threshold, weights).
        achieved_goal: tool points [m], (3,) or (B, 3).
        desired_goal: goals [m], same shape.
        info: None, the step's info, or a sequence of B infos; read only for ``control_cost``
            when ``reward_control_weight`` > 0.
    """
    a, d = inputs.goals(achieved_goal, desired_goal)
    checked = inputs.infos(info, a.shape)
    cost = inputs.control_costs(checked, a.shape) if config.reward_control_weight > 0 else 0.0
    return reward_of(config, distance(a, d), cost)


def reward_of(config: ReachConfig, gap: Array, cost: Array | float) -> Array:
    """The reward for distances ``gap`` [m] (shape () or (B,)) and their control costs (same).

    Args:
        config: the env's configuration (reward type, threshold, weights).
        gap: ‖achieved − desired‖ [m].
        cost: ‖action‖² per goal (read when ``reward_control_weight`` > 0).
    """
    if config.reward_type == "sparse":
        reward: Array = (gap < config.distance_threshold).astype(np.float64) - 1.0
    else:
        reward = -config.reward_dist_weight * gap
    if config.reward_control_weight > 0:
        reward = reward - config.reward_control_weight * cost
    return reward


def info_arrays(core: ReachCore, outcome: Outcome | None) -> dict[str, npt.NDArray[Any]]:
    """Every info key as an array over the N simulations (a reset's: ``outcome`` None)."""
    n = core.nsim
    d = distance(core.ee, core.goal)
    zeros, no = np.zeros(n), np.zeros(n, dtype=bool)
    o = outcome or Outcome(zeros, zeros, no, no, zeros, np.ones(n, dtype=bool))
    return {
        "is_success": d < core.config.distance_threshold,
        "distance": d,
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
