"""``reset``'s options ``goal`` and ``q``: an episode's goal and start configuration, checked.

- ``options["goal"]``: the episode's goal: the tool position (3,) [m], or with ``task="pose"``
  position and orientation (7,): [m] then a unit quaternion (w, x, y, z) (either sign; the env
  keeps the one with w >= 0). It must be a point of the goal region (the box, ``goal_region`` or
  the arm's) that the arm's IK reaches from the start on the start's branch (position goals: with
  the start's tool orientation; pose goals: with the goal's), as drawn goals are.
- ``options["q"]``: the start configuration (n,) [rad] (a slide joint in [m]), inside the
  model's joint limits; the episode starts there at rest, with no ``reset_noise_scale`` noise.
  Without it the start is home (plus that noise), and a goal is checked from home.

The vector env takes gymnasium's form, one ``options`` dict for every sub-env it resets (as
``SyncVectorEnv`` hands it to each): a goal (G,) or a start (n,) is every reset sub-env's; it
also takes one row per sub-env, (N, G) and (N, n) (the rows of sub-envs not reset are ignored).
Every row is checked before anything changes; a mistake is one ``ValueError`` naming the option.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.models.errors import ConfigError
from ikservo.sim.env import inputs
from ikservo.sim.env.core import ReachCore
from ikservo.sim.env.pose import canonical

Array = npt.NDArray[np.float64]
KEYS = ("goal", "q")  # the options both envs read (the vector env also ``reset_mask``)
UNIT_TOLERANCE = 1e-6  # |‖quaternion‖ − 1| allowed in a goal


class Given(NamedTuple):
    """The goals and starts given for the R sub-envs being reset (None: not given).

    Attributes:
        goals: shape (R, goal size) [m, quaternion].
        starts: shape (R, n) [rad].
    """

    goals: Array | None
    starts: Array | None


def _rows(name: str, value: Any, size: int, rows: npt.NDArray[np.int64], nsim: int | None,
          allowed: str) -> Array:  # fmt: skip
    """One row (size,) for every reset sub-env, or (vector env) one per sub-env (nsim, size)."""
    shapes: list[inputs.Shape] = [(size,)] + ([(nsim, size)] if nsim is not None else [])
    arr = inputs.numbers(name, value, shapes, allowed)
    return np.tile(arr, (rows.size, 1)) if arr.ndim == 1 else arr[rows]


def read(core: ReachCore, given: Mapping[str, Any], rows: npt.NDArray[np.int64],
         vector: bool = False) -> Given:  # fmt: skip
    """The checked ``goal`` and ``q`` options for the sub-envs ``rows`` of ``core``.

    Args:
        core: the env's core (its arm, goal region and IK).
        given: the checked options dict (:func:`ikservo.sim.env.inputs.options`).
        rows: the sub-envs being reset, shape (R,).
        vector: the vector env's form (a row per sub-env allowed too).

    Raises:
        ConfigError: (a ValueError) naming ``options['q']`` or ``options['goal']``, what it got
            and what is allowed.
    """
    nsim = core.nsim if vector else None
    starts = _starts(core, given["q"], rows, nsim) if "q" in given else None
    goals = _goals(core, given["goal"], rows, nsim, starts) if "goal" in given else None
    return Given(goals, starts)


def _starts(core: ReachCore, value: Any, rows: npt.NDArray[np.int64], nsim: int | None) -> Array:
    ch, name = core.chain, "options['q']"
    limits = (
        f"inside the joint limits {np.round(np.stack([ch.q_lower, ch.q_upper], 1), 4).tolist()}"
    )
    q = _rows(name, value, ch.n, rows, nsim, f"[rad] {limits}")
    outside = (q < ch.q_lower) | (q > ch.q_upper)
    if outside.any():
        r, j = (int(x[0]) for x in np.nonzero(outside))
        raise inputs.refuse(
            name, f"{q[r].tolist()} with joint {j + 1} at {q[r, j]:.6g} outside "
            f"[{ch.q_lower[j]:.6g}, {ch.q_upper[j]:.6g}]", f"shape ({ch.n},) {limits}",
        )  # fmt: skip
    return q


def _goals(core: ReachCore, value: Any, rows: npt.NDArray[np.int64], nsim: int | None,
           starts: Array | None) -> Array:  # fmt: skip
    name, size = "options['goal']", core.goal_size
    low, high = core.region
    region = f"a point of the goal region {[low.tolist(), high.tolist()]} m"
    unit = "[m]" if size == 3 else "[m] then a unit quaternion (w, x, y, z)"
    goals = _rows(name, value, size, rows, nsim, unit)
    if size == 7:
        norms = np.linalg.norm(goals[:, 3:], axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > UNIT_TOLERANCE)
        if bad.size:
            raise inputs.refuse(
                name, f"{goals[bad[0]].tolist()}, its quaternion of norm {norms[bad[0]]:.6g}",
                f"shape ({size},): {unit}, norm 1 within {UNIT_TOLERANCE:g}",
            )  # fmt: skip
        goals[:, 3:] = canonical(goals[:, 3:] / norms[:, None])
    q0 = np.tile(core.q_home, (rows.size, 1)) if starts is None else starts
    for r in range(rows.size):
        p = goals[r, :3]
        if not np.all((p >= low) & (p <= high)):
            raise inputs.refuse(name, f"{goals[r].tolist()}, outside the goal region", region)
        if not core.goals.reachable(goals[r][None], q0[r])[0]:
            where = "home" if starts is None else "the start options['q']"
            raise inputs.refuse(
                name, f"{goals[r].tolist()}, which the IK does not reach from {where} on its "
                "branch", f"{region} that the IK reaches from the start",
            )  # fmt: skip
    return goals


def no_goal_from(starts: Array | None) -> ConfigError:
    """The error of a reset whose given start reaches no goal of the region (R starts (R, n))."""
    shown = "the start" if starts is None else f"{starts.round(6).tolist()}"
    return inputs.refuse(
        "options['q']", f"{shown}, from which the IK reaches no goal of the goal region",
        "a start inside the joint limits from which goals are reachable",
    )  # fmt: skip
