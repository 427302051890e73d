"""Dotted key paths into the declared records: every leaf key, and the declaration at a path."""

from __future__ import annotations

import re
import typing
from collections.abc import Iterator

from ikservo.sim.scenario.schema import Declared, Record, declared, join, strip_none


def keys_of(cls: type[Record], where: str = "") -> Iterator[tuple[str, Declared, type[Record]]]:
    """Every leaf key a record declares, recursively: (dotted path, declaration, owning class).

    Arrays of tables appear as ``name[0]``; a dict-valued table contributes its own keys.
    """
    for d in declared(cls):
        path = join(where, d.path)
        record = d.record
        if record is None:
            yield path, d, cls
            continue
        tp = strip_none(d.type)
        index = "[0]" if typing.get_origin(tp) is tuple else ""
        yield from keys_of(record, path + index)


def declaration(cls: type[Record], path: str) -> tuple[Declared | None, type[Record] | None]:
    """The declaration at a dotted path (``[i]`` indexes ignored) and the record declaring it.

    Returns:
        ``(declaration, owner)``; ``(None, owner)`` for a group of keys such as ``ik`` (no field
        of its own); ``(None, None)`` when nothing is declared there.
    """
    path = re.sub(r"\[\d+\]", "", path)
    fields = declared(cls)
    for d in fields:
        if path == d.path:
            return d, cls
        record = d.record
        if record is not None and path.startswith(f"{d.path}."):
            return declaration(record, path[len(d.path) + 1 :])
    if any(d.path.startswith(f"{path}.") for d in fields):
        return None, cls
    return None, None
