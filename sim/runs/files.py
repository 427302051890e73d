"""Where a command writes, checked before it does any work, and files written whole.

:func:`output_file` and :func:`output_folder` check a destination the user named (by its option,
e.g. ``--out``) before anything is computed, so that a bad path costs nothing;
:func:`write_text_atomic` writes a file whole or not at all; :func:`cache_folder` is where caches
that outlive a run go. Run folders, which replace earlier
runs, have their own rules (:mod:`ikservo.sim.runs.output`).
"""

from __future__ import annotations

import os
from pathlib import Path

from ikservo.models.errors import ConfigError, checked_path, shown_path


def output_file(text: str, option: str) -> Path:
    """Check an output file before any work is done: a usable path in an existing folder.

    Raises:
        ConfigError: naming ``option``: a bad path, a folder in its place, or no folder to
            hold it.
    """
    path = checked_path(text, option)
    if path.is_dir():
        raise ConfigError(f"{option} {shown_path(path)}: is a folder; give a file name")
    parent = path.parent
    if not parent.is_dir():
        why = "is not a folder" if parent.exists() else "does not exist"
        raise ConfigError(f"{option} {shown_path(path)}: the folder {shown_path(parent)} {why}")
    if not os.access(parent, os.W_OK):
        raise ConfigError(f"{option} {shown_path(path)}: cannot write in {shown_path(parent)}")
    return path


def output_folder(text: str | Path, option: str) -> Path:
    """Check an output folder before any work is done.

    It may be absent (it will be made) or a folder, under an existing folder that can be written.

    Raises:
        ConfigError: naming ``option``: a bad path, a file in its place or above it, or no
            permission to write.
    """
    path = checked_path(text, option)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {shown_path(path)}: exists and is not a folder")
    above = path
    while not above.exists() and above != above.parent:
        above = above.parent
    if not above.is_dir():
        raise ConfigError(f"{option} {shown_path(path)}: {shown_path(above)} is not a folder")
    if not os.access(above, os.W_OK):
        raise ConfigError(f"{option} {shown_path(path)}: cannot write in {shown_path(above)}")
    return path


def write_text_atomic(path: Path, text: str) -> None:
    """Write a file whole or not at all (a temporary file beside it, then renamed).

    Raises:
        ConfigError: the OS refused (full disk, permissions), naming the file.
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ConfigError(f"{shown_path(path)}: cannot write ({exc.strerror or exc})") from None


def cache_folder() -> Path:
    """``$XDG_CACHE_HOME/ikservo``, by default ``~/.cache/ikservo``: caches that outlive a run."""
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(root) / "ikservo"
