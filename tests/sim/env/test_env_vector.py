"""The native vector env equals gymnasium's SyncVectorEnv of single envs, step for step."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import ikservo  # noqa: F401  (registers ikservo/PumaReach-v0)
from ikservo.sim.env import ENV_ID
from ikservo.sim.env.vector import PumaReachVectorEnv
from ikservo.sim.loop.closed_loop import ClosedLoop

KWARGS: dict[str, Any] = {
    "payload_kg": [0.0, 3.0], "sensor_noise": [1e-4, 1e-3], "reset_noise_scale": 0.05,
    "max_episode_steps": 4,
}  # fmt: skip


def _same(x: Any, y: Any, where: str = "") -> None:
    if isinstance(x, dict):
        assert x.keys() == y.keys(), (where, sorted(x), sorted(y))
        for k in x:
            _same(x[k], y[k], f"{where}.{k}")
    elif isinstance(x, tuple | list) or (isinstance(x, np.ndarray) and x.dtype == object):
        for i, (p, q) in enumerate(zip(x, y, strict=True)):
            _same(p, q, f"{where}[{i}]")
    else:
        assert np.asarray(x).dtype == np.asarray(y).dtype, where
        assert np.array_equal(x, y), where


@pytest.mark.parametrize(
    ("mode", "autoreset"),
    [
        ("ee_delta", AutoresetMode.NEXT_STEP),
        ("ee_delta", AutoresetMode.SAME_STEP),
        ("joint_delta", AutoresetMode.NEXT_STEP),
        ("torque", AutoresetMode.SAME_STEP),
    ],
)
def test_the_vector_env_matches_n_single_envs_step_for_step(
    mode: str, autoreset: AutoresetMode
) -> None:
    """Bit for bit through autoresets: observations, rewards, flags and the whole info."""
    n = 3
    kwargs = {**KWARGS, "action_mode": mode}
    native = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                          autoreset_mode=autoreset, **kwargs)  # fmt: skip
    sync = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": autoreset}, **kwargs)  # fmt: skip
    assert isinstance(native, PumaReachVectorEnv)
    assert native.metadata["autoreset_mode"] == autoreset
    assert native.single_observation_space == sync.single_observation_space
    _same(native.reset(seed=5), sync.reset(seed=5), "reset")
    native.action_space.seed(1)
    for k in range(11):  # episodes of 4 steps: three autoresets
        actions = native.action_space.sample() * 1.5  # some clipped
        _same(native.step(actions), sync.step(actions), f"step {k}")


def test_disabled_autoreset_takes_a_reset_mask() -> None:
    kwargs = {**KWARGS, "max_episode_steps": 2}
    native = PumaReachVectorEnv(3, autoreset_mode=AutoresetMode.DISABLED, **kwargs)
    disabled = {"autoreset_mode": AutoresetMode.DISABLED}
    sync = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="sync",
                        vector_kwargs=disabled, **kwargs)  # fmt: skip
    _same(native.reset(seed=0), sync.reset(seed=0))
    zero = np.zeros((3, 3), np.float32)
    for _ in range(2):
        _same(native.step(zero), sync.step(zero))
    with pytest.raises(ValueError, match=r"step: sub-envs \[0, 1, 2\] ended .*reset_mask"):
        native.step(zero)
    mask = np.array([True, False, True])
    _same(native.reset(options={"reset_mask": mask}), sync.reset(options={"reset_mask": mask}))


def test_a_partial_loop_reset_equals_a_fresh_loop() -> None:
    """ClosedLoop.reset(only=...): the rows reset, the others untouched (the autoreset's base)."""
    env = PumaReachVectorEnv(2)
    spec, home = env.core.spec, env.core.q_home
    batch, alone = ClosedLoop(spec, 2), ClosedLoop(spec, 1)
    batch.reset(home)
    sp = env.core.ff.setpoint_part(home[None], np.zeros((1, 6)), np.zeros((1, 6)))
    from ikservo.sim.loop._tick import Setpoints

    rows = Setpoints(np.tile(home, (2, 1)), np.full((2, 6), 0.1), np.tile(sp, (2, 1)))
    batch.step(rows, 30)
    kept = batch.datas[0].qpos.copy()
    batch.reset(home, [7], only=[1])
    assert np.array_equal(batch.datas[0].qpos, kept)
    alone.reset(home, [7])
    one = Setpoints(*(x[:1] for x in rows))
    assert np.array_equal(batch.step(rows, 25).q[1], alone.step(one, 25).q[0])


def test_compute_reward_and_render_of_the_vector_env() -> None:
    env = PumaReachVectorEnv(2, render_mode="rgb_array", width=32, height=24)
    obs, _ = env.reset(seed=0)
    rewards = env.compute_reward(obs["achieved_goal"], obs["desired_goal"], {})
    assert rewards.shape == (2,) and np.all(rewards == -1.0)
    frames = env.render()
    assert frames is not None and [f.shape for f in frames] == [(24, 32, 3)] * 2
    env.close()


def test_bad_vector_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="num_envs: got 0; allowed: an integer >= 1"):
        PumaReachVectorEnv(0)
    with pytest.raises(ValueError, match="render_mode: a vector env renders"):
        PumaReachVectorEnv(2, render_mode="human")
    with pytest.raises(ValueError, match=r"^ikservo/PumaReach-v0: reward_type"):
        gym.make_vec(ENV_ID, num_envs=2, reward_type="x")
