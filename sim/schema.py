"""Reading nested TOML tables with one-line errors that name the file, the key and what is allowed.

:class:`Table` wraps one parsed table; each accessor checks the type and range of one key and
records it as known, and :meth:`Table.done` rejects every key that was not asked for, with a
did-you-mean. :func:`apply_override` applies a ``--set key=value``; :func:`dump_toml` writes the
resolved tables back.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Sequence
from typing import Any

from models.errors import ConfigError

REQUIRED: Any = object()  # the default of a key that must be given


class ScenarioError(ConfigError):
    """Bad scenario input; the message starts with the file and the key."""


class Table:
    """One TOML table being read.

    Args:
        data: the parsed table.
        where: its dotted path (``""`` for the top level).
        source: the file it came from, for messages.
    """

    def __init__(self, data: dict[str, Any], where: str, source: str) -> None:
        """Wrap ``data``."""
        self.data, self.where, self.source = data, where, source
        self._known: set[str] = set()

    def key(self, name: str) -> str:
        """The dotted path of a key of this table."""
        return f"{self.where}.{name}" if self.where else name

    def error(self, name: str, message: str) -> ScenarioError:
        """Return the error for key ``name``: ``file: table.key: message``."""
        return ScenarioError(f"{self.source}: {self.key(name)}: {message}")

    def _get(self, name: str, default: Any) -> Any:
        self._known.add(name)
        if name in self.data:
            return self.data[name]
        if default is REQUIRED:
            raise self.error(name, "missing (required)")
        return default

    def number(
        self,
        name: str,
        default: Any = REQUIRED,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = False,
    ) -> float:
        """Return a finite number within [lo, hi] (or (lo, hi] with ``lo_open``)."""
        value = self._get(name, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"must be a number, got {value!r}")
        value = float(value)
        below = lo is not None and (value <= lo if lo_open else value < lo)
        if not math.isfinite(value) or below or (hi is not None and value > hi):
            raise self.error(name, f"must be {_range(lo, hi, lo_open)}, got {value:g}")
        return value

    def optional_number(
        self, name: str, lo: float | None = None, hi: float | None = None, lo_open: bool = False
    ) -> float | None:
        """Return :meth:`number` when the key is given, else None."""
        self._known.add(name)
        return self.number(name, lo=lo, hi=hi, lo_open=lo_open) if name in self.data else None

    def optional_numbers(
        self, name: str, length: int | None = None, lo: float | None = None
    ) -> list[float] | None:
        """Return :meth:`numbers` when the key is given, else None."""
        self._known.add(name)
        return self.numbers(name, length=length, lo=lo) if name in self.data else None

    def raw(self, name: str) -> Any:
        """Return a key's value unchecked (None when absent), marking it known."""
        self._known.add(name)
        return self.data.get(name)

    def integer(self, name: str, default: Any = REQUIRED, lo: int | None = None) -> int:
        """Return an integer ≥ lo."""
        value = self._get(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"must be an integer, got {value!r}")
        if lo is not None and value < lo:
            raise self.error(name, f"must be an integer >= {lo}, got {value}")
        return value

    def string(self, name: str, default: Any = REQUIRED, choices: Sequence[str] = ()) -> str:
        """Return a string, one of ``choices`` when given."""
        value = self._get(name, default)
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, got {value!r}")
        if choices and value not in choices:
            close = difflib.get_close_matches(value, choices, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise self.error(name, f"{value!r} is not allowed{hint}; allowed: {', '.join(choices)}")
        return value

    def boolean(self, name: str, default: Any = REQUIRED) -> bool:
        """Return true or false."""
        value = self._get(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {value!r}")
        return value

    def numbers(
        self, name: str, default: Any = REQUIRED, length: int | None = None, lo: float | None = None
    ) -> list[float]:
        """Return a list of finite numbers (of ``length`` when given, each ≥ lo when given)."""
        value = self._get(name, default)
        ok = isinstance(value, list) and all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        )
        if not ok or (length is not None and len(value) != length):
            want = f"a list of {length} numbers" if length is not None else "a list of numbers"
            raise self.error(name, f"must be {want}, got {value!r}")
        out = [float(v) for v in value]
        if not all(math.isfinite(v) for v in out) or (lo is not None and min(out, default=lo) < lo):
            raise self.error(
                name, f"must be finite numbers{f' >= {lo:g}' if lo is not None else ''}"
            )
        return out

    def table(self, name: str) -> Table:
        """Return a sub-table (empty when absent)."""
        value = self._get(name, {})
        if not isinstance(value, dict):
            raise self.error(name, f"must be a table ([{self.key(name)}]), got {value!r}")
        return Table(value, self.key(name), self.source)

    def tables(self, name: str) -> list[Table]:
        """Return an array of tables (``[[name]]``), empty when absent."""
        value = self._get(name, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(name, f"must be an array of tables ([[{self.key(name)}]])")
        return [Table(v, f"{self.key(name)}[{i}]", self.source) for i, v in enumerate(value)]

    def done(self) -> None:
        """Reject keys that were never read, suggesting the nearest known one."""
        for name in self.data:
            if name not in self._known:
                close = difflib.get_close_matches(name, sorted(self._known), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                allowed = ", ".join(sorted(self._known))
                raise self.error(name, f"unknown key{hint}; allowed: {allowed}")


def _range(lo: float | None, hi: float | None, lo_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
    if lo is not None:
        return f"a number {'>' if lo_open else '>='} {lo:g}"
    return "a finite number" if hi is None else f"a number <= {hi:g}"


def apply_override(data: dict[str, Any], assignment: str, source: str) -> None:
    """Apply ``key.path=value`` to parsed TOML (value in TOML syntax, else a bare string).

    Raises:
        ScenarioError: the assignment has no ``=`` or its path crosses a non-table.
    """
    if "=" not in assignment:
        raise ScenarioError(f"--set {assignment!r}: expected key=value, e.g. trajectory.radius=0.1")
    path, text = (part.strip() for part in assignment.split("=", 1))
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    keys = path.split(".")
    node = data
    for k in keys[:-1]:
        node = node.setdefault(k, {})
        if not isinstance(node, dict):
            raise ScenarioError(f"{source}: --set {path}: {k!r} is not a table")
    node[keys[-1]] = value


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dump_toml(data: dict[str, Any], prefix: str = "") -> str:
    """Write nested dicts of scalars, lists and arrays of tables as TOML."""
    scalars = {k: v for k, v in data.items() if not isinstance(v, dict) and not _is_tables(v)}
    lines = [f"{k} = {_value(v)}" for k, v in scalars.items() if v is not None]
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in data.items():
        path = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out += f"\n[{path}]\n" + dump_toml(v, path)
        elif _is_tables(v):
            for item in v:
                out += f"\n[[{path}]]\n" + dump_toml(item, path)
    return out


def _is_tables(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)
