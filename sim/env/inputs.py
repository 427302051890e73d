"""What a caller passes the reach env, checked at one place.

Every public entry point of the single and the vector env checks its arguments here before any
work: ``reset``'s ``seed`` and ``options`` (the goal and start options against the arm:
:mod:`ikservo.sim.env.options`), ``step``'s action (``actions`` in the vector env), and
``compute_reward``'s, ``compute_terminated``'s and ``compute_truncated``'s goals and ``info``. A
mistake is one line, a ``ValueError`` (:class:`ikservo.models.errors.ConfigError`) naming the
argument, what was received (its type, shape and dtype, or its value) and what is allowed::

    ikservo/PumaReach-v0: action: got str of shape () and dtype <U3; allowed: shape (3,) of
    finite real numbers (outside [-1, 1] they are clipped)

The rules: arrays are anything numpy turns into a real (bool excluded), finite array of the
shape given; a seed is None or an integer >= 0; options are a dict of the keys the env reads.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode

from ikservo.models.errors import ConfigError
from ikservo.sim.env import ENV_ID

Array = npt.NDArray[np.float64]
Info = Mapping[str, Any]
Shape = tuple[int | None, ...]  # None: any length (a batch)
REAL = "iuf"  # numpy dtype kinds of real numbers (b: bool, c: complex, U/S: text, O: objects)


def refuse(name: str, got: str, allowed: str) -> ConfigError:
    """The one-line error ``ENV_ID: name: got ...; allowed: ...``."""
    return ConfigError(f"{ENV_ID}: {name}: got {got}; allowed: {allowed}")


def _shown(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _described(value: Any, arr: npt.NDArray[Any] | None) -> str:
    if arr is None:
        return f"{type(value).__name__} {_shown(value)} (not an array of numbers)"
    return f"{type(value).__name__} of shape {arr.shape} and dtype {arr.dtype}"


def _fits(shape: tuple[int, ...], wanted: Shape) -> bool:
    return len(shape) == len(wanted) and all(
        w is None or s == w for s, w in zip(shape, wanted, strict=True)
    )


def _shown_shape(shape: Shape) -> str:
    parts = ["B" if s is None else str(s) for s in shape]
    return "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"


def numbers(
    name: str, value: Any, shapes: Sequence[Shape], allowed: str = "", kinds: str = REAL
) -> Array:
    """``value`` as a new float64 array of one of ``shapes``, every entry finite and real.

    Args:
        name: the argument, named in the message (``action``, ``achieved_goal``).
        value: what the caller passed (a list, an array of any real dtype, a tensor, ...).
        shapes: the shapes allowed; None in a shape is any length (a batch of B).
        allowed: what the message says is allowed after the shape (a unit, clipping).
        kinds: the numpy dtype kinds taken (default: real numbers; with ``"b"`` bools too).

    Raises:
        ConfigError: naming ``name``, the type, shape and dtype received and what is allowed.
    """
    got: str | None = None
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting, objects numpy cannot hold
        arr, got = None, _described(value, None)
    if arr is not None and (
        arr.dtype.kind not in kinds or not any(_fits(arr.shape, s) for s in shapes)
    ):
        got = _described(value, arr)
    if got is None and arr is not None:
        out = np.array(arr, dtype=np.float64)
        if np.isfinite(out).all():
            return out
        bad = np.flatnonzero(~np.isfinite(out))[:3].tolist()
        got = f"NaN or an infinity (at flat index {bad}) in {out.tolist()}"[:200]
    wanted = " or ".join(_shown_shape(s) for s in shapes)
    what = "bools or finite real numbers" if "b" in kinds else "finite real numbers"
    rule = f"shape {wanted} of {what}" + (f" {allowed}" if allowed else "")
    raise refuse(name, got or "", rule)


def action(value: Any, shape: tuple[int, ...], name: str = "action") -> Array:
    """A step's action (or the vector env's ``actions``) as float64 of ``shape``.

    Values outside [-1, 1] are allowed: the env clips them and counts it (``action_clipped``).
    """
    return numbers(name, value, [shape], "(outside [-1, 1] they are clipped)")


def count(name: str, value: Any, minimum: int = 1) -> int:
    """A whole number >= ``minimum`` (``num_envs``, ``max_episode_steps``), not bool."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise refuse(name, _shown(value), f"an integer >= {minimum}")
    return int(value)


def autoreset_mode(value: Any) -> AutoresetMode:
    """The vector env's ``autoreset_mode``: an ``AutoresetMode`` or its value (``"NextStep"``)."""
    try:
        return AutoresetMode(value)
    except ValueError:
        modes = ", ".join(f"AutoresetMode.{m.name} ({m.value!r})" for m in AutoresetMode)
        raise refuse("autoreset_mode", _shown(value), modes) from None


def seed(value: Any, name: str = "seed") -> int | None:
    """A seed: None (fresh entropy) or an integer >= 0 (numpy's integers too, not bool)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise refuse(name, _shown(value), "None or an integer >= 0")
    return int(value)


def seeds(value: Any, n: int) -> list[int | None]:
    """The vector env's seeds, one per sub-env: None, an int (sub-env i: seed + i), or n seeds."""
    allowed = f"None, an integer >= 0 (sub-env i gets seed + i) or a list of {n} such seeds"
    if value is None or (isinstance(value, int | np.integer) and not isinstance(value, bool)):
        first = seed(value)
        return [None if first is None else first + i for i in range(n)]
    if not isinstance(value, Sequence | np.ndarray) or isinstance(value, str | bytes):
        raise refuse("seed", _shown(value), allowed)
    if len(value) != n:
        raise refuse("seed", f"a list of {len(value)} seeds", allowed)
    return [seed(s, f"seed[{i}]") for i, s in enumerate(value)]


