"""Rendering offscreen (MUJOCO_GL=egl): arrays of the declared shape, and no effect on physics."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest

import ikservo  # noqa: F401  (registers ikservo/PumaReach-v0)
from ikservo.sim.env import ENV_ID

W, H = 64, 48


@pytest.fixture(scope="module")
def frames() -> dict[str, np.ndarray]:
    """A frame per mode, after steps whose results match an env that does not render."""
    plain = gym.make(ENV_ID)
    out = {}
    for mode in ("rgb_array", "depth_array"):
        env = gym.make(ENV_ID, render_mode=mode, width=W, height=H)
        env.reset(seed=1)
        plain.reset(seed=1)
        for _ in range(3):
            action = np.array([0.5, -0.3, 0.2], np.float32)
            image = env.render()
            shown, unseen = env.step(action)[0], plain.step(action)[0]
            assert all(np.array_equal(shown[k], unseen[k]) for k in shown)  # physics untouched
        assert isinstance(image, np.ndarray)
        out[mode] = image
        env.close()
    return out


def test_rgb_array_is_height_width_3_uint8_and_shows_the_arm(frames: dict[str, np.ndarray]) -> None:
    rgb = frames["rgb_array"]
    assert rgb.shape == (H, W, 3) and rgb.dtype == np.uint8
    assert rgb.std() > 10  # a scene, not a blank frame


def test_depth_array_is_height_width_float32_distances(frames: dict[str, np.ndarray]) -> None:
    depth = frames["depth_array"]
    assert depth.shape == (H, W) and depth.dtype == np.float32
    assert 0.5 < float(depth.min()) < float(depth.max()) < 100.0  # [m] from the camera


def test_human_needs_a_display(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="render_mode: 'human' needs a display"):
        gym.make(ENV_ID, render_mode="human")


@pytest.mark.skipif(not os.environ.get("DISPLAY"), reason="needs a display (DISPLAY)")
def test_human_opens_a_window() -> None:
    env = gym.make(ENV_ID, render_mode="human", width=W, height=H)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()
