"""The reach env: registration, check_env, determinism, rewards, goals, clipping, the policies."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ikservo  # noqa: F401  (registers ikservo/PumaReach-v0)
from ikservo.ik.kinematics import fk
from ikservo.sim.env import ENV_ID, MAX_EPISODE_STEPS, REGISTERED
from ikservo.sim.env.reach import PumaReachEnv
from tests import REPO

VERSION_NOTICE = "ikservo/PumaReach-v0 is out of date. You should consider upgrading to version"
RANDOMISED: dict[str, Any] = {
    "payload_kg": [0.0, 3.0],
    "sensor_noise": [1e-4, 1e-3],
    "reset_noise_scale": 0.05,
}


def _example(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, REPO / "examples" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rollout(env: gym.Env[Any, Any], seed: int, steps: int) -> list[Any]:
    """Observations, rewards and infos of random actions over ``steps`` (with resets)."""
    env.action_space.seed(seed)
    out: list[Any] = [env.reset(seed=seed)]
    for _ in range(steps):
        step = env.step(env.action_space.sample())
        out.append(step)
        if step[2] or step[3]:
            out.append(env.reset())
    return out


def test_registered_on_import_and_through_the_module_prefix_with_no_import() -> None:
    code = (
        "import sys, gymnasium as gym\n"
        "env = gym.make('ikservo:ikservo/PumaReach-v0')\n"
        "vec = gym.make_vec('ikservo:ikservo/PumaReach-v0', num_envs=2)\n"
        "print(env.spec.max_episode_steps, type(env.unwrapped).__name__, type(vec).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == [str(MAX_EPISODE_STEPS), "PumaReachEnv", "PumaReachVectorEnv"]
    env = gym.make(ENV_ID)  # `import ikservo` registered it
    assert env.spec is not None and env.spec.max_episode_steps == MAX_EPISODE_STEPS


def test_import_ikservo_registers_and_installs_no_import_hook() -> None:
    """``import ikservo`` (or ``gym.register_envs(ikservo)``) registers the plain id, gymnasium's
    way; ``import gymnasium`` alone loads nothing of ikservo, and no finder of ours is added."""
    code = (
        "import sys, gymnasium as gym\n"
        "assert not any(m.startswith('ikservo') for m in sys.modules), 'loaded by gymnasium'\n"
        "assert 'ikservo/PumaReach-v0' not in gym.registry\n"
        "finders = list(sys.meta_path)\n"
        "import ikservo\n"
        "gym.register_envs(ikservo)\n"
        "assert sys.meta_path == finders, 'an import hook was added'\n"
        "print(*(type(gym.make(i).unwrapped).__name__ for i in ikservo.sim.env.REGISTERED))\n"
    )
    out = subprocess.run(
        [sys.executable, "-X", "dev", "-c", code], capture_output=True, text=True, check=True,
        cwd="/",
    )  # fmt: skip
    assert out.stdout.split() == ["PumaReachEnv"] * len(REGISTERED)
    # gymnasium's own notice that a newer version of an id exists (v0 → v1) is the only one
    notices = [line for line in out.stderr.splitlines() if "Warning" in line]
    assert all(VERSION_NOTICE in line for line in notices), out.stderr


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"action_mode": "ee_delta", "orientation": True, "reward_type": "dense", **RANDOMISED},
        {"action_mode": "joint_delta", **RANDOMISED},
        {"action_mode": "torque", **RANDOMISED},
        {"action_mode": "joint_delta", "observer_bandwidth_hz": 20.0, **RANDOMISED},
    ],
)
@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is")
def test_check_env_passes_with_its_determinism_checks(kwargs: dict[str, Any]) -> None:
    env = gym.make(ENV_ID, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("mode", ["ee_delta", "joint_delta", "torque"])
def test_equal_seeds_and_actions_give_bit_identical_steps(mode: str) -> None:
    """Two envs, and one env reset to the same seed after an episode of other actions."""
    a, b = (gym.make(ENV_ID, action_mode=mode, max_episode_steps=12, **RANDOMISED) for _ in "ab")
    first = _rollout(a, 7, 30)
    assert _same(first, _rollout(b, 7, 30))
    _rollout(a, 99, 20)  # other goals, payloads, integrals, noise
    assert _same(first, _rollout(a, 7, 30))  # reset(seed) reset every piece of state
    assert not _same(first, _rollout(b, 8, 30))


def _same(x: Any, y: Any) -> bool:
    if isinstance(x, dict):
        return x.keys() == y.keys() and all(_same(x[k], y[k]) for k in x)
    if isinstance(x, list | tuple):
        return len(x) == len(y) and all(_same(p, q) for p, q in zip(x, y, strict=True))
    if isinstance(x, np.ndarray):
        return x.dtype == y.dtype and np.array_equal(x, y)
    return type(x) is type(y) and bool(x == y)


@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_compute_reward_on_batches_equals_per_sample_calls(reward_type: str) -> None:
    env = PumaReachEnv(reward_type=reward_type, reward_control_weight=0.1)
    rng = np.random.default_rng(0)
    achieved = rng.uniform(0.4, 0.8, (64, 3))
    desired = achieved + rng.normal(0.0, 0.01, (64, 3))  # near: both sparse values occur
    infos = np.array([{"control_cost": float(c)} for c in rng.uniform(0, 3, 64)])
    batch = env.compute_reward(achieved, desired, infos)
    single = [env.compute_reward(achieved[i], desired[i], infos[i]) for i in range(64)]
    assert batch.shape == (64,)
    np.testing.assert_array_equal(batch, np.array(single))
    if reward_type == "sparse":
        costs = np.array([i["control_cost"] for i in infos])
        assert {-1.0, 0.0} <= set((batch + 0.1 * costs).round(12))


def test_the_step_reward_is_compute_reward_of_its_goals_and_info() -> None:
    env = gym.make(ENV_ID, reward_type="dense", reward_control_weight=0.05)
    env.reset(seed=3)
    obs, reward, *_, info = env.step(np.array([0.5, -2.0, 0.1], np.float32))  # clipped
    assert info["action_clipped"] and info["control_cost"] == pytest.approx(0.25 + 1 + 0.01)
    again = env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)  # type: ignore[attr-defined]
    assert reward == float(again)


def test_goals_are_reachable_and_so_is_the_straight_line_to_them() -> None:
    env = PumaReachEnv(reset_noise_scale=0.05)
    core = env.core
    goals, starts = [], []
    for seed in range(60):
        env.reset(seed=seed)
        goals.append(core.goal[0].copy())
        starts.append(core.q[0].copy())
    low, high = (np.array(x) for x in env.config.region)
    assert np.all((np.array(goals) >= low) & (np.array(goals) <= high))
    for goal, q0 in zip(goals, starts, strict=True):
        p0 = fk(core.chain, q0)[:3, 3]
        line = p0 + np.linspace(0.0, 1.0, 12)[:, None] * (goal - p0)
        assert core.goals.reachable(line, q0).all()


def test_a_box_outside_the_workspace_is_refused() -> None:
    with pytest.raises(ValueError, match=r"goal_region: only 0% .* reachable"):
        PumaReachEnv(goal_region=[[2.0, 2.0, 2.0], [2.5, 2.5, 2.5]])


def test_poses_the_ik_cannot_reach_are_held_and_counted_never_nan() -> None:
    """A goal region at the edge of reach: pushing on outward, the IK fails and holds."""
    region = [[0.7, -0.3, 0.4], [0.95, 0.0, 0.7]]  # reach ends at x ≈ 0.91 m
    env = gym.make(ENV_ID, goal_region=region, max_episode_steps=80)
    env.reset(seed=0)
    for _ in range(60):
        obs, _, terminated, _, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
        assert np.all(np.isfinite(obs["observation"])) and not terminated
    assert info["ik_failures"] > 0 and info["ik_failed"]
    layout = env.unwrapped.observation_layout  # type: ignore[attr-defined]
    setpoint = obs["observation"][layout["setpoint"]]
    obs2, *_, info2 = env.step(np.array([1.0, 0.0, 0.0], np.float32))
    np.testing.assert_array_equal(obs2["observation"][layout["setpoint"]], setpoint)  # held
    assert info2["ik_failures"] == info["ik_failures"] + 1


def test_a_diverged_simulation_terminates_its_episode_with_finite_observations() -> None:
    env = gym.make(ENV_ID, action_mode="torque", gravity_compensation=False, max_joint_speed=0.5)
    env.reset(seed=0)
    for _ in range(50):
        obs, _, terminated, _, info = env.step(np.ones(6, np.float32))
        assert all(np.all(np.isfinite(v)) for v in obs.values())
        if terminated:
            break
    assert terminated and info["diverged"]


def test_payload_and_noise_are_drawn_per_episode_and_reported() -> None:
    env = gym.make(ENV_ID, payload_kg=[0.5, 3.0], sensor_noise=[1e-3, 1e-2])
    masses = {env.reset(seed=s)[1]["payload_kg"] for s in range(5)}
    assert len(masses) == 5 and all(0.5 <= m <= 3.0 for m in masses)
    obs, _ = env.reset(seed=1)
    layout = env.unwrapped.observation_layout  # type: ignore[attr-defined]
    q_true = env.unwrapped.core.q[0]  # type: ignore[attr-defined]
    noise = obs["observation"][layout["q"]] - q_true
    assert 0 < np.abs(noise).max() < 5e-3  # the sensors, not the truth


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"action_mode": "jnt"},
            r"action_mode: 'jnt' is not allowed.*: ee_delta, joint_delta, torque",
        ),
        ({"reward_type": "shaped"}, r"reward_type: .*allowed: sparse, dense"),
        ({"distance_threshold": -0.01}, r"distance_threshold: must be a finite number > 0 \[m\]"),
        ({"control_dt": 0.0405}, r"control_dt: 0.0405 s is not a whole number of servo ticks"),
        (
            {"action_mod": "torque"},
            r"action_mod: unknown keyword argument \(did you mean 'action_mode'",
        ),
        ({"payload_kg": [2.0, 1.0]}, r"payload_kg: must be \[low, high\] with low <= high"),
        ({"sensor_noise": [0.1]}, r"sensor_noise: must be a list of 2 numbers"),
        ({"goal_region": [[0.5, 0, 0.5], [0.4, 0.1, 0.6]]}, r"goal_region: must be .* low < high"),
        ({"orientation": True, "action_mode": "torque"}, r"orientation: only for action_mode"),
        ({"render_mode": "rgb"}, r"render_mode: 'rgb' is not allowed; allowed: None, human"),
        ({"width": 4}, r"width: must be an integer >= 16"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode='rgb' that is not in the possible")
def test_bad_keyword_arguments_name_the_argument_and_what_is_allowed(
    kwargs: dict[str, Any], message: str
) -> None:
    with pytest.raises(ValueError, match=rf"^ikservo/PumaReach-v0: {message}"):
        gym.make(ENV_ID, **kwargs)


def test_the_scripted_policy_reaches_99_percent_of_100_seeded_goals() -> None:
    rate = _example("reach_scripted").success_rate(100, seed=0)
    assert rate >= 0.99


def test_the_random_policy_reaches_few() -> None:
    env = gym.make(ENV_ID)
    reached = [_rollout(env, s, MAX_EPISODE_STEPS)[-2][4]["is_success"] for s in range(5)]
    assert sum(reached) <= 1


def test_the_observer_takes_up_the_unknown_payload_the_integral_would() -> None:
    """Holding still with 3 kg the controller does not know: after 1 s the joints sit on their
    setpoints with the observer, 1e5 times closer than with the PID's integral alone."""
    error = {}
    for hz in (0.0, 20.0):
        env = gym.make(ENV_ID, action_mode="joint_delta", payload_kg=[3.0, 3.0],
                       observer_bandwidth_hz=hz)  # fmt: skip
        env.reset(seed=0)
        for _ in range(25):
            env.step(np.zeros(env.action_space.shape, np.float32))
        core = env.unwrapped.core  # type: ignore[attr-defined]
        chain = core.chain
        error[hz] = float(np.abs(core.loop.datas[0].qpos[chain.qpos_adr] - core.q_sp[0]).max())
    assert error[20.0] < 1e-5 * error[0.0]
