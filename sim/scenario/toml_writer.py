"""Writing TOML (the standard library reads it but does not write it).

:func:`dump_toml` writes nested dicts of scalars, lists and arrays of tables, as the resolved
scenario, a gains file and the tuning outputs need.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dump_toml(data: Mapping[str, Any], prefix: str = "") -> str:
    """Write nested dicts of scalars, lists and arrays of tables as TOML."""
    scalars = {k: v for k, v in data.items() if not isinstance(v, dict) and not _is_tables(v)}
    lines = [f"{k} = {_toml_value(v)}" for k, v in scalars.items() if v is not None]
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
