"""TOML files in, and the command line's edits of them, each remembered with where it came from.

:func:`read_toml` reads a file (OS, decode and syntax errors as one line naming it). An
:class:`Edits` applies ``--set KEY=VALUE``, ``--unset KEY`` and whole-table replacements (``--gains
FILE``) to the parsed tables of a record class and keeps, per dotted key, the argument that set it,
so that an error in that key names the argument instead of the file (:meth:`Edits.origin`).

Keys are dotted paths, with ``[i]`` for the i-th table of an array: ``trajectory.radius``,
``servo.gains``, ``disturbance[0].time``. ``--set KEY=false`` on a table removes it; setting one
of two keys that exclude each other (``servo.gains`` / ``servo.design``) removes the other one when
it came from the file.
"""

from __future__ import annotations

import difflib
import itertools
import re
import tomllib
from pathlib import Path
from typing import Any

from ikservo.models.errors import read_text, shown_path
from ikservo.sim.scenario.schema import Record, ScenarioError, declared, error_at, join
from ikservo.sim.scenario.schema_paths import declaration, keys_of

_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?")


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file.

    Raises:
        ConfigError: the file cannot be read, is not UTF-8, or is not valid TOML.
    """
    text = read_text(path)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{shown_path(path)}: not valid TOML: {exc}") from None


class Edits:
    """Command-line edits of the parsed tables of one ``cls`` record, with their origins.

    Args:
        cls: the record class the tables describe (its declarations say what a key is).
        source: the file the tables came from, the origin of every key not edited.
    """

    def __init__(self, cls: type[Record], source: str) -> None:
        """Start with no edits."""
        self.cls, self.source = cls, source
        self.origins: dict[str, str] = {}

    def origin(self, key: str) -> str:
        """The argument that set ``key`` (or a table around it, or a key in it), else the file."""
        hits = [
            k
            for k in self.origins
            if key == k or key.startswith((f"{k}.", f"{k}[")) or k.startswith(f"{key}.")
        ]
        return self.origins[max(hits, key=len)] if hits else self.source

    def apply_set(self, data: dict[str, Any], assignment: str) -> None:
        """Apply ``--set KEY=VALUE`` (VALUE in TOML syntax, else a bare string).

        Raises:
            ScenarioError: no ``=``, a malformed key, or a key path through a non-table.
        """
        label = f"--set {assignment}"
        if "=" not in assignment:
            raise ScenarioError(f"{label}: expected key=value, e.g. trajectory.radius=0.1")
        path, text = (part.strip() for part in assignment.split("=", 1))
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        if value is False and self._is_table(path):
            self.apply_unset(data, path, label)
        else:
            self.replace(data, path, value, label)

    def replace(self, data: dict[str, Any], path: str, value: Any, label: str) -> None:
        """Set ``path`` to ``value`` (a whole table, say), recording ``label`` as its origin."""
        parent, last = self._parent(data, path, label, create=True)
        if isinstance(parent, list):
            if last > len(parent):
                raise error_at(label, path, f"the array has {len(parent)} tables")
            parent[last:last + 1] = [value]  # fmt: skip
        else:
            parent[last] = value
        self._drop_partner(data, path)
        self.origins[path] = label
        self._drop_other_kinds(data, path, value)

    def apply_unset(self, data: dict[str, Any], path: str, label: str | None = None) -> None:
        """Apply ``--unset KEY``: remove a key or a whole table (back to its default).

        Raises:
            ScenarioError: the key is not one the schema declares (with a did-you-mean).
        """
        label = label or f"--unset {path}"
        if declaration(self.cls, path) == (None, None):
            known: list[str] = sorted(self._paths())
            close = difflib.get_close_matches(path, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(f"{label}: unknown key{hint}")
        try:
            parent, last = self._parent(data, path, label, create=False)
        except KeyError:
            parent, last = {}, ""
        if isinstance(parent, list) and isinstance(last, int) and last < len(parent):
            del parent[last]
        elif isinstance(parent, dict):
            parent.pop(last, None)
        self.origins[path] = label

    def _is_table(self, path: str) -> bool:
        d, owner = declaration(self.cls, path)
        return (d is None and owner is not None) or (d is not None and d.is_table)

    def _paths(self) -> set[str]:
        out: set[str] = set()
        for path, _, _ in keys_of(self.cls):
            parts = path.replace("[0]", "").split(".")
            out |= {".".join(parts[: i + 1]) for i in range(len(parts))}
        return out

    def _parent(self, data: dict[str, Any], path: str, label: str, create: bool) -> tuple[Any, Any]:
        """The table or array holding ``path``'s last part, and that part (a name or an index).

        Raises:
            ScenarioError: a malformed path, or one through a value that is not a table.
            KeyError: a table on the way is absent (and ``create`` is false).
        """
        steps: list[str | int] = []
        for part in path.split("."):
            m = _PART.fullmatch(part)
            if m is None:
                raise ScenarioError(f"{label}: {path!r} is not a key (names joined by '.')")
            steps += [m[1]] if m[2] is None else [m[1], int(m[2])]
        node: Any = data
        for step, after in itertools.pairwise(steps):
            node = self._child(node, step, isinstance(after, int), path, label, create)
        if not isinstance(node, list if isinstance(steps[-1], int) else dict):
            raise error_at(label, path, f"not a table here in {self.source}")
        return node, steps[-1]

    def _child(
        self, node: Any, step: str | int, array: bool, path: str, label: str, create: bool
    ) -> Any:
        if isinstance(step, int):
            if not isinstance(node, list) or step >= len(node):
                raise error_at(label, path, f"there is no table [{step}]")
            return node[step]
        if not isinstance(node, dict):
            raise error_at(label, path, "an array of tables; pick one with [i]")
        if step not in node:
            if not create:
                raise KeyError(step)
            node[step] = [] if array else {}
        child = node[step]
        if not isinstance(child, dict | list):
            raise error_at(label, path, f"{step!r} is not a table in {self.source}")
        return child

    def _drop_other_kinds(self, data: dict[str, Any], path: str, kind: Any) -> None:
        """After ``--set X.type=KIND``, remove X's keys from the file that KIND does not use."""
        d, owner = declaration(self.cls, path)
        if d is None or owner is None or d.field.name != "type":
            return
        table = path[: -len("type")].rstrip(".")
        parent, _ = self._parent(data, path, "", create=False)
        for e in declared(owner):
            if e.key.kinds and kind not in e.key.kinds and join(table, e.path) not in self.origins:
                parent.pop(e.path, None)

    def _drop_partner(self, data: dict[str, Any], path: str) -> None:
        """Remove the key that excludes ``path`` (see the module docstring), if from the file."""
        d, owner = declaration(self.cls, path)
        if d is None or owner is None:
            return
        names = {d.key.either} | {
            e.field.name for e in declared(owner) if e.key.either == d.field.name
        }
        table = path[: -len(d.path)].rstrip(".")
        for e in declared(owner):
            partner = join(table, e.path)
            if e.field.name in names and partner not in self.origins:
                try:
                    parent, last = self._parent(data, partner, "", create=False)
                except KeyError:
                    continue
                if isinstance(parent, dict):
                    parent.pop(last, None)
