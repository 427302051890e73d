"""The native vector env: N reach tasks on one batch of N simulations (one loop, not N processes).

``gymnasium.make_vec("ikservo/PumaReach-v0", num_envs=N)`` returns a :class:`PumaReachVectorEnv`
(the registration's ``vector_entry_point``). Sub-env i behaves exactly as a single env seeded
with ``seed + i``: its own generator, the same per-simulation code (:mod:`ikservo.sim.env.core`),
and a compiled loop that gives each simulation the same bits alone or in a batch; a test checks the
whole step output against gymnasium's ``SyncVectorEnv`` of N single envs.

Autoreset follows gymnasium 1.x (``metadata["autoreset_mode"]``): ``NEXT_STEP`` (the default:
the step after an episode ends resets that sub-env and returns its first observation, reward 0,
its action ignored), ``SAME_STEP`` (reset at once; the last observation and info in
``info["final_obs"]``, ``info["final_info"]``) or ``DISABLED`` (call
``reset(options={"reset_mask": mask})``). Episodes are truncated at ``max_episode_steps``.

``reset(options=...)`` takes gymnasium's form, one dict for every sub-env it resets: ``goal``
and ``q`` as a single env takes them (each reset sub-env gets that goal, that start), or one row
per sub-env, (N, G) and (N, n) (:mod:`ikservo.sim.env.options`); ``reset_mask`` as above. A
sub-env reset by autoreset draws its goal and start as usual.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ikservo.models.errors import ConfigError
from ikservo.sim.env import ENV_ID, inputs
from ikservo.sim.env import options as reset_options
from ikservo.sim.env.config import RENDER_MODES, check_render_mode, read_config
from ikservo.sim.env.core import ReachCore
from ikservo.sim.env.observation import observation_size, observe
from ikservo.sim.env.options import Given, no_goal_from
from ikservo.sim.env.reach import renderer_of, spaces_of
from ikservo.sim.env.rendering import SceneRenderer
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


class PumaReachVectorEnv(VectorEnv[dict[str, Any], Any, npt.NDArray[Any]]):
    """N reach tasks in one batch (see the module docstring).

    Args:
        num_envs: N.
        max_episode_steps: steps after which an episode is truncated (None: never).
        render_mode: as the single env; ``render()`` returns a tuple of N images.
        autoreset_mode: a ``gymnasium.vector.AutoresetMode`` (or its value).
        **kwargs: the single env's keyword arguments (:class:`ikservo.sim.env.config.ReachConfig`).
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's class attribute)
        "render_modes": list(RENDER_MODES[1:]), "render_fps": 25,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }  # fmt: skip

    def __init__(
        self, num_envs: int, max_episode_steps: int | None = None, render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs: Any,
    ) -> None:  # fmt: skip
        """Check the arguments and build the N simulations."""
        check_render_mode(render_mode)
        if render_mode == "human":
            raise ValueError(
                f"{ENV_ID}: render_mode: a vector env renders 'rgb_array' or 'depth_array' "
                "(one image per sub-env), not 'human'"
            )
        inputs.count("num_envs", num_envs)
        if max_episode_steps is not None:
            inputs.count("max_episode_steps", max_episode_steps)
        self.config = read_config(kwargs)
        self.core = ReachCore(self.config, num_envs)
        self.num_envs, self.render_mode = num_envs, render_mode
        self.max_episode_steps = max_episode_steps
        self.autoreset_mode = inputs.autoreset_mode(autoreset_mode)
        fps = round(1.0 / self.config.control_dt)
        self.metadata = {**self.metadata, "render_fps": fps, "autoreset_mode": self.autoreset_mode}
        self.single_action_space, self.single_observation_space = spaces_of(self.core)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._done = np.zeros(num_envs, dtype=bool)  # episodes that ended at the last step
        d, g = observation_size(self.config, self.core.chain.n), self.core.goal_size
        self._obs = {"observation": np.zeros((num_envs, d)),
                     "achieved_goal": np.zeros((num_envs, g)),
                     "desired_goal": np.zeros((num_envs, g))}  # fmt: skip
        self._renderer: SceneRenderer | None = None

    def reset(
        self,
        *,
        seed: int | np.integer[Any] | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Obs, dict[str, Any]]:
        """Reset every sub-env, or those of ``options["reset_mask"]`` (bool (N,)).

        Args:
            seed: None (fresh entropy where a sub-env has no generator yet), an int (sub-env i
                gets ``seed + i``) or one seed (or None) per sub-env.
            options: None, or a dict with ``reset_mask`` (bool (N,)) to reset only some
                sub-envs, ``goal`` ((G,) for each reset sub-env, or (N, G)) and ``q`` ((n,) or
                (N, n)) (module docstring).

        Raises:
            ConfigError: (a ValueError) a bad seed, option or mask, naming it; nothing changes.
        """
        n = self.num_envs
        seeds = inputs.seeds(seed, n)
        given = inputs.options(options, ("reset_mask", *reset_options.KEYS))
        mask = inputs.reset_mask(given["reset_mask"], n) if "reset_mask" in given else mask_all(n)
        rows = np.flatnonzero(mask)
        fixed = reset_options.read(self.core, given, rows, vector=True)
        for i in rows:
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        try:
            self._reset_rows(rows, fixed)
        except ConfigError:  # only with a start given: no goal reachable from it
            raise no_goal_from(fixed.starts) from None
        return self._copy_obs(), self._infos(info_arrays(self.core, None), rows)

    def step(
        self, actions: npt.ArrayLike
    ) -> tuple[Obs, Array, npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        """Step every sub-env one control step in one batch, with autoreset (module docstring).

        Args:
            actions: (N, action size) real numbers, finite (outside [−1, 1]: clipped).

        Raises:
            ConfigError: (a ValueError) actions that are not that, naming their type, shape and
                dtype.
        """
        a = inputs.action(actions, (self.num_envs, self.core.action_size), "actions")
        mode, done = self.autoreset_mode, self._done
        if mode == AutoresetMode.DISABLED and done.any():
            raise ConfigError(
                f"{ENV_ID}: step: sub-envs {np.flatnonzero(done).tolist()} ended (autoreset "
                "disabled); allowed: reset(options={'reset_mask': mask}) first"
            )
        a[done] = 0.0  # NEXT_STEP: these are reset below, their actions ignored
        outcome = self.core.step(a)
        stepped = np.flatnonzero(~done)
        obs, achieved, desired = observe(self.core, stepped, self._generators(stepped))
        for key, value in zip(self._obs, (obs, achieved, desired), strict=True):
            self._obs[key][stepped] = value
        arrays = info_arrays(self.core, outcome)
        ag, dg = self._obs["achieved_goal"], self._obs["desired_goal"]
        rewards = goal_reward(self.config, ag, dg, arrays["control_cost"])
        self._elapsed[stepped] += 1
        terminated = arrays["diverged"].copy()
        limit = self.max_episode_steps
        truncated = self._elapsed >= limit if limit is not None else np.zeros_like(terminated)
        infos: dict[str, Any] = {}
        if mode == AutoresetMode.NEXT_STEP and done.any():
            rows = np.flatnonzero(done)
            self._reset_rows(rows)
            rewards[rows], terminated[rows], truncated[rows] = 0.0, False, False
            for key, value in info_arrays(self.core, None).items():
                arrays[key][rows] = value[rows]
        ended = terminated | truncated
        if mode == AutoresetMode.SAME_STEP and ended.any():
            infos = self._finals(np.flatnonzero(ended), arrays)
            reset = info_arrays(self.core, None)
            for key, value in reset.items():
                arrays[key][ended] = value[ended]
        self._done = ended if mode != AutoresetMode.SAME_STEP else np.zeros_like(ended)
        infos.update(self._infos(arrays, np.arange(self.num_envs)))
        return self._copy_obs(), rewards, terminated, truncated, infos

    def _finals(self, rows: npt.NDArray[np.int64], arrays: dict[str, Any]) -> dict[str, Any]:
        """SAME_STEP: record the ended episodes' last obs and info, then reset them."""
        infos: dict[str, Any] = {}
        for i in rows:
            last = {k: v[i].copy() for k, v in self._obs.items()}
            infos = self._add_info(infos, {"final_obs": last, "final_info": info_row(arrays, i)}, i)
        self._reset_rows(rows)
        return infos

    def _reset_rows(self, rows: npt.NDArray[np.int64], fixed: Given | None = None) -> None:
        if rows.size == 0:
            return
        rngs = self._generators(rows)
        given = fixed or Given(None, None)
        self.core.reset(rows, rngs, given.goals, given.starts)
        obs, achieved, desired = observe(self.core, rows, rngs)
        for key, value in zip(self._obs, (obs, achieved, desired), strict=True):
            self._obs[key][rows] = value
        self._elapsed[rows], self._done[rows] = 0, False

    def _generators(self, rows: npt.NDArray[np.int64]) -> list[np.random.Generator]:
        out = []
        for i in rows:
            rng = self._rngs[i]
            if rng is None:
                raise ConfigError(f"{ENV_ID}: step: called before reset(); allowed: reset() first")
            out.append(rng)
        return out

    def _copy_obs(self) -> Obs:
        return {k: v.copy() for k, v in self._obs.items()}

    def _infos(self, arrays: dict[str, Any], rows: npt.NDArray[np.int64]) -> dict[str, Any]:
        """Vector infos as gymnasium builds them: arrays, with a mask ``_key`` of the rows set."""
        present = np.zeros(self.num_envs, dtype=bool)
        present[rows] = True
        out: dict[str, Any] = {}
        for key, value in arrays.items():
            column = (
                value.copy() if present.all() else np.where(present, value, 0).astype(value.dtype)
            )
            out[key], out[f"_{key}"] = column, present.copy()
        return out

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Array:
        """As the single env's: goals (3,) or batches (B, 3) with their info or B infos.

        Raises:
            ConfigError: (a ValueError) naming the argument, what it got and what is allowed.
        """
        return compute_reward(self.config, achieved_goal, desired_goal, info)

    def compute_terminated(
        self, achieved_goal: Any, desired_goal: Any, info: Any
    ) -> npt.NDArray[np.bool_]:  # fmt: skip
        """As the single env's: each step's ``diverged``, () or (B,)."""
        return compute_terminated(self.config, achieved_goal, desired_goal, info)

    def compute_truncated(
        self, achieved_goal: Any, desired_goal: Any, info: Any
    ) -> npt.NDArray[np.bool_]:  # fmt: skip
        """As the single env's: False, () or (B,)."""
        return compute_truncated(self.config, achieved_goal, desired_goal, info)

    def render(self) -> tuple[npt.NDArray[Any], ...] | None:
        """One image per sub-env (``rgb_array``, ``depth_array``)."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = renderer_of(self.config)
        r, c, frames = self._renderer, self.core, []
        for i in range(self.num_envs):
            image = r.render(self.render_mode, c.q[i], c.goal[i, :3])
            assert image is not None  # not "human": refused at construction
            frames.append(image)
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        """Free the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def mask_all(n: int) -> npt.NDArray[np.bool_]:
    """A reset mask naming every sub-env."""
    return np.ones(n, dtype=bool)
