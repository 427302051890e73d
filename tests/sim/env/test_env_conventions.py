"""gymnasium-robotics' GoalEnv conventions, on every registered id and every supported arm.

check_env (render check skipped: test_env_render.py covers rendering), SB3's goal-env checks done
by hand (the rl extra is not needed), compute_reward / compute_terminated / compute_truncated equal
to the step's bit for bit, ``is_success`` a float everywhere, and ``achieved_goal`` under sensor
noise as ``achieved_goal=`` says.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ikservo  # noqa: F401  (registers the ids)
from ikservo.sim.env import ENV_ID, FETCH_DISTANCE_THRESHOLD, FETCH_ID, POSE_ID, REGISTERED
from ikservo.sim.env.arms import ARMS
from ikservo.sim.env.reach import PumaReachEnv
from tests.sim.env.test_env import _rollout, _same

NOISE: dict[str, Any] = {"sensor_noise": [1e-3, 1e-2], "payload_kg": [0.0, 2.0]}
SET_UPS: list[tuple[str, dict[str, Any]]] = [(env_id, {}) for env_id in REGISTERED] + [
    (env_id, {"model": model})
    for env_id, kwargs in REGISTERED.items()
    for model, arm in ARMS.items()
    if model != "puma560" and kwargs.get("task", "position") in arm.tasks
]


@pytest.mark.parametrize(("env_id", "kwargs"), SET_UPS, ids=[f"{i}-{k}" for i, k in SET_UPS])
@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is")
@pytest.mark.filterwarnings("ignore:.*is out of date")
def test_check_env_passes_on_every_id_and_arm(env_id: str, kwargs: dict[str, Any]) -> None:
    env = gym.make(env_id, **kwargs, **NOISE)
    check_env(env.unwrapped, skip_render_check=True)
    _sb3_goal_env_checks(env.unwrapped)


def _sb3_goal_env_checks(env: Any) -> None:
    """What stable-baselines3's check_env asks of a goal env (its _check_goal_env_* helpers)."""
    space = env.observation_space
    assert isinstance(space, gym.spaces.Dict)
    assert {"observation", "achieved_goal", "desired_goal"} <= set(space.spaces)
    assert space["achieved_goal"].shape == space["desired_goal"].shape
    obs, info = env.reset(seed=0)
    obs, reward, *_, info = env.step(env.action_space.sample())
    batch = [np.stack([obs[k], obs[k]]) for k in ("achieved_goal", "desired_goal")]
    rewards = env.compute_reward(*batch, np.array([info, info]))
    assert rewards.shape == (2,) and rewards[0] == rewards[1] == reward


def _episode(env: gym.Env[Any, Any], seed: int, steps: int) -> list[tuple[Any, ...]]:
    """(obs, reward, terminated, truncated, info) of random actions, until the episode ends."""
    env.action_space.seed(seed)
    env.reset(seed=seed)
    out = []
    for _ in range(steps):
        step = env.step(env.action_space.sample())
        out.append(step)
        if step[2] or step[3]:
            break
    return out


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        (ENV_ID, {"reward_type": "sparse", "distance_threshold": 0.2}),  # both rewards occur
        (FETCH_ID, {"reward_type": "dense", "reward_control_weight": 0.1, **NOISE}),
        (POSE_ID, {"reward_type": "sparse", "distance_threshold": 0.2, "angle_threshold": 0.3}),
        (POSE_ID, {"reward_type": "dense", "achieved_goal": "measured", **NOISE}),
        (ENV_ID, {"action_mode": "torque", "gravity_compensation": False, "max_joint_speed": 0.5}),
    ],
)
@pytest.mark.filterwarnings("ignore:.*is out of date")
def test_compute_reward_terminated_truncated_equal_the_steps_bit_for_bit(
    env_id: str, kwargs: dict[str, Any]
) -> None:
    """Per step and on the whole batch of an episode's transitions, as HER relabels them."""
    env = gym.make(env_id, max_episode_steps=40, **kwargs)
    episodes = [_episode(env, seed, 40) for seed in range(3)]
    steps = [s for e in episodes for s in e]
    at_limit = [k == 39 for e in episodes for k in range(len(e))]  # TimeLimit truncates there
    u = env.unwrapped
    ag = np.array([s[0]["achieved_goal"] for s in steps])
    dg = np.array([s[0]["desired_goal"] for s in steps])
    infos = np.array([s[4] for s in steps], dtype=object)
    rewards = np.array([s[1] for s in steps])
    terminated = np.array([s[2] for s in steps])
    np.testing.assert_array_equal(u.compute_reward(ag, dg, infos), rewards)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(u.compute_terminated(ag, dg, infos), terminated)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(u.compute_truncated(ag, dg, infos), np.zeros(len(steps), bool))  # type: ignore[attr-defined]
    assert [s[3] for s in steps] == at_limit
    for (_, reward, term, _, info), a, d in zip(steps, ag, dg, strict=True):
        assert float(u.compute_reward(a, d, info)) == reward  # type: ignore[attr-defined]
        assert bool(u.compute_terminated(a, d, info)) == term  # type: ignore[attr-defined]
        assert not u.compute_truncated(a, d, info)  # type: ignore[attr-defined]
    if kwargs.get("reward_type") == "sparse":
        assert {-1.0, 0.0} <= set(rewards)
    if kwargs.get("action_mode") == "torque":
        assert terminated[-1]  # the simulation diverged: terminated, as compute_terminated says


