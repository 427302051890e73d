"""Rendering: offscreen (MUJOCO_GL=egl) arrays of the declared shape, and the ``human`` window.

The ``human`` tests open the window for real on a virtual display: an Xvfb server of their own
(Debian's ``xvfb``; ``.ci/run`` installs it), found on PATH, started with ``-displayfd`` on a free
display number (``-noreset``: no server reset, refusing connections, when the last window
closes) and stopped at the end. The window is glfw's, beside MuJoCo's EGL contexts of the
offscreen modes (CI exports MUJOCO_GL=egl): the two coexist in one process. The screen is read
back with Pillow's X11 grab, so a window that opens but draws nothing fails. Without Xvfb the
tests are skipped, saying so.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import warnings
from collections.abc import Iterator

import glfw
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from PIL import ImageGrab, features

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


SCREEN = (640, 480)  # the virtual display [px]


@pytest.fixture(scope="module")
def display() -> Iterator[str]:
    """A virtual X display of this module's own (DISPLAY set to it while the tests run)."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip(
            "human rendering needs a display: Xvfb not found (Debian: apt-get install xvfb)"
        )
    read, write = os.pipe()
    server = subprocess.Popen(
        [xvfb, "-displayfd", str(write), "-screen", "0", f"{SCREEN[0]}x{SCREEN[1]}x24",
         "-nolisten", "tcp", "-noreset"],
        pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()  # written once the server accepts clients
    if not number:
        server.kill()
        _, err = server.communicate(timeout=10)
        pytest.skip(f"Xvfb did not start: {err.decode(errors='replace').strip()[-200:]}")
    name = f":{number}"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DISPLAY", name)
        mp.delenv("WAYLAND_DISPLAY", raising=False)  # glfw on X11, the display above
        yield name
    server.terminate()
    server.wait(timeout=10)


def _screen(display: str) -> np.ndarray:
    """The virtual display's pixels, (height, width, 3) uint8."""
    if not features.check("xcb"):
        pytest.skip("Pillow without XCB: cannot read the screen back")
    return np.asarray(ImageGrab.grab(xdisplay=display))


def test_human_opens_a_window_draws_the_arm_and_closes(display: str) -> None:
    w, h = 160, 120
    assert _screen(display).max() == 0  # an empty screen before
    env = gym.make(ENV_ID, render_mode="human", width=w, height=h)
    plain = gym.make(ENV_ID)
    env.reset(seed=2)
    plain.reset(seed=2)
    for _ in range(3):
        action = np.array([0.4, 0.2, -0.3], np.float32)
        shown, unseen = env.step(action)[0], plain.step(action)[0]
        assert all(np.array_equal(shown[k], unseen[k]) for k in shown)  # physics untouched
    screen = _screen(display)
    rows, cols = np.nonzero(screen.max(axis=-1))
    assert np.ptp(rows) + 1 <= h and np.ptp(cols) + 1 <= w  # one window of the size asked for
    window = screen[rows.min() : rows.max() + 1, cols.min() : cols.max() + 1]
    assert window.size >= 0.9 * w * h * 3 and window.std() > 10  # a scene, not a blank frame
    env.close()
    plain.close()
    assert _screen(display).max() == 0  # the window is gone


@pytest.mark.parametrize("mode", ["rgb_array", "human"])
def test_check_env_with_its_render_check_passes(display: str, mode: str) -> None:
    """gymnasium's check_env, render check included: it makes the env in every declared mode
    while this one is open (an EGL context current, or a window, beside the new window)."""
    env = gym.make(ENV_ID, render_mode=mode, width=W, height=H)
    assert "human" in env.metadata["render_modes"]
    with warnings.catch_warnings():
        warnings.filterwarnings("error", category=glfw.GLFWError)  # a window closed twice
        check_env(env.unwrapped)
        env.close()
    assert _screen(display).max() == 0  # every window closed
