"""What the agent sees of a reach simulation: the observation vector and the two goals.

The observation is [q, q̇ (the sensors', noisy with ``sensor_noise``), the tool point p(q) and its
velocity J_v(q)·q̇ from those, the command], and with ``task="pose"`` also the tool orientation
from the same readings (a unit quaternion, (w, x, y, z)) and, in ``ee_delta``, the commanded one.
The command is [commanded tool point (3), joint setpoint (n)] (``ee_delta``), the joint setpoint
(n) (``joint_delta``) or the last action (n) (``torque``).

The achieved goal is the tool's position (and orientation) in the form of the desired goal:
``achieved_goal="true"`` (the default) the actual tool pose, noise-free, so that reward and
success measure where the tool is; ``"measured"`` the pose the noisy readings give, the one in the
observation, so that reward and success are what the agent can see. Without sensor noise the two
are one, bit for bit.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.ik.kinematics_many import fk_many, tool_points
from ikservo.sim.env.config import ReachConfig
from ikservo.sim.env.core import ReachCore
from ikservo.sim.env.pose import quaternions

Array = npt.NDArray[np.float64]


class Observed(NamedTuple):
    """The observation of R simulations.

    Attributes:
        observation: shape (R, D).
        achieved_goal: shape (R, goal size) [m, quaternion].
        desired_goal: shape (R, goal size) [m, quaternion].
    """

    observation: Array
    achieved_goal: Array
    desired_goal: Array


def observe(
    core: ReachCore, rows: npt.NDArray[np.int64], rngs: list[np.random.Generator]
) -> Observed:
    """The observation of simulations ``rows``, fresh; row r's noise from its generator ``rngs[r]``.

    Also keeps the achieved goals in ``core.achieved`` (the info's distance and success read it).
    """
    c, chain = core.config, core.chain
    q, qd = core.q[rows], core.qd[rows]
    if c.has_noise:
        position_std, velocity_std = c.sensor_noise
        for r, rng in enumerate(rngs):
            q[r] += rng.normal(0.0, position_std, chain.n)
            qd[r] += rng.normal(0.0, velocity_std, chain.n)
    p, v = tool_points(chain, q, qd)
    if core.mode == "ee_delta":  # only this mode's command is gathered
        parts = [q, qd, p, v, core.T_cmd[rows, :3, 3], core.q_sp[rows]]
    else:
        parts = [
            q,
            qd,
            p,
            v,
            core.q_sp[rows] if core.mode == "joint_delta" else core.last_action[rows],
        ]
    measured = c.achieved_goal == "measured" and c.has_noise  # else the same pose: the true one
    achieved = p if measured else core.ee[rows]
    if c.pose:
        seen = quaternions(fk_many(chain, q)[:, :3, :3]) if c.has_noise else core.ee_quat[rows]
        parts.append(seen)
        if core.mode == "ee_delta":
            parts.append(quaternions(core.T_cmd[rows, :3, :3]))
        achieved = np.concatenate([achieved, seen if measured else core.ee_quat[rows]], axis=1)
    core.achieved[rows] = achieved
    return Observed(np.concatenate(parts, axis=1), core.achieved[rows], core.goal[rows])


def layout(config: ReachConfig, n: int) -> dict[str, slice]:
    """Where each part of the observation is, by name, for an arm of n joints.

    ``q``, ``qd``, ``tool_position``, ``tool_velocity``, then ``command_position`` and
    ``setpoint`` (``ee_delta``), ``setpoint`` (``joint_delta``) or ``last_action`` (``torque``);
    with ``task="pose"`` then ``tool_orientation`` and (``ee_delta``) ``command_orientation``.
    """
    parts = [("q", n), ("qd", n), ("tool_position", 3), ("tool_velocity", 3)]
    parts += {
        "ee_delta": [("command_position", 3), ("setpoint", n)],
        "joint_delta": [("setpoint", n)],
        "torque": [("last_action", n)],
    }[config.action_mode]
    if config.pose:
        parts.append(("tool_orientation", 4))
        if config.action_mode == "ee_delta":
            parts.append(("command_orientation", 4))
    ends = np.cumsum([size for _, size in parts])
    return {name: slice(int(e - size), int(e)) for (name, size), e in zip(parts, ends, strict=True)}


def observation_size(config: ReachConfig, n: int) -> int:
    """D, the observation's length."""
    return int(max(s.stop for s in layout(config, n).values()))
