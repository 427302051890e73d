"""The pose task (``ikservo/PumaPoseReach-v0``) and the other arms (``model=``): goals, reward,
success, the ee_delta path reaching them, determinism, the vector env, and the refusals."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import ikservo  # noqa: F401  (registers the ids)
from ikservo.ik.kinematics import fk
from ikservo.ik.lie import exp_so3
from ikservo.models.loader import available
from ikservo.sim.env import ENV_ID, FETCH_ID, POSE_ID
from ikservo.sim.env.arms import ARMS, MODELS
from ikservo.sim.env.pose import angle, quaternions
from ikservo.sim.env.reach import PumaReachEnv
from tests.sim.env.test_env import RANDOMISED, _example, _rollout, _same
from tests.sim.env.test_env_vector import _same as _same_vector

POSE_ARMS = [m for m, arm in ARMS.items() if "pose" in arm.tasks]


@pytest.mark.parametrize("model", POSE_ARMS)
def test_the_scripted_policy_reaches_pose_goals_at_1_cm_and_20_mrad(model: str) -> None:
    """Through the same ee_delta IK path: position and orientation, tight thresholds."""
    rate = _example("reach_scripted").success_rate(
        20, seed=0, env_id=POSE_ID, model=model, distance_threshold=0.01, angle_threshold=0.02
    )
    assert rate >= 0.95


@pytest.mark.parametrize("model", [m for m in ARMS if m != "puma560"])
def test_the_scripted_policy_reaches_position_goals_on_the_other_arms(model: str) -> None:
    rate = _example("reach_scripted").success_rate(20, seed=0, env_id=ENV_ID, model=model)
    assert rate >= 0.95


@pytest.mark.parametrize("model", POSE_ARMS)
def test_pose_goals_are_canonical_unit_quaternions_within_the_goal_rotation(model: str) -> None:
    env = PumaReachEnv(task="pose", model=model, goal_rotation=0.4)
    core, turns = env.core, []
    R_home = fk(core.chain, core.q_home)[:3, :3]
    for seed in range(30):
        obs, info = env.reset(seed=seed)
        goal = obs["desired_goal"]
        assert goal.shape == (7,) and goal[3] >= 0.0
        assert np.linalg.norm(goal[3:]) == pytest.approx(1.0, abs=1e-12)
        turns.append(float(angle(goal[3:], quaternions(R_home[None])[0])))
        assert info["angle"] == pytest.approx(turns[-1], abs=1e-7)
        assert core.goals.reachable(goal[None], core.q_home)[0]
        low, high = core.region
        assert np.all((goal[:3] >= low) & (goal[:3] <= high))
    assert max(turns) <= 0.4 + 1e-9 and min(turns) < 0.1 < 0.3 < max(turns)  # spread over it


def test_pose_reward_and_success_need_both_position_and_orientation() -> None:
    env = PumaReachEnv(task="pose", distance_threshold=0.05, angle_threshold=0.1)
    dense = PumaReachEnv(task="pose", reward_type="dense", reward_angle_weight=0.5)
    p, q = np.array([0.6, -0.1, 0.5]), quaternions(np.eye(3)[None])[0]
    turned = quaternions(exp_so3(np.array([0.0, 0.2, 0.0]))[None])[0]  # 0.2 rad about y
    desired = np.concatenate([p, q])
    cases = {  # achieved goal: (sparse reward, distance [m], angle [rad])
        "both": (np.concatenate([p + 0.02, q]), 0.0, 0.02 * np.sqrt(3), 0.0),
        "far": (np.concatenate([p + np.array([0.06, 0, 0]), q]), -1.0, 0.06, 0.0),
        "turned": (np.concatenate([p, turned]), -1.0, 0.0, 0.2),
        "flipped sign": (np.concatenate([p, -q]), 0.0, 0.0, 0.0),
    }
    for name, (achieved, sparse, gap, turn) in cases.items():
        assert env.compute_reward(achieved, desired, None) == sparse, name
        expected = -(gap + 0.5 * turn)
        assert dense.compute_reward(achieved, desired, None) == pytest.approx(expected, abs=1e-9)
    batch = np.array([c[0] for c in cases.values()])
    rewards = env.compute_reward(batch, np.tile(desired, (4, 1)), None)
    assert rewards.tolist() == [c[1] for c in cases.values()]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"task": "pose"},
        {"task": "pose", "model": "stanford", "achieved_goal": "measured"},
        {"model": "stanford", "action_mode": "joint_delta"},
        {"model": "arm4dof"},
        {"model": "arm4dof", "action_mode": "torque"},
    ],
)
def test_equal_seeds_give_bit_identical_steps_on_every_task_and_arm(kwargs: dict[str, Any]) -> None:
    a, b = (gym.make(FETCH_ID, max_episode_steps=12, **RANDOMISED, **kwargs) for _ in "ab")
    first = _rollout(a, 7, 30)
    assert _same(first, _rollout(b, 7, 30))
    _rollout(a, 99, 20)
    assert _same(first, _rollout(a, 7, 30))
    assert not _same(first, _rollout(b, 8, 30))


@pytest.mark.parametrize(
    ("env_id", "kwargs", "autoreset"),
    [
        (FETCH_ID, {}, AutoresetMode.NEXT_STEP),
        (POSE_ID, {}, AutoresetMode.NEXT_STEP),
        (POSE_ID, {"model": "stanford", "achieved_goal": "measured"}, AutoresetMode.SAME_STEP),
        (FETCH_ID, {"model": "arm4dof"}, AutoresetMode.NEXT_STEP),
    ],
)
def test_the_vector_env_matches_n_single_envs_on_the_new_ids_and_arms(
    env_id: str, kwargs: dict[str, Any], autoreset: AutoresetMode
) -> None:
    n, every = 3, {**RANDOMISED, "max_episode_steps": 4, **kwargs}
    native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                          autoreset_mode=autoreset, **every)  # fmt: skip
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": autoreset}, **every)  # fmt: skip
    assert native.single_observation_space == sync.single_observation_space
    _same_vector(native.reset(seed=5), sync.reset(seed=5), "reset")
    native.action_space.seed(1)
    for k in range(9):  # two autoresets
        actions = native.action_space.sample() * 1.5
        _same_vector(native.step(actions), sync.step(actions), f"step {k}")


def test_every_shipped_arm_is_either_supported_or_refused_with_its_reason() -> None:
    assert set(MODELS) == set(available())


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"model": "planar_2r"}, r"model: 'planar_2r': its tool moves in a plane .*; allowed: "
         r"puma560, stanford, arm4dof"),
        ({"model": "kuka"}, r"model: 'kuka' is not a shipped arm; allowed: puma560"),
        ({"model": "arm4dof", "task": "pose"}, r"task: 'pose' on 'arm4dof': it has 4 joints "
         r"and sets only its tool's position and approach angle; allowed: task position "
         r"\(task 'pose': model puma560, stanford\)"),
        ({"model": "arm4dof", "orientation": True}, r"orientation: model 'arm4dof' cannot rotate"),
        ({"task": "orientation"}, r"task: 'orientation' is not allowed.*: position, pose"),
        ({"task": "pose", "angle_threshold": 0.0}, r"angle_threshold: must be a finite number > 0"),
    ],
)  # fmt: skip
def test_tasks_an_arm_cannot_do_are_refused_naming_why(
    kwargs: dict[str, Any], message: str
) -> None:
    with pytest.raises(ValueError, match=rf"^ikservo/PumaReach-v0: {message}"):
        gym.make(FETCH_ID, **kwargs)
    with pytest.raises(ValueError, match=rf"^ikservo/PumaReach-v0: {message}"):
        gym.make_vec(FETCH_ID, num_envs=2, **kwargs)


@pytest.mark.parametrize("model", [m for m in ARMS if m != "puma560"])
def test_the_arms_goals_are_reachable_and_so_is_the_straight_line_to_them(model: str) -> None:
    """The default region of each arm: as the PUMA's test in test_env.py."""
    env = PumaReachEnv(model=model, reset_noise_scale=0.05)
    core = env.core
    low, high = core.region
    probe = np.random.default_rng(0).uniform(low, high, (200, 3))
    assert core.goals.reachable(probe, core.q_home).mean() == 1.0
    for seed in range(30):
        env.reset(seed=seed)
        goal, q0 = core.goal[0], core.q[0]
        p0 = fk(core.chain, q0)[:3, 3]
        line = p0 + np.linspace(0.0, 1.0, 12)[:, None] * (goal - p0)
        assert core.goals.reachable(line, q0).all()


def test_each_arm_renders_itself() -> None:
    """The renderer loads the env's own arm (rendering.py draws what it is given)."""
    frames: dict[str, np.ndarray] = {}
    for model in ARMS:
        env = gym.make(FETCH_ID, model=model, render_mode="rgb_array", width=48, height=32)
        env.reset(seed=0)
        image = env.render()
        assert isinstance(image, np.ndarray)
        frames[model] = image
        env.close()
    images = list(frames.values())
    assert all(f.shape == (32, 48, 3) and f.std() > 5 for f in images)
    assert not any(np.array_equal(a, b) for i, a in enumerate(images) for b in images[i + 1 :])