def test_compute_terminated_needs_the_info_that_says_it() -> None:
    env = PumaReachEnv()
    goal = np.zeros(3)
    with pytest.raises(ValueError, match=r"info: got None; allowed: the step's info"):
        env.compute_terminated(goal, goal, None)
    with pytest.raises(ValueError, match=r"info: got no 'diverged' in \[\]"):
        env.compute_terminated(goal, goal, {})
    with pytest.raises(ValueError, match=r"desired_goal: got ndarray of shape \(7,\)"):
        env.compute_truncated(goal, np.zeros(7), None)


@pytest.mark.filterwarnings("ignore:.*is out of date")
def test_is_success_is_a_float_in_the_single_the_vector_and_the_sync_vector_env() -> None:
    env = gym.make(FETCH_ID)
    _, info = env.reset(seed=0)
    steps = [env.step(env.action_space.sample())[4] for _ in range(3)]
    assert all(type(i["is_success"]) is float and i["is_success"] in (0.0, 1.0)
               for i in [info, *steps])  # fmt: skip
    for mode in ("vector_entry_point", "sync"):
        vec = gym.make_vec(FETCH_ID, num_envs=2, vectorization_mode=mode)
        _, info = vec.reset(seed=0)
        *_, info = vec.step(vec.action_space.sample())
        assert info["is_success"].dtype == np.float64, mode


def test_the_registered_thresholds_are_their_ids() -> None:
    assert gym.make(ENV_ID).unwrapped.config.distance_threshold == 0.01  # type: ignore[attr-defined]
    for env_id in (FETCH_ID, POSE_ID):
        config = gym.make(env_id).unwrapped.config  # type: ignore[attr-defined]
        assert config.distance_threshold == FETCH_DISTANCE_THRESHOLD
    assert gym.make(POSE_ID).unwrapped.config.task == "pose"  # type: ignore[attr-defined]
    assert gym.make(FETCH_ID, distance_threshold=0.02).unwrapped.config.distance_threshold == 0.02  # type: ignore[attr-defined]


@pytest.mark.parametrize("task", ["position", "pose"])
def test_achieved_goal_is_the_true_tool_pose_or_the_measured_one_as_asked(task: str) -> None:
    """``true``: noise-free, off the noisy observation; ``measured``: the observation's own."""
    true, measured = (
        PumaReachEnv(task=task, achieved_goal=a, **NOISE) for a in ("true", "measured")
    )
    for env in (true, measured):
        env.reset(seed=4)
        obs, *_, info = env.step(np.full(env.action_space.shape, 0.3, np.float32))
        layout = env.observation_layout
        seen = obs["observation"][layout["tool_position"]]
        if task == "pose":
            seen = np.concatenate([seen, obs["observation"][layout["tool_orientation"]]])
        actual = (
            env.core.ee[0] if task == "position" else np.r_[env.core.ee[0], env.core.ee_quat[0]]
        )
        if env is true:
            np.testing.assert_array_equal(obs["achieved_goal"], actual)
            assert 1e-5 < np.abs(seen - actual).max() < 1e-2  # the readings are noisy
        else:
            np.testing.assert_array_equal(obs["achieved_goal"], seen)
        gap = np.linalg.norm(obs["achieved_goal"][:3] - obs["desired_goal"][:3])
        assert info["distance"] == gap  # distance and success are of the achieved goal


def test_without_sensor_noise_measured_and_true_are_the_same_bits() -> None:
    true, measured = (gym.make(POSE_ID, achieved_goal=a) for a in ("true", "measured"))
    assert _same(_rollout(true, 2, 60), _rollout(measured, 2, 60))
