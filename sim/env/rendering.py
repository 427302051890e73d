"""Pictures of the reach env: the arm and its goal, offscreen (EGL) or in a window.

Rendering reads the simulations' joint positions into a model of its own (the arm with a target
marker at the goal), so it never touches the physics: a rendered episode gives the same bits as
an unrendered one. ``rgb_array`` gives (height, width, 3) uint8, ``depth_array`` (height, width)
float32 distances from the camera [m], both from ``mujoco.Renderer`` (headless with
``MUJOCO_GL=egl``); ``human`` opens gymnasium's MuJoCo window, where a display exists.
"""

from __future__ import annotations

import os
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.models.errors import ConfigError
from ikservo.models.loader import PAYLOAD_PLACEHOLDER_KG, load
from ikservo.sim.env import ENV_ID
from ikservo.sim.env.config import ReachConfig
from ikservo.sim.env.core import MODEL

Array = npt.NDArray[np.float64]
CAMERA = {"lookat": (0.35, -0.15, 0.55), "distance": 2.0, "azimuth": -120.0, "elevation": -15.0}


def check_display(render_mode: str | None) -> None:
    """Refuse ``human`` rendering where there is no display.

    Raises:
        ConfigError: naming render_mode and the headless modes.
    """
    if render_mode == "human" and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise ConfigError(
            f"{ENV_ID}: render_mode: 'human' needs a display (DISPLAY is not set); "
            "headless, use 'rgb_array' or 'depth_array' (MUJOCO_GL=egl)"
        )


class SceneRenderer:
    """Renders a configuration of the arm with a goal marker.

    Args:
        model_name: the arm's model.
        payload_kg: the payload shown at the tool (0: none).
        width: image width [px].
        height: image height [px].
    """

    @classmethod
    def of(cls, config: ReachConfig) -> SceneRenderer:
        """The renderer of an env: its image size, the payload sphere where it has one."""
        payload = PAYLOAD_PLACEHOLDER_KG if config.has_payload else 0.0
        return cls(MODEL, payload, config.width, config.height)

    def __init__(self, model_name: str, payload_kg: float, width: int, height: int) -> None:
        """Load the rendering model (the arm and one target marker)."""
        self.model = load(model_name, targets=1, payload_kg=payload_kg).model
        self.data = mujoco.MjData(self.model)
        self.chain = Chain.from_model(self.model)
        target = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "target0")
        self.mocap = int(self.model.body_mocapid[target])
        self.width, self.height = width, height
        self.camera = mujoco.MjvCamera()
        self.camera.lookat[:] = CAMERA["lookat"]
        self.camera.distance = CAMERA["distance"]
        self.camera.azimuth = CAMERA["azimuth"]
        self.camera.elevation = CAMERA["elevation"]
        self._offscreen: mujoco.Renderer | None = None
        self._window: Any = None

    def render(self, mode: str, q: Array, goal: Array) -> npt.NDArray[Any] | None:
        """Draw the arm at q (n,) [rad] with the goal (3,) [m] in ``mode``.

        Returns:
            The image for ``rgb_array``/``depth_array``; None for ``human``.
        """
        self.data.qpos[self.chain.qpos_adr] = q
        self.data.mocap_pos[self.mocap] = goal
        mujoco.mj_forward(self.model, self.data)
        if mode == "human":
            if self._window is None:
                from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

                cam = {k: np.array(v) if k == "lookat" else v for k, v in CAMERA.items()}
                self._window = MujocoRenderer(self.model, self.data, cam, self.width, self.height)
            self._window.render("human")
            return None
        if self._offscreen is None:
            self._offscreen = mujoco.Renderer(self.model, self.height, self.width)
        r = self._offscreen
        if mode == "depth_array":
            r.enable_depth_rendering()
        else:
            r.disable_depth_rendering()
        r.update_scene(self.data, self.camera)
        image: npt.NDArray[Any] = r.render()
        return image

    def close(self) -> None:
        """Free the GL contexts."""
        if self._offscreen is not None:
            self._offscreen.close()
            self._offscreen = None
        if self._window is not None:
            self._window.close()
            self._window = None
