"""``ik_mode="velocity"``: the integrated IK follows the commanded pose as the closed form does.

It used to fail on every step: the env gave it the moved pose, and the velocity IK answers with
the state it integrated at the previous call (one step behind, up to ``max_ee_step`` = 2 cm off the
1 mm tolerance). Now it integrates along each step's move (:mod:`ikservo.sim.env.core`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import ikservo  # noqa: F401  (registers the ids)
from ikservo.ik.tracking.options import TrackOptions
from ikservo.sim.env import ENV_ID, POSE_ID

STEPS = 40
# The velocity setpoints miss the commanded pose by at most the IK's position tolerance (1 mm,
# else ik_failed), the closed form's by ~0: the two tools differ by that plus the servo's
# different response to the different ramps; 2 mm leaves the servo 1 mm.
TOOL_TOLERANCE = 2 * TrackOptions().position_tolerance  # [m]


def _episode(env_id: str, ik_mode: str, scripted: bool, seed: int, **kwargs: Any) -> dict[str, Any]:
    env = gym.make(env_id, ik_mode=ik_mode, **kwargs)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    size = env.unwrapped.core.action_size  # type: ignore[attr-defined]
    failures, tools, success = 0, [], 0.0
    for _ in range(STEPS):
        if scripted:  # straight at the goal, full speed, no rotation
            a = np.zeros(size)
            a[:3] = np.clip((obs["desired_goal"][:3] - obs["achieved_goal"][:3]) / 0.02, -1, 1)
        else:
            a = rng.uniform(-1.0, 1.0, size)
        obs, _, terminated, _, info = env.step(a)
        assert not terminated
        failures += int(info["ik_failed"])
        tools.append(env.unwrapped.core.ee[0].copy())  # type: ignore[attr-defined]
        success = info["is_success"]
    return {"failures": failures, "tools": np.array(tools), "success": success}


@pytest.mark.parametrize(
    ("env_id", "kwargs", "scripted"),
    [(ENV_ID, {}, False), (ENV_ID, {}, True), (ENV_ID, {"model": "stanford"}, False),
     (POSE_ID, {}, True)],
)  # fmt: skip
def test_velocity_mode_tracks_like_the_closed_form(
    env_id: str, kwargs: dict[str, Any], scripted: bool
) -> None:
    for seed in range(2):
        velocity = _episode(env_id, "velocity", scripted, seed, **kwargs)
        analytic = _episode(env_id, "analytic", scripted, seed, **kwargs)
        assert analytic["failures"] == 0
        assert velocity["failures"] <= 1, velocity["failures"]  # of 40 full-size steps
        gap = np.abs(velocity["tools"] - analytic["tools"]).max()
        assert gap < TOOL_TOLERANCE, gap
        assert velocity["success"] == analytic["success"]


def test_velocity_mode_is_refused_on_an_arm_it_drifts_on() -> None:
    with pytest.raises(ValueError, match=r"^ikservo/PumaReach-v1: ik_mode: 'velocity' on "
                       r"'arm4dof': its short links .*; allowed: analytic, nr, dls$"):  # fmt: skip
        gym.make("ikservo/PumaReach-v1", model="arm4dof", ik_mode="velocity")
    gym.make(ENV_ID, model="arm4dof", ik_mode="velocity", action_mode="joint_delta")  # no IK