def options(value: Any, keys: Sequence[str]) -> dict[str, Any]:
    """``reset``'s options: None or a dict holding only ``keys`` (checked further by the caller)."""
    allowed = (
        f"None or a dict with the keys {', '.join(keys)}" if keys else "None or {} (no options)"
    )
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise refuse("options", _shown(value), allowed)
    unknown = [k for k in value if k not in keys]
    if unknown:
        raise refuse("options", f"the key {_shown(unknown[0])}", allowed)
    return dict(value)


def reset_mask(value: Any, n: int) -> npt.NDArray[np.bool_]:
    """``options["reset_mask"]``: a bool array of shape (n,), the sub-envs to reset."""
    name, allowed = "options['reset_mask']", f"a bool array of shape ({n},)"
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise refuse(name, _described(value, None), allowed) from None
    if arr.dtype != np.bool_ or arr.shape != (n,):
        raise refuse(name, _described(value, arr), allowed)
    return arr.copy()


def goals(achieved_goal: Any, desired_goal: Any, size: int = 3) -> tuple[Array, Array]:
    """``compute_reward``'s goals: (size,) or (B, size) each, the same shape.

    Args:
        achieved_goal: what the caller passed as the achieved goals.
        desired_goal: and as the desired goals.
        size: 3 (positions [m]) or 7 (positions [m] and quaternions (w, x, y, z), of any norm
            but 0).
    """
    shapes: list[Shape] = [(size,), (None, size)]
    unit = "[m]" if size == 3 else "[m] then a quaternion (w, x, y, z), not zero"
    a = numbers("achieved_goal", achieved_goal, shapes, unit)
    d = numbers("desired_goal", desired_goal, shapes, unit)
    if a.shape != d.shape:
        raise refuse(
            "desired_goal", f"shape {d.shape} with achieved_goal of shape {a.shape}",
            f"the same shape as achieved_goal, ({size},) or (B, {size})",
        )  # fmt: skip
    if size == 7:
        for name, x in (("achieved_goal", a), ("desired_goal", d)):
            zero = np.flatnonzero(~(np.linalg.norm(x.reshape(-1, 7)[:, 3:], axis=1) > 0))
            if zero.size:
                raise refuse(name, f"a zero quaternion (goal {int(zero[0])})", unit)
    return a, d


def infos(info: Any, shape: tuple[int, ...]) -> Info | list[Info] | None:
    """``compute_reward``'s ``info`` for goals of ``shape``: None, one info, or one per goal.

    One info dict (a step's; the vector env's holds arrays of B), or for a batch (B, 3) a
    sequence (list, object array) of B info dicts.
    """
    batch = shape[0] if len(shape) == 2 else None
    allowed = "None or the step's info dict" + (
        f", or a sequence of {batch} info dicts (one per goal)" if batch is not None else ""
    )
    if info is None or isinstance(info, Mapping):
        return info
    if batch is None or not isinstance(info, Sequence | np.ndarray) or isinstance(info, str):
        raise refuse("info", _shown(info), allowed)
    rows = list(
        np.asarray(info, dtype=object).reshape(-1) if isinstance(info, np.ndarray) else info
    )
    if len(rows) != batch:
        raise refuse("info", f"a sequence of {len(rows)} infos for {batch} goals", allowed)
    for i, row in enumerate(rows):
        if not isinstance(row, Mapping):
            raise refuse(f"info[{i}]", _shown(row), "an info dict")
    return rows


def control_costs(info: Info | list[Info] | None, shape: tuple[int, ...]) -> Array:
    """The ``control_cost`` of each goal of ``shape`` (shape ``shape[:-1]``), from checked infos.

    Raises:
        ConfigError: no info, an info without ``control_cost``, or costs of another shape.
    """
    needs = "the step's info (reward_control_weight > 0 reads its control_cost)"
    return _column(info, shape, "control_cost", needs)


def diverged(info: Info | list[Info] | None, shape: tuple[int, ...]) -> npt.NDArray[np.bool_]:
    """The ``diverged`` flag of each goal of ``shape`` (shape ``shape[:-1]``), from checked infos.

    Raises:
        ConfigError: no info, an info without ``diverged``, or flags of another shape.
    """
    needs = "the step's info (compute_terminated reads its diverged)"
    flags: npt.NDArray[np.bool_] = _column(info, shape, "diverged", needs, kinds="b" + REAL) != 0
    return flags


def _column(
    info: Info | list[Info] | None, shape: tuple[int, ...], key: str, needs: str,
    kinds: str = REAL,
) -> Array:  # fmt: skip
    """The numbers under ``key`` of the infos of goals ``shape``, shape ``shape[:-1]``."""
    if info is None:
        raise refuse("info", "None", needs)
    rows = [info] if isinstance(info, Mapping) else info
    for i, row in enumerate(rows):
        if key not in row:
            where = "info" if isinstance(info, Mapping) else f"info[{i}]"
            raise refuse(where, f"no {key!r} in {_shown(sorted(map(str, row)))}", needs)
    if isinstance(info, Mapping):
        return numbers(f"info[{key!r}]", info[key], [shape[:-1]], kinds=kinds)
    values = [numbers(f"info[{i}][{key!r}]", r[key], [()], kinds=kinds) for i, r in enumerate(rows)]
    return np.array(values, dtype=np.float64)
