"""The argument parser every ``ikservo`` command uses, and the number types of its options.

argparse takes a token that starts with ``-`` for an option unless it looks like a negative
number, and its rule knows only plain decimals (``-5``, ``-0.5``): ``-5e-05``, ``-1E-3`` or
``-.5e1``, which numpy and ``repr`` print, would be read as unknown options. :class:`Parser`
widens that rule to every float Python reads (and ``-inf``/``-nan``, so that their message is
ours); a real option name after the numbers still ends them. :func:`finite_float` turns a token
into a finite float or gives a one-line usage error (exit 2); :func:`require` checks its range
after parsing. :func:`output_file` and :func:`output_folder` check where a command will write
before it does any work, and :func:`write_text_atomic` writes a file whole or not at all.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import re
from collections.abc import Callable
from pathlib import Path

from ikservo.models.errors import ConfigError, checked_path, shown_path

EXIT_USAGE = 2

# A negative float as float() reads it: digits (with underscores), a point, an exponent; or inf/nan.
NEGATIVE_NUMBER = re.compile(
    r"^-(?:(?:\d[\d_]*(?:\.[\d_]*)?|\.\d[\d_]*)(?:e[-+]?\d[\d_]*)?|inf|infinity|nan)$",
    re.IGNORECASE,
)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose negative numbers may be in any float notation.

    Usage errors print one line and exit 2 (argparse's code, kept explicit).
    """

    def __init__(self, *args: object, **kwargs: object) -> None:
        """Build the parser; see :class:`argparse.ArgumentParser`."""
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print one line and exit 2."""
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def collect_from_now() -> None:
    """Turn the cyclic garbage collector back on, past the objects that exist now.

    For a command that runs for long, once its imports are done: ``ikservo.sim.cli.main`` runs
    commands with the collector off, and the imported objects are frozen (never walked again).
    """
    gc.freeze()
    gc.enable()


def version_action(version: Callable[[], str]) -> type[argparse.Action]:
    """A ``--version`` action that calls ``version()`` only when the option is given.

    argparse's own ``action="version"`` takes the string up front, and looking the version up
    (importlib.metadata) costs every command about 20 ms.
    """

    class VersionAction(argparse.Action):
        def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
            print(f"{parser.prog} {version()}")
            parser.exit()

    return VersionAction


def finite_float(text: str) -> float:
    """Return ``text`` as a finite float (argparse ``type=``).

    Raises:
        argparse.ArgumentTypeError: not a number, or NaN or infinite.
    """
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def require(
    option: str, value: float, *, gt: float | None = None, ge: float | None = None
) -> float:
    """Return an option's value once it is within its range (a check after parsing).

    Raises:
        ConfigError: ``option: must be > gt (or >= ge), got value``.
    """
    if (gt is not None and not value > gt) or (ge is not None and not value >= ge):
        bound = f"> {gt:g}" if gt is not None else f">= {ge:g}"
        raise ConfigError(f"{option}: must be {bound}, got {value:g}")
    return value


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
