"""Warnings during ``tune``: kept off the terminal, and listed in the folder's ``warnings.log``.

Optuna warns on every database storage with a heartbeat (an ``ExperimentalWarning``, two lines
before the command's own), and its logger and the libraries under it (SQLAlchemy, matplotlib,
numpy) can print more; none of it is the user's to act on, and it broke the rule of one line per
refusal. :class:`KeptWarnings` takes over both mechanisms for the length of a ``with`` block: the
:mod:`warnings` module (every category, each message counted once per text) and the ``optuna``
logger's records of level WARNING and up. ``tune`` writes what was kept to ``warnings.log`` with
its outputs; a refused command drops it with the rest.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

LOG = "warnings.log"  # in the tuning folder, when something was kept


class KeptWarnings:
    """The warnings and Optuna log records of a block, each with how often it came."""

    def __init__(self) -> None:
        """Keep nothing yet."""
        self.counts: dict[str, int] = {}

    def lines(self) -> list[str]:
        """One line per distinct warning: ``N× Category: message (file:line)``."""
        return [f"{n}x {text}" for text, n in self.counts.items()]

    def keep(self, text: str) -> None:
        """Count one warning (its first line)."""
        first = (text.strip().splitlines() or [""])[0][:300]
        self.counts[first] = self.counts.get(first, 0) + 1

    def _show(
        self,
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        self.keep(f"{category.__name__}: {message} ({Path(filename).name}:{lineno})")

    @contextmanager
    def keeping(self) -> Iterator[KeptWarnings]:
        """Route warnings and the ``optuna`` logger's records here inside the block."""
        logger = logging.getLogger("optuna")
        handler = _Handler(self)
        saved = logger.handlers[:], logger.propagate, logger.level
        with warnings.catch_warnings():
            warnings.simplefilter("default")  # each once per place, as Python shows them
            warnings.showwarning = self._show
            logger.handlers[:] = [handler]
            logger.propagate = False
            logger.setLevel(logging.WARNING)
            try:
                yield self
            finally:
                logger.handlers[:], logger.propagate = saved[0], saved[1]
                logger.setLevel(saved[2])


class _Handler(logging.Handler):
    def __init__(self, kept: KeptWarnings) -> None:
        super().__init__(logging.WARNING)
        self.kept = kept

    def emit(self, record: logging.LogRecord) -> None:
        self.kept.keep(f"{record.name} {record.levelname}: {record.getMessage()}")
