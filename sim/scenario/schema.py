"""Declared records: each key's default, unit and range are written once, in one declaration.

A record is a frozen dataclass deriving from :class:`Record` whose fields are made with
:func:`key`: the field's type and default are the key's, and :class:`Key` holds the rest (unit,
range, choices, the TOML path when it is not the field's name, the ``type`` values it applies
to). :meth:`Record.__post_init__` checks and normalizes every field on construction, so a record
built in code is as valid as one read from a file. :func:`read_record` builds a record from parsed
TOML (unknown keys are refused with a did-you-mean); :func:`to_tables` writes it back.

Errors are :class:`FieldError` (a key and what is allowed); the reader prefixes them with the
table they are in and where the value came from (a file, or a ``--set`` argument). Every message
about a key has that form, ``origin: key: what is allowed``, made by :func:`error_at` (or
:func:`prefix`, its start).
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from collections.abc import Mapping
from dataclasses import MISSING, dataclass
from typing import Any, TypeVar, Union

from ikservo.models.errors import ConfigError
from ikservo.sim.scenario.values import Key, problem, shown


class ScenarioError(ConfigError):
    """Bad scenario input; the message starts with the file (or argument) and the key."""


class FieldError(ScenarioError):
    """A key of a record and what is wrong with it; :meth:`within` prefixes an outer table."""

    def __init__(self, key: str, message: str, related: tuple[str, ...] = ()) -> None:
        """Build ``key: message``; the key is a dotted TOML path (``trajectory.radius``).

        Args:
            key: the key the message is about.
            message: what is wrong and what is allowed.
            related: the other keys of a check across keys (``duration`` for a start that
                leaves no time): the message names the origin of the first one an argument set.
        """
        self.key, self.message, self.related = key, message, related
        super().__init__(f"{key}: {message}")

    def within(self, table: str) -> FieldError:
        """Return the same error with ``table`` prefixed to its key."""
        return FieldError(
            join(table, self.key), self.message, tuple(join(table, k) for k in self.related)
        )


def prefix(origin: str, key: str) -> str:
    """How a message about ``key`` starts: ``origin: key``.

    Args:
        origin: where the value came from: a file (as :func:`~ikservo.models.errors.shown_path`
            shows it) or the argument that set it (``--set ...``).
        key: the key's dotted path (``rates.servo_dt``).
    """
    return f"{origin}: {key}"


def error_at(origin: str, key: str, message: object) -> ScenarioError:
    """The error ``origin: key: message``, one line naming where, which key and what is allowed."""
    return ScenarioError(f"{prefix(origin, key)}: {message}")


def default_of(cls: type[Record], name: str) -> Any:
    """The declared default of the field ``name`` of a record class, for a record repeating it.

    Raises:
        KeyError: ``cls`` declares no such field, or it has no default.
    """
    found = next((d for d in declared(cls) if d.field.name == name), None)
    if found is None or found.default is MISSING:
        raise KeyError(f"{cls.__name__}.{name}: no such key with a default")
    return found.default


def key(default: Any = MISSING, **spec: Any) -> Any:
    """Declare one key: a dataclass field with its default and a :class:`Key` as metadata.

    Args:
        default: the default (lists and dicts are copied per instance, a record class is
            called); none: the key is required.
        **spec: the :class:`ikservo.sim.scenario.values.Key` fields (unit, bounds, choices, TOML
            path, ...).
    """
    meta = {"key": Key(**spec)}
    if isinstance(default, type):  # a record class: each instance gets its own default record
        return dataclasses.field(default_factory=default, metadata=meta)
    if isinstance(default, list | dict):
        return dataclasses.field(default_factory=lambda: _copy(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _copy(value: Any) -> Any:
    if isinstance(value, list):
        return [_copy(v) for v in value]
    return dict(value) if isinstance(value, dict) else value


def join(table: str, name: str) -> str:
    """The dotted path of ``name`` in ``table`` (``""`` is the top level)."""
    return f"{table}.{name}" if table and name else table or name


@dataclass(frozen=True)
class Declared:
    """One declared field: its dataclass field, resolved type, :class:`Key` and TOML path."""

    field: dataclasses.Field[Any]
    type: Any
    key: Key
    path: str

    @property
    def default(self) -> Any:
        """The default value (a fresh copy), or MISSING when the key is required."""
        f = self.field
        if f.default_factory is not MISSING:
            return f.default_factory()
        return f.default

    @property
    def record(self) -> type[Record] | None:
        """The record class of a sub-table or of an array of tables, else None."""
        tp = strip_none(self.type)
        inner = typing.get_args(tp)[0] if typing.get_origin(tp) is tuple else tp
        return inner if isinstance(inner, type) and issubclass(inner, Record) else self.key.table

    @property
    def is_table(self) -> bool:
        """The key holds a table or an array of tables (``--set KEY=false`` removes it)."""
        return self.record is not None


_DECLARED: dict[type, tuple[Declared, ...]] = {}


def declared(cls: type[Record]) -> tuple[Declared, ...]:
    """The declared fields of a record class, in declaration order.

    Fields made without :func:`key` (a record's source file, say) are not TOML keys.
    """
    if cls not in _DECLARED:
        hints = typing.get_type_hints(cls)
        _DECLARED[cls] = tuple(
            Declared(f, hints[f.name], f.metadata["key"], f.metadata["key"].path or f.name)
            for f in dataclasses.fields(cls)  # type: ignore[arg-type]
            if "key" in f.metadata
        )
    return _DECLARED[cls]


R = TypeVar("R", bound="Record")


class Record:
    """Base of the declared records: every field is checked and normalized on construction."""

    def __post_init__(self) -> None:
        """Check each declared field against its declaration, then the cross-key rules.

        Raises:
            FieldError: naming the key (its TOML path within this record).
        """
        fields = declared(type(self))
        by_name = {d.field.name: d for d in fields}
        kind = getattr(self, "type", None)
        for d in fields:
            value = getattr(self, d.field.name)
            other = by_name.get(d.key.either or "")
            if value is None and other is not None and getattr(self, other.field.name) is None:
                value = d.key.fallback
            object.__setattr__(self, d.field.name, _check(value, d.type, d.key, d.path))
        for d in fields:
            value, other = getattr(self, d.field.name), by_name.get(d.key.either or "")
            if other is not None and value is not None and getattr(self, other.field.name):
                raise FieldError(d.path, f"give either {other.path} or {d.path}, not both")
            if kind is not None and d.key.kinds and kind not in d.key.kinds and value != d.default:
                uses = ", ".join(e.path for e in fields if not e.key.kinds or kind in e.key.kinds)
                raise FieldError(d.path, f"not a key of a {kind} (its keys: {uses})")
            if value is None and kind in d.key.required_for:
                raise FieldError(d.path, f"required for a {kind}")
        self.check()

    def check(self) -> None:
        """Cross-key rules of a record (override; raise :class:`FieldError`)."""


def strip_none(tp: Any) -> Any:
    """``X`` of an ``X | None`` annotation (any other annotation as it is)."""
    if typing.get_origin(tp) in (Union, types.UnionType):
        rest = [a for a in typing.get_args(tp) if a is not type(None)]
        return rest[0] if len(rest) == 1 else Union[tuple(rest)]  # noqa: UP007
    return tp


def _check(value: Any, tp: Any, spec: Key, path: str) -> Any:
    """Return ``value`` checked against type ``tp`` and ``spec`` (ints become floats etc.)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        if value is None:
            raise FieldError(path, "missing (required)")
        options = [a for a in args if a is not type(None)]
        if len(options) == 2 and float in options:  # a number, or one per joint
            listed = isinstance(value, list | tuple)
            tp = next(a for a in options if (a is float) != listed)
            return _check(value, tp, spec, path)
        return _check(value, options[0], spec, path)
    if value is None or value is MISSING:
        raise FieldError(path, "missing (required)")
    if spec.table is not None:
        if isinstance(value, spec.table):
            return dataclasses.asdict(value)
        return dataclasses.asdict(read_record(spec.table, _table(value, path), path))
    if isinstance(tp, type) and issubclass(tp, Record):
        if not isinstance(value, tp):
            raise FieldError(path, f"must be a table ([{path}]), got {shown(value)}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple) or not all(isinstance(v, args[0]) for v in value):
            raise FieldError(path, f"must be an array of tables ([[{path}]])")
        return tuple(value)
    message = problem(value, tp, spec)
    if message is not None:
        raise FieldError(path, message)
    if tp is float:
        return float(value)
    if origin is list:  # numbers, or rows of numbers
        return [[float(x) for x in v] if isinstance(v, list | tuple) else float(v) for v in value]
    return value


def _table(value: Any, path: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise FieldError(path, f"must be a table ([{path}]), got {shown(value)}")
    return value


def read_record(cls: type[R], data: Mapping[str, Any], where: str = "", **extra: Any) -> R:
    """Build a ``cls`` from a parsed TOML table, refusing keys it does not declare.

    Args:
        cls: the record class.
        data: the parsed table.
        where: the table's dotted path, for messages (``""`` at the top level).
        **extra: fields that are not TOML keys (e.g. the source file).

    Raises:
        FieldError: with the key's full dotted path.
    """
    fields = declared(cls)
    _refuse_unknown(data, [d.path for d in fields], where)
    kwargs: dict[str, Any] = {}
    for d in fields:
        found, value = _lookup(data, d.path)
        sub = join(where, d.path)
        record = d.record if d.key.table is None else None
        if record is not None and typing.get_origin(strip_none(d.type)) is tuple:
            if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                if found:
                    raise FieldError(sub, f"must be an array of tables ([[{sub}]])")
                value = []
            value = tuple(read_record(record, v, f"{sub}[{i}]") for i, v in enumerate(value))
            found = True
        elif record is not None:
            value, found = read_record(record, _table(value, sub) if found else {}, sub), True
        if found:
            kwargs[d.field.name] = value
        elif d.default is MISSING:
            raise FieldError(sub, "missing (required)")
    try:
        return cls(**kwargs, **extra)
    except FieldError as exc:
        raise exc.within(where) from None


def _lookup(data: Mapping[str, Any], path: str) -> tuple[bool, Any]:
    node: Any = data
    for part in path.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False, None
        node = node[part]
    return True, node


def _refuse_unknown(data: Mapping[str, Any], paths: list[str], where: str) -> None:
    """Refuse keys of ``data`` (and of its path groups such as ``[ik]``) that are not declared."""
    groups = {p.split(".")[0] for p in paths}
    for name, value in data.items():
        if name not in groups:
            raise _unknown(join(where, name), name, sorted(groups))
        inner = sorted(p.split(".", 1)[1] for p in paths if p.startswith(f"{name}."))
        if inner:
            group = join(where, name)
            for sub in _table(value, group):
                if sub not in inner:
                    raise _unknown(join(group, sub), sub, inner)


def _unknown(path: str, name: str, allowed: list[str]) -> FieldError:
    close = difflib.get_close_matches(name, allowed, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return FieldError(path, f"unknown key{hint}; allowed: {', '.join(allowed)}")


def to_tables(record: Record) -> dict[str, Any]:
    """Return a record as TOML tables: every declared key that applies, defaults included."""
    out: dict[str, Any] = {}
    kind = getattr(record, "type", None)
    for d in declared(type(record)):
        value = getattr(record, d.field.name)
        if (
            value is None
            or value == ()
            or (kind is not None and d.key.kinds and kind not in d.key.kinds)
        ):
            continue
        if isinstance(value, Record):
            value = to_tables(value)
        elif isinstance(value, tuple):
            value = [to_tables(v) for v in value]
        node = out
        *groups, name = d.path.split(".")
        for g in groups:
            node = node.setdefault(g, {})
        node[name] = value
    return out
