"""A study journal's damage, found before it is opened: a crash's cut last line, or worse.

Optuna writes each journal line whole, newline included, under its file lock; a crash (or a
full disk) can leave the last line cut short, and Optuna then appends the next record to that
fragment, which breaks the journal for good. :func:`journal_damage` reads the file line by line
before anything opens it: a cut last line is reported (and :func:`repair_journal` cuts it off,
under Optuna's lock, once every other input has been checked); any other line that is not UTF-8,
not JSON or not an Optuna record is one line naming the file and the line.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from optuna.storages.journal._file import JournalFileSymlinkLock, get_lock_file

from ikservo.models.errors import ConfigError, read_bytes, shown_path

DAMAGED = "the study journal is damaged (move it away to start the study anew)"


def journal_damage(path: Path) -> int | None:
    """Check a study journal line by line, reading only.

    Returns:
        the bytes to keep when the last line was cut short (what a crash leaves: Optuna writes
        each line whole, newline included), or None when the file is whole or absent.

    Raises:
        ConfigError: ``FILE: line N: why``: a line in the middle, or a whole last line, that is
            not UTF-8, not JSON or not an Optuna journal record.
    """
    if not os.path.lexists(path):
        return None
    data = read_bytes(path)
    lines = data.split(b"\n")
    tail = lines.pop()  # after the last newline: empty, or a line cut short
    for number, line in enumerate(lines, 1):
        if why := _record_problem(line):
            raise ConfigError(f"{shown_path(path)}: line {number}: {why}; {DAMAGED}")
    if not tail:
        return None
    if not _cut_record(tail):
        why = "not the start of an Optuna journal record, and no newline"
        raise ConfigError(f"{shown_path(path)}: line {len(lines) + 1}: {why}; {DAMAGED}")
    return len(data) - len(tail)


_START = b'{"op_code":'  # how every line Optuna writes begins (json.dumps, op_code first)


def _cut_record(tail: bytes) -> bool:
    """Whether ``tail`` can be a record cut short: its start, UTF-8 up to a cut character."""
    if not (tail.startswith(_START) or _START.startswith(tail)):
        return False
    try:
        tail.decode("utf-8")
    except UnicodeDecodeError as exc:
        return exc.reason == "unexpected end of data"
    return True


def _record_problem(line: bytes) -> str | None:
    try:
        record = json.loads(line.decode("utf-8"))
    except UnicodeDecodeError:
        return "not UTF-8 text"
    except ValueError:
        return "not a JSON record"
    if not isinstance(record, dict) or type(record.get("op_code")) is not int:
        return "not an Optuna journal record (no op_code)"
    return None


def repair_journal(path: Path) -> str | None:
    """Cut a journal's last line when a crash left it unfinished (under Optuna's file lock).

    Returns:
        the line to say, or None when nothing was cut.
    """
    if journal_damage(path) is None:  # the usual case: whole
        return None
    with get_lock_file(JournalFileSymlinkLock(str(path))):  # no writer is midway now
        keep = journal_damage(path)
        if keep is None:
            return None
        cut = path.stat().st_size - keep
        os.truncate(path, keep)
    where = shown_path(path)
    return f"recovered {where}: removed its last line ({cut} bytes), cut short by a crash"
