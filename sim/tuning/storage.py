"""Where a study lives, and how several processes create it at the same moment.

- Default: Optuna's journal file (``JournalStorage(JournalFileBackend(DIR/study.journal))``): one
  file, no server, safe for several processes on one machine (or on a shared file system).
- ``sqlite:///FILE`` or ``postgresql+psycopg://USER@HOST:PORT/DB``: Optuna's ``RDBStorage``, for
  processes on several machines.

Either way the running trials send a heartbeat (:mod:`~ikservo.sim.tuning.heartbeat`), from the
moment each is asked. On PostgreSQL the first workers started together on a fresh database
all create Optuna's tables (``CREATE TABLE IF NOT EXISTS`` is not safe against a concurrent one:
the loser fails on ``pg_type``'s unique index), and all create the study and store its setup;
:func:`creating` makes them take turns under an advisory lock, so one creates and the others
find it made. The server drops the lock with the connection of a process that dies holding it.
"""

from __future__ import annotations

import json
import os
import warnings
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import BaseStorage, RetryHeartbeatStaleTrialCallback
from optuna.storages.journal import JournalFileBackend
from optuna.storages.journal._file import get_lock_file
from optuna.storages.journal._storage import JournalOperation
from optuna.trial import TrialState

from ikservo.models.errors import ConfigError, shown_path
from ikservo.sim.tuning.heartbeat import HeartbeatJournalStorage, HeartbeatRDBStorage

JOURNAL = "study.journal"  # the default storage's file name in the output folder
JOURNAL_LOCK = JOURNAL + ".lock"  # Optuna's lock beside it (a symbolic link, while held)
# Optuna releases the lock by renaming it to lock + uuid4 + ".rename", then unlinking that: a
# worker killed between the two leaves one behind (harmless to Optuna; not removed here, as a
# live worker may be between its own two steps)
JOURNAL_LOCK_RELEASED = JOURNAL_LOCK + "*.rename"
JOURNAL_FILES = (JOURNAL, JOURNAL_LOCK, JOURNAL_LOCK_RELEASED)  # the journal's entries in DIR
MAX_RETRY = 3  # a trial whose workers keep dying is queued again at most this often
RDB_SCHEMES = ("sqlite:///", "postgresql+psycopg://", "postgresql://")
LOCK_KEY = 0x696B7376  # "iksv": the high half of ikservo's PostgreSQL advisory-lock keys


class JournalFile(JournalFileBackend):
    """Optuna's journal file, synced to disk when a trial finishes (not at every operation).

    Optuna's backend calls fsync after every line (3-4 ms each here, ~18 lines per trial). A
    line written and flushed is in the operating system's cache, where every process reads it
    and a killed worker cannot take it back; fsync only guards against the machine itself going
    down. So the lines that matter after such a crash — a trial's end, the study's own records —
    are synced as Optuna syncs them, and a running trial's parameters and heartbeats are not
    (a crash of the machine loses those trials anyway).
    """

    def append_logs(self, logs: list[dict[str, Any]]) -> None:
        """Append the lines under the file lock; fsync when one of them has to survive a crash."""
        text = "\n".join(json.dumps(log, separators=(",", ":")) for log in logs) + "\n"
        with get_lock_file(self._lock), open(self._file_path, "ab") as f:
            f.write(text.encode("utf-8"))
            f.flush()
            if any(_durable(log) for log in logs):
                os.fsync(f.fileno())


def _durable(log: dict[str, Any]) -> bool:
    op = log.get("op_code")
    if op == JournalOperation.SET_TRIAL_STATE_VALUES:
        return TrialState(log["state"]).is_finished()
    return op not in (
        JournalOperation.SET_TRIAL_PARAM,
        JournalOperation.SET_TRIAL_SYSTEM_ATTR,
        JournalOperation.SET_TRIAL_USER_ATTR,
        JournalOperation.CREATE_TRIAL,
    )


