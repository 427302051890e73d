"""``ikservo/PumaReach-v0`` and kin: reach a goal through online IK and the PID servo.

A goal-conditioned env (gymnasium-robotics' convention: a Dict observation with
``observation``, ``achieved_goal`` and ``desired_goal``, and vectorized
:meth:`PumaReachEnv.compute_reward`, ``compute_terminated`` and ``compute_truncated`` for
hindsight relabelling). The registered ids (:data:`ikservo.sim.env.REGISTERED`) are this class
with their keyword arguments: ``PumaReach-v0`` (1 cm), ``PumaReach-v1`` (FetchReach's 5 cm) and
``PumaPoseReach-v0`` (position and orientation goals); ``model=`` runs it on another arm
(:mod:`ikservo.sim.env.arms`). ``reset(options={"goal": ..., "q": ...})`` fixes an episode's goal
and start (:mod:`ikservo.sim.env.options`). A step of ``control_dt`` runs the
same closed loop as a scenario run (:mod:`ikservo.sim.env.core`); the keyword arguments are those of
:class:`ikservo.sim.env.config.ReachConfig`; the info keys are listed in
:mod:`ikservo.sim.env.task`.

    >>> import gymnasium
    >>> env = gymnasium.make("ikservo:ikservo/PumaReach-v0", reward_type="dense")
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

An episode ends (``terminated``) only when its simulation diverges; the registration's
``max_episode_steps`` truncates it. The spaces: the action is a Box [−1, 1] of 3 (``ee_delta``),
6 (``ee_delta`` with ``orientation``, or the pose task) or n (``joint_delta``, ``torque``)
numbers, float32; the observation's parts are float64 (see :mod:`ikservo.sim.env.observation`),
the goals (3,) or, for poses, (7,).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from ikservo.models.errors import ConfigError
from ikservo.models.loader import PAYLOAD_PLACEHOLDER_KG
from ikservo.sim.env import inputs
from ikservo.sim.env import options as reset_options
from ikservo.sim.env.config import RENDER_MODES, ReachConfig, check_render_mode, read_config
from ikservo.sim.env.core import Outcome, ReachCore
from ikservo.sim.env.observation import layout, observation_size, observe
from ikservo.sim.env.options import no_goal_from
from ikservo.sim.env.rendering import SceneRenderer, check_display
from ikservo.sim.env.task import (
    compute_reward,
    compute_terminated,
    compute_truncated,
    goal_reward,
    info_arrays,
    info_row,
)  # fmt: skip

Array = npt.NDArray[np.float64]
Obs = dict[str, Array]


def spaces_of(core: ReachCore) -> tuple[spaces.Box, spaces.Dict]:
    """The action and observation spaces of one simulation of ``core``."""
    action = spaces.Box(-1.0, 1.0, (core.action_size,), np.float32)
    point = spaces.Box(-np.inf, np.inf, (core.goal_size,), np.float64)
    size = observation_size(core.config, core.chain.n)
    observation = spaces.Dict(
        {
            "observation": spaces.Box(-np.inf, np.inf, (size,), np.float64),
            "achieved_goal": point,
            "desired_goal": point,
        }
    )
    return action, observation


class PumaReachEnv(gym.Env[dict[str, Any], Any]):
    """Reach goals with an arm (the PUMA 560 by default) on the closed loop (module docstring).

    Args:
        render_mode: None, ``"rgb_array"``, ``"depth_array"`` or ``"human"``.
        **kwargs: the keyword arguments of :class:`ikservo.sim.env.config.ReachConfig`.

    Raises:
        ConfigError: (a ValueError) a bad or unknown keyword argument, naming it and what it
            allows.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's class attribute)
        "render_modes": list(RENDER_MODES), "render_fps": 25,
    }  # fmt: skip

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        """Check the arguments and build the simulation."""
        check_render_mode(render_mode)
        check_display(render_mode)
        self.config = read_config(kwargs)
        self.core = ReachCore(self.config, 1)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.config.control_dt)}
        self.action_space, self.observation_space = spaces_of(self.core)
        self.observation_layout = layout(self.config, self.core.chain.n)  # name → slice
        self._renderer: SceneRenderer | None = None
        self._log: Any = None
        if self.config.record_dir:
            from ikservo.sim.env.episode import EpisodeLog

            self._log = EpisodeLog(Path(self.config.record_dir), self.core)

    def reset(
        self, *, seed: int | np.integer[Any] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Obs, dict[str, Any]]:
        """Start an episode: home pose (plus ``reset_noise_scale``), a new goal and payload.

        Every piece of state starts anew: MuJoCo's data, the servo's integrator and filter, the
        IK's warm start, the commanded pose, the payload, the noise generators.

        Args:
            seed: None (fresh entropy the first time, else the generator goes on) or an
                integer >= 0.
            options: None, or a dict with ``goal`` (this episode's goal, (3,) [m], or (7,) with
                a unit quaternion for poses) and ``q`` (its start configuration, (n,) [rad]);
                both checked against the arm (:mod:`ikservo.sim.env.options`).

        Raises:
            ConfigError: (a ValueError) a bad seed or an option, naming it; the env is as it was.
        """
        given = inputs.options(options, reset_options.KEYS)
        first = np.zeros(1, dtype=np.int64)
        fixed = reset_options.read(self.core, given, first)
        super().reset(seed=inputs.seed(seed))
        try:
            self.core.reset(first, [self.np_random], fixed.goals, fixed.starts)
        except ConfigError:  # only with a start given: no goal reachable from it
            raise no_goal_from(fixed.starts) from None
        obs = self._get_obs()
        info = info_row(info_arrays(self.core, None), 0)
        if self._log is not None:
            self._log.start(self._np_random_seed)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: npt.ArrayLike) -> tuple[Obs, float, bool, bool, dict[str, Any]]:
        """Run one control step (``control_dt``) of the closed loop.

        Args:
            action: ``action_space.shape`` real numbers, finite (outside [−1, 1]: clipped).

        Raises:
            ConfigError: (a ValueError) an action that is not that, naming its type, shape and
                dtype.
        """
        a = inputs.action(action, (self.core.action_size,))
        outcome = self.core.step(a[None])
        obs = self._get_obs()
        reward, info = self._get_rew(obs, outcome)
        terminated = bool(info["diverged"])
        if self._log is not None:
            self._log.step(reward, info)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    def _get_obs(self) -> Obs:
        obs, achieved, desired = observe(self.core, np.zeros(1, np.int64), [self.np_random])
        return {"observation": obs[0], "achieved_goal": achieved[0], "desired_goal": desired[0]}

    def _get_rew(self, obs: Obs, outcome: Outcome) -> tuple[float, dict[str, Any]]:
        info = info_row(info_arrays(self.core, outcome), 0)
        reward = goal_reward(
            self.config, obs["achieved_goal"], obs["desired_goal"], info["control_cost"]
        )
        return float(reward), info

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Array:
        """The reward for goals (G,) or batches (B, G) (hindsight relabelling); () or (B,).

        Args:
            achieved_goal: achieved goals, (G,) or (B, G): tool points [m] (G = 3), and for
                poses their quaternions (w, x, y, z) (G = 7).
            desired_goal: goals, the same shape.
            info: None, the step's info dict, or a sequence of B of them for a batch.

        Raises:
            ConfigError: (a ValueError) naming the argument, what it got and what is allowed.
        """
        return compute_reward(self.config, achieved_goal, desired_goal, info)

    def compute_terminated(
        self, achieved_goal: Any, desired_goal: Any, info: Any
    ) -> npt.NDArray[np.bool_]:  # fmt: skip
        """Whether the step terminated (its simulation diverged), () or (B,), as ``step`` says.

        Args:
            achieved_goal: as :meth:`compute_reward`'s.
            desired_goal: as :meth:`compute_reward`'s.
            info: the step's info dict (its ``diverged``), or a sequence of B of them.
        """
        return compute_terminated(self.config, achieved_goal, desired_goal, info)

    def compute_truncated(
        self, achieved_goal: Any, desired_goal: Any, info: Any
    ) -> npt.NDArray[np.bool_]:  # fmt: skip
        """False, () or (B,): the env never truncates itself (``max_episode_steps`` does).

        Args:
            achieved_goal: as :meth:`compute_reward`'s.
            desired_goal: as :meth:`compute_reward`'s.
            info: None, the step's info dict, or a sequence of B of them.
        """
        return compute_truncated(self.config, achieved_goal, desired_goal, info)

    def render(self) -> npt.NDArray[Any] | None:
        """The arm and its goal: an image (``rgb_array``, ``depth_array``) or a window frame."""
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode None; pass render_mode to make()")
            return None
        if self._renderer is None:
            self._renderer = renderer_of(self.config)
        return self._renderer.render(self.render_mode, self.core.q[0], self.core.goal[0, :3])

    def close(self) -> None:
        """Finish the last recording and free the renderer."""
        if self._log is not None:
            self._log.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def renderer_of(config: ReachConfig) -> SceneRenderer:
    """The renderer of an env's arm: its image size, the payload sphere where it has one."""
    payload = PAYLOAD_PLACEHOLDER_KG if config.has_payload else 0.0
    return SceneRenderer(config.model, payload, config.width, config.height)
