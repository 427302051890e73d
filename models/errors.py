"""The project's one error base class and its user-facing kinds.

Every error that a user's input can cause derives from :class:`IkservoError`; the CLI turns it into
one line on stderr and exit code 2. Each kind also derives from the matching built-in error, so
callers that catch ``ValueError`` or ``KeyError`` keep working (as python-control does). The file
helpers at the end are the one place where a path a user gives is checked and where the OS and
decode errors of a read become that one line.
"""

from __future__ import annotations

import difflib
import os
import re
from collections.abc import Iterable
from pathlib import Path


class IkservoError(Exception):
    """Base class of every error raised for bad input or an impossible request.

    Attributes:
        exit_code: the CLI's exit code for it: 2 (bad input) unless a kind says otherwise.
    """

    exit_code = 2


class ConfigError(IkservoError, ValueError):
    """A value is malformed, of the wrong shape, or outside what is allowed."""


class UnknownNameError(IkservoError, KeyError):
    """A name (model, site, joint, scenario) does not exist; the message lists the valid names."""

    def __init__(self, kind: str, name: str, available: Iterable[str]) -> None:
        """Build the message.

        Args:
            kind: what was looked up, e.g. ``"model"`` or ``"site"``.
            name: the name that was asked for.
            available: the names that exist.
        """
        names = sorted(available)
        close = difflib.get_close_matches(name, names, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        self.kind, self.name, self.available = kind, name, tuple(names)
        super().__init__(f"unknown {kind} {name!r}{hint}; available: {', '.join(names) or 'none'}")

    def __str__(self) -> str:
        """Return the message without KeyError's quoting."""
        return str(self.args[0])


# Names: a user's string that becomes a file or folder name (a scenario's ``name``, a study's).
SAFE_NAME = r"[A-Za-z0-9][A-Za-z0-9_.-]*"  # no separator, no leading dot: never leaves its folder
SAFE_NAME_CHARS = 64


def name_problem(text: object) -> str | None:
    """What makes ``text`` unsafe as a file or folder name, or None when it is a safe name.

    A safe name is letters, digits, ``_``, ``-`` and ``.`` (not first), at most
    :data:`SAFE_NAME_CHARS` characters: it names one entry of the folder it is joined to.
    """
    if isinstance(text, str) and len(text) <= SAFE_NAME_CHARS and re.fullmatch(SAFE_NAME, text):
        return None
    return (
        f"{shown_path(repr(text), 60)} is not a safe name: use letters, digits, '_', '-' and '.' "
        f"(not first), at most {SAFE_NAME_CHARS} characters"
    )


def safe_name(text: str, what: str) -> str:
    """Return ``text`` once :func:`name_problem` finds nothing.

    Args:
        text: the name as given.
        what: where it came from (``"--study"``), named in the message.

    Raises:
        ConfigError: ``what: problem``.
    """
    problem = name_problem(text)
    if problem is not None:
        raise ConfigError(f"{what}: {problem}")
    return text


# Files: every path a user gives is checked here, and every read turns OS and decode errors into
# one line naming the file.
MAX_PATH_BYTES, MAX_NAME_BYTES = 4096, 255  # Linux's PATH_MAX and NAME_MAX


def shown_path(path: str | os.PathLike[str], limit: int = 120) -> str:
    """A path as one printable line: control characters escaped, cut to about ``limit``."""
    text = os.fspath(path)
    if any(ord(c) < 32 or ord(c) == 127 for c in text):
        text = repr(text)[1:-1]
    return text if len(text) <= limit else text[: limit - 3] + "..."


def path_problem(path: str | os.PathLike[str]) -> str | None:
    """What makes ``path`` unusable as a file name (a NUL, too long), or None when it is fine."""
    raw = os.fsencode(path)
    if b"\0" in raw:
        return "a path cannot hold a NUL character"
    if not raw:
        return "an empty path"
    if len(raw) > MAX_PATH_BYTES or any(len(part) > MAX_NAME_BYTES for part in raw.split(b"/")):
        return f"too long (at most {MAX_PATH_BYTES} bytes, {MAX_NAME_BYTES} per name)"
    return None


def checked_path(path: str | os.PathLike[str], what: str = "") -> Path:
    """Return ``path`` as a :class:`~pathlib.Path` once :func:`path_problem` finds nothing.

    Args:
        path: the path as given.
        what: the option it came from (``"--out"``), named in the message.

    Raises:
        ConfigError: ``[what ]path: problem``.
    """
    problem = path_problem(path)
    if problem is not None:
        raise ConfigError(f"{what + ' ' if what else ''}{shown_path(path)}: {problem}")
    return Path(path)


def read_bytes(path: str | os.PathLike[str]) -> bytes:
    """Read a file whole.

    Raises:
        ConfigError: ``path: cannot read (reason)`` for any OS error, or a bad path.
    """
    p = checked_path(path)
    try:
        return p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{shown_path(p)}: cannot read ({exc.strerror or exc})") from None


def read_text(path: str | os.PathLike[str]) -> str:
    """Read a UTF-8 text file whole.

    Raises:
        ConfigError: as :func:`read_bytes`, or ``path: not UTF-8 text (line, column)``.
    """
    data = read_bytes(path)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ConfigError(
            f"{shown_path(path)}: not UTF-8 text (byte 0x{data[exc.start]:02x} at line {line}, "
            f"column {column}); save it as UTF-8"
        ) from None