def open_storage(url: str | None, folder: Path, interval: int) -> tuple[BaseStorage, str]:
    """The storage of a study, and the URL or file that names it (for optuna-dashboard).

    Args:
        url: ``sqlite:///…``, ``postgresql+psycopg://…``, or None for the journal in ``folder``.
        folder: the output folder (it exists).
        interval: heartbeat interval [s], >= 1.

    Raises:
        ConfigError: a URL of another kind, or a database that cannot be reached (one line).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        retry = RetryHeartbeatStaleTrialCallback(max_retry=MAX_RETRY)
    if url is None:
        path = folder / JOURNAL
        return HeartbeatJournalStorage(JournalFile(str(path)), interval, retry), str(path)
    if not url.startswith(RDB_SCHEMES):
        raise ConfigError(
            f"--storage {shown_path(url)}: allowed: sqlite:///FILE or "
            "postgresql+psycopg://USER@HOST:PORT/DB (default: a journal file in --out)"
        )
    try:
        with creating(url, "tables"):  # Optuna creates its tables here, when they are missing
            storage = HeartbeatRDBStorage(
                url,
                heartbeat_interval=interval,
                grace_period=2 * interval,
                heartbeat_stale_trial_callback=retry,
                engine_kwargs={"pool_pre_ping": True} if url.startswith("postgresql") else None,
            )
        storage.get_all_studies()  # reads: a file that is no database fails here, not later
    except Exception as exc:  # SQLAlchemy's errors (no driver, no server, bad credentials)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"--storage {shown_path(url)}: cannot open: {first}") from None
    return storage, url


@contextmanager
def creating(url: str | None, what: str) -> Iterator[None]:
    """Hold ikservo's advisory lock for ``what`` on a PostgreSQL database (else: nothing).

    Args:
        url: the ``--storage`` URL (None: the journal, whose lines are appended under its own
            file lock; SQLite: one writer at a time already).
        what: what is created under the lock: ``tables``, or a study's name.

    Raises:
        sqlalchemy.exc.SQLAlchemyError: the server cannot be reached.
    """
    if url is None or not url.startswith("postgresql"):
        yield
        return
    import sqlalchemy
    from sqlalchemy.pool import NullPool

    key = (LOCK_KEY << 32) | zlib.crc32(what.encode("utf-8"))  # a bigint key: < 2**63
    engine = sqlalchemy.create_engine(url, poolclass=NullPool)
    try:
        with engine.connect() as connection:  # closing it would release the lock too
            connection.execute(sqlalchemy.text("SELECT pg_advisory_lock(:key)"), {"key": key})
            try:
                yield
            finally:
                unlock = sqlalchemy.text("SELECT pg_advisory_unlock(:key)")
                connection.execute(unlock, {"key": key})
    finally:
        engine.dispose()


def storage_files(url: str | None, folder: Path) -> tuple[str, ...]:
    """The entries a storage keeps in the tuning folder (relative paths), ikservo's unlisted.

    The journal, its lock and a released lock a killed worker left (also under a database: an
    earlier run's); for ``sqlite:///FILE`` with FILE in ``folder``, the database and SQLite's
    files beside it. An entry may be a shell pattern (:func:`fnmatch.fnmatchcase`).
    """
    if url is None or not url.startswith("sqlite:///"):
        return JOURNAL_FILES
    db, root = Path(url.removeprefix("sqlite:///")).absolute(), folder.absolute()
    if not db.is_relative_to(root):
        return JOURNAL_FILES
    rel = db.relative_to(root).as_posix()
    return JOURNAL_FILES + tuple(rel + end for end in ("", "-journal", "-wal", "-shm"))


def dashboard_command(name: str) -> str:
    """The command that opens the storage in optuna-dashboard (loopback only)."""
    return f"optuna-dashboard --host 127.0.0.1 {name}"


def stored_trials(study: optuna.Study) -> dict[str, Any]:
    """The study's trial counts by state name (as the summary prints them)."""
    counts: dict[str, Any] = {s.name.lower(): 0 for s in TrialState}
    for t in study.get_trials(deepcopy=False):
        counts[t.state.name.lower()] += 1
    return counts
