"""The argument parser every ``ikservo`` command uses, and the number types of its options.

argparse takes a token that starts with ``-`` for an option unless it looks like a negative
number, and its rule knows only plain decimals (``-5``, ``-0.5``): ``-5e-05``, ``-1E-3`` or
``-.5e1``, which numpy and ``repr`` print, would be read as unknown options. :class:`Parser`
widens that rule to every float Python reads (and ``-inf``/``-nan``, so that their message is
ours); a real option name after the numbers still ends them. :func:`finite_float` turns a token
into a finite float or gives a one-line usage error (exit 2); :func:`require` checks its range
after parsing. Where a command writes is checked, and its files written, by
:mod:`ikservo.sim.runs.files`.
"""

from __future__ import annotations

import argparse
import gc
import math
import re
from collections.abc import Callable

from ikservo.models.errors import ConfigError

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
