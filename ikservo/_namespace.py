"""The guard that keeps each of ikservo's folders importable under one name only."""

from __future__ import annotations


def check_name(name: str, expected: str) -> None:
    """Refuse a package imported under another name than its own.

    From the repository's root, ``sim/`` (say) is also importable as plain ``sim``: its modules
    would then load twice, as ``sim.*`` and as ``ikservo.sim.*``, with two copies of every class and
    constant. Each folder's ``__init__`` calls this first.

    Args:
        name: the package's ``__name__`` as imported.
        expected: its one name, e.g. ``"ikservo.sim"``.

    Raises:
        ImportError: ``name`` is not ``expected``.
    """
    if name != expected:
        raise ImportError(
            f"this folder is the package {expected}: import {expected}, not {name} "
            "(install ikservo, or put the folder that holds ikservo/ on sys.path)"
        )
