"""What a declared value allows: :class:`Key`, and the one-line message for a value that breaks it.

:mod:`ikservo.sim.scenario.schema` attaches a Key to each field of a record; the functions here
check one scalar, string or list value against its type and Key and say what is wrong, with the unit
and the range.
"""

from __future__ import annotations

import difflib
import math
import re
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


@dataclass(frozen=True)
class Key:
    """What a field allows, besides its type and default (made by :func:`sim.scenario.schema.key`).

    Attributes:
        unit: the SI unit (or ``deg``), shown in messages.
        ge: inclusive lower bound.
        gt: exclusive lower bound.
        le: inclusive upper bound.
        choices: the strings allowed.
        length: a list's length (a row's, for rows of numbers).
        min_items: the fewest rows.
        path: the key's dotted TOML path within its record (default: the field's name).
        kinds: the record ``type`` values that use the key; elsewhere only its default is
            accepted (and it is not written back).
        required_for: the ``type`` values that need the key.
        pattern: a regular expression a string must match whole.
        max_chars: a string's longest length; control characters are never allowed.
        either: a field that excludes this one (give one or the other, not both).
        fallback: this one's value when neither it nor ``either`` is given.
        table: the record class that checks a table kept as a dict.
        check: a last check: returns what is wrong, or None.
    """

    unit: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    choices: Sequence[str] = ()
    length: int | None = None
    min_items: int = 0
    path: str | None = None
    kinds: tuple[str, ...] = ()
    required_for: tuple[str, ...] = ()
    pattern: str | None = None
    max_chars: int = 200
    either: str | None = None
    fallback: Any = None
    table: type[Any] | None = None
    check: Callable[[Any], str | None] | None = None


def problem(value: Any, tp: Any, spec: Key) -> str | None:
    """What is wrong with ``value`` as a ``tp`` (bool, int, float, str or a list) under ``spec``.

    Returns:
        One line saying what is allowed and what was given, or None when the value is fine.
    """
    origin = typing.get_origin(tp)
    if tp is bool:
        message = None if isinstance(value, bool) else f"must be true or false, got {shown(value)}"
    elif tp is int:
        message = _integer_problem(value, spec)
    elif tp is float:
        message = _number_problem(value, spec)
    elif tp is str:
        message = _string_problem(value, spec)
    elif origin is list and typing.get_args(tp)[0] is float:
        message = _list_problem(value, spec)
    else:  # rows of numbers
        message = _rows_problem(value, spec)
    return message if message is not None or spec.check is None else spec.check(value)


def shown(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to about ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def is_number(value: Any) -> bool:
    """An int or a float, not a bool."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def _within(value: float, spec: Key) -> bool:
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the floats
        return False
    return (
        math.isfinite(x)
        and (spec.ge is None or x >= spec.ge)
        and (spec.gt is None or x > spec.gt)
        and (spec.le is None or x <= spec.le)
    )


def _range(spec: Key) -> str:
    """The bounds as `` >= 0 and <= 10`` (with a leading space), or ``""``."""
    bounds = ((">=", spec.ge), (">", spec.gt), ("<=", spec.le))
    parts = [f"{op} {b if isinstance(b, int) else f'{b:g}'}" for op, b in bounds if b is not None]
    return f" {' and '.join(parts)}" if parts else ""


def _unit(spec: Key) -> str:
    return f" [{spec.unit}]" if spec.unit else ""


def _integer_problem(value: Any, spec: Key) -> str | None:
    if isinstance(value, bool) or not isinstance(value, int):
        return f"must be an integer, got {shown(value)}"
    if not _within(value, spec):
        return f"must be an integer{_range(spec)}, got {shown(value)}"
    return None


def _number_problem(value: Any, spec: Key) -> str | None:
    if not is_number(value):
        return f"must be a number{_unit(spec)}, got {shown(value)}"
    if not _within(value, spec):
        return f"must be a finite number{_range(spec)}{_unit(spec)}, got {_g(value)}"
    return None


def _g(value: float) -> str:
    try:
        return f"{value:g}"
    except OverflowError:
        return shown(value)


def _string_problem(value: Any, spec: Key) -> str | None:
    if not isinstance(value, str):
        return f"must be a string, got {shown(value)}"
    if _CONTROL.search(value) or len(value) > spec.max_chars:
        return (
            f"must be a string of at most {spec.max_chars} characters, with no control characters"
        )
    if spec.pattern is not None and not re.fullmatch(spec.pattern, value):
        return (
            f"{shown(value)} is not a safe name: use letters, digits, '_', '-' and '.' "
            f"(not first), at most {spec.max_chars} characters"
        )
    if spec.choices and value not in spec.choices:
        close = difflib.get_close_matches(value, spec.choices, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"{shown(value)} is not allowed{hint}; allowed: {', '.join(spec.choices)}"
    return None


def _list_problem(value: Any, spec: Key) -> str | None:
    count = f"{spec.length} " if spec.length else ""
    if not isinstance(value, list | tuple) or not all(is_number(v) for v in value):
        return f"must be a list of {count}numbers{_unit(spec)}, got {shown(value)}"
    if spec.length is not None and len(value) != spec.length:
        return f"must be a list of {count}numbers{_unit(spec)}, got {len(value)}"
    if not all(_within(v, spec) for v in value):
        wanted = f"a list of {count}finite numbers{_range(spec)}{_unit(spec)}"
        return f"must be {wanted}, got {shown(list(value))}"
    return None


def _rows_problem(value: Any, spec: Key) -> str | None:
    ok = (
        isinstance(value, list | tuple)
        and len(value) >= spec.min_items
        and all(
            isinstance(row, list | tuple)
            and (spec.length is None or len(row) == spec.length)
            and all(is_number(v) and _within(v, spec) for v in row)
            for row in value
        )
    )
    if ok:
        return None
    return f"must be at least {spec.min_items} rows of {spec.length} finite numbers{_unit(spec)}"
