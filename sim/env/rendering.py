"""Pictures of the reach env: the arm and its goal, offscreen (EGL) or in a window.

Rendering reads the simulations' joint positions into a model of its own (the arm with a target
marker at the goal), so it never touches the physics: a rendered episode gives the same bits as
an unrendered one. ``rgb_array`` gives (height, width, 3) uint8, ``depth_array`` (height, width)
float32 distances from the camera [m], both from ``mujoco.Renderer`` (headless with
``MUJOCO_GL=egl``); ``human`` opens gymnasium's MuJoCo window (glfw), where a display exists
(a desktop, or a virtual one: ``xvfb-run -a python ...``).

The window's GLX context and the offscreen renderers' EGL contexts share the thread: glfw cannot
make its context current while an EGL context is (X's ``BadAccess`` on ``GLXMakeCurrent``, and
Xlib ends the process). So a window frame first releases the thread's EGL context, makes its own
current, draws, and leaves no context current; the offscreen renderers make theirs current at
every frame (``mujoco.Renderer`` does). The last window of the process to close terminates glfw;
closing one window leaves the others open (gymnasium's ``WindowViewer.close`` would terminate
glfw under every window of the process).
"""

from __future__ import annotations

import os
import sys
from typing import Any, ClassVar

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.models.loader import load
from ikservo.sim.env.naming import InputError

Array = npt.NDArray[np.float64]
CAMERA = {"lookat": (0.35, -0.15, 0.55), "distance": 2.0, "azimuth": -120.0, "elevation": -15.0}


def check_display(render_mode: str | None) -> None:
    """Refuse ``human`` rendering where there is no display.

    Raises:
        InputError: naming render_mode and the headless modes (the env adds its id).
    """
    if render_mode == "human" and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise InputError(
            "render_mode: 'human' needs a display (DISPLAY is not set); "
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
        self._window: Any = None  # gymnasium's WindowViewer

    windows: ClassVar[int] = 0  # windows open in this process

    def render(self, mode: str, q: Array, goal: Array) -> npt.NDArray[Any] | None:
        """Draw the arm at q (n,) [rad] with the goal (3,) [m] in ``mode``.

        Returns:
            The image for ``rgb_array``/``depth_array``; None for ``human``.
        """
        self.data.qpos[self.chain.qpos_adr] = q
        self.data.mocap_pos[self.mocap] = goal
        mujoco.mj_forward(self.model, self.data)
        if mode == "human":
            self._draw_window()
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

    def _draw_window(self) -> None:
        """One frame in the window (opened at the first), with no GL context left current."""
        import glfw

        release_egl()
        if self._window is None:
            from gymnasium.envs.mujoco.mujoco_rendering import WindowViewer

            self._window = WindowViewer(self.model, self.data, self.width, self.height)
            SceneRenderer.windows += 1
            cam = self._window.cam
            cam.lookat[:] = CAMERA["lookat"]
            cam.distance, cam.azimuth, cam.elevation = (
                CAMERA["distance"], CAMERA["azimuth"], CAMERA["elevation"],
            )  # fmt: skip
        self._window.make_context_current()
        self._window.render()
        glfw.make_context_current(None)  # type: ignore[arg-type]  # None: no context

    def close(self) -> None:
        """Free the GL contexts and close the window (glfw terminated after the last one)."""
        if self._offscreen is not None:
            self._offscreen.close()
            self._offscreen = None
        if self._window is not None:
            import glfw

            self._window.free()
            self._window = None
            SceneRenderer.windows -= 1
            if SceneRenderer.windows == 0:
                glfw.terminate()


def release_egl() -> None:
    """Leave no EGL context current on this thread (MuJoCo's offscreen renderers under egl)."""
    egl = sys.modules.get("mujoco.egl")  # imported by mujoco.Renderer under MUJOCO_GL=egl only
    if egl is None or egl.EGL_DISPLAY is None:
        return
    api = egl.EGL
    if api.eglGetCurrentContext():
        api.eglMakeCurrent(egl.EGL_DISPLAY, api.EGL_NO_SURFACE, api.EGL_NO_SURFACE,
                           api.EGL_NO_CONTEXT)  # fmt: skip
