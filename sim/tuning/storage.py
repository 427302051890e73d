"""Where a study lives, and the heartbeat that finds the trials of dead workers.

- Default: Optuna's journal file (``JournalStorage(JournalFileBackend(DIR/study.journal))``): one
  file, no server, safe for several processes on one machine (or on a shared file system).
- ``sqlite:///FILE`` or ``postgresql+psycopg://USER@HOST:PORT/DB``: Optuna's ``RDBStorage``, for
  processes on several machines.

Either way the running trials send a heartbeat every ``interval`` seconds, and before each batch a
worker fails the trials whose heartbeat is older than the grace period (twice the interval), which
Optuna's ``RetryHeartbeatStaleTrialCallback`` then queues again with the same parameters (a
WAITING trial, which the next ``ask`` takes). ``RDBStorage`` has this built in; the journal does
not, so :class:`HeartbeatJournalStorage` adds Optuna's heartbeat interface to it, keeping each
beat as a trial system attribute (a line in the journal; UNIX time of the worker's clock).
Optuna's ``optimize`` beats from a thread per trial; with ask-and-tell :class:`Heartbeat` does it
for every trial of a batch.
"""

from __future__ import annotations

import json
import os
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import BaseStorage, JournalStorage, RetryHeartbeatStaleTrialCallback
from optuna.storages._heartbeat import BaseHeartbeat
from optuna.storages.journal import JournalFileBackend
from optuna.storages.journal._file import get_lock_file
from optuna.storages.journal._storage import JournalOperation
from optuna.trial import FrozenTrial, TrialState

from ikservo.models.errors import ConfigError, shown_path
from ikservo.sim.tuning.journal_check import DAMAGED

JOURNAL = "study.journal"  # the default storage's file name in the output folder
JOURNAL_LOCK = JOURNAL + ".lock"  # Optuna's lock beside it (a symbolic link, while held)
BEAT = "heartbeat_unix_s"  # the journal's heartbeat, a trial system attribute
MAX_RETRY = 3  # a trial whose workers keep dying is queued again at most this often
RDB_SCHEMES = ("sqlite:///", "postgresql+psycopg://", "postgresql://")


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


class HeartbeatJournalStorage(JournalStorage, BaseHeartbeat):
    """Optuna's journal storage with Optuna's heartbeat interface (see the module docstring).

    Args:
        path: the journal file.
        interval: seconds between beats.
        callback: what to do with a trial failed for its stale heartbeat.
    """

    def __init__(
        self,
        path: str,
        interval: int,
        callback: Callable[[optuna.Study, FrozenTrial], None] | None = None,
    ) -> None:
        """Open (or create) the journal.

        Raises:
            ConfigError: ``FILE: line N: …``, a line Optuna cannot replay.
        """
        self._interval, self._callback = interval, callback
        try:
            super().__init__(JournalFile(path))
        except (KeyError, ValueError, TypeError, IndexError, AttributeError, AssertionError) as exc:
            line = self._replay_result.log_number_read  # counted before the line is applied
            why = (str(exc).strip().splitlines() or [""])[0][:80]
            raise ConfigError(
                f"{shown_path(path)}: line {line}: not a record Optuna can replay "
                f"({type(exc).__name__}: {why}); {DAMAGED}"
            ) from None

    def record_heartbeat(self, trial_id: int) -> None:
        """Record that the trial's worker is alive now."""
        self.set_trial_system_attr(trial_id, BEAT, time.time())

    def _get_stale_trial_ids(self, study_id: int) -> list[int]:
        """The running trials whose last beat (or start) is older than the grace period."""
        now = time.time()
        stale = []
        for t in self.get_all_trials(study_id, deepcopy=False, states=(TrialState.RUNNING,)):
            started = t.datetime_start.timestamp() if t.datetime_start else 0.0
            last = max(float(t.system_attrs.get(BEAT, 0.0)), started)  # a retried trial's old
            if now - last > 2 * self._interval:  # beat is older than its new start
                stale.append(t._trial_id)
        return stale

    def get_heartbeat_interval(self) -> int:
        """Seconds between beats."""
        return self._interval

    def get_heartbeat_stale_trial_callback(
        self,
    ) -> Callable[[optuna.Study, FrozenTrial], None] | None:
        """The callback for a trial failed by its stale heartbeat."""
        return self._callback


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
        return HeartbeatJournalStorage(str(path), interval, retry), str(path)
    if not url.startswith(RDB_SCHEMES):
        raise ConfigError(
            f"--storage {shown_path(url)}: allowed: sqlite:///FILE or "
            "postgresql+psycopg://USER@HOST:PORT/DB (default: a journal file in --out)"
        )
    try:
        storage = optuna.storages.RDBStorage(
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


def storage_files(url: str | None, folder: Path) -> tuple[str, ...]:
    """The entries a storage keeps in the tuning folder (relative paths), ikservo's unlisted.

    The journal and its lock (also under a database: an earlier run's); for ``sqlite:///FILE``
    with FILE in ``folder``, the database and SQLite's files beside it.
    """
    journal = (JOURNAL, JOURNAL_LOCK)
    if url is None or not url.startswith("sqlite:///"):
        return journal
    db, root = Path(url.removeprefix("sqlite:///")).absolute(), folder.absolute()
    if not db.is_relative_to(root):
        return journal
    rel = db.relative_to(root).as_posix()
    return journal + tuple(rel + end for end in ("", "-journal", "-wal", "-shm"))


def dashboard_command(name: str) -> str:
    """The command that opens the storage in optuna-dashboard (loopback only)."""
    return f"optuna-dashboard --host 127.0.0.1 {name}"


class Heartbeat:
    """Beats for the running trials of a batch from a thread, every ``interval`` seconds.

    Use :meth:`running` around a batch; a trial leaves the set before it is told (so no beat
    lands on a finished trial).
    """

    def __init__(self, storage: BaseStorage, interval: float) -> None:
        """Start nothing yet: the thread runs inside :meth:`running`."""
        self.storage, self.interval = storage, interval
        self._ids: set[int] = set()
        self._lock = threading.Lock()

    @contextmanager
    def running(self, trial_ids: list[int]) -> Iterator[None]:
        """Beat for these trials until the block ends."""
        enabled = isinstance(self.storage, BaseHeartbeat)
        with self._lock:
            self._ids = set(trial_ids)
        stop = threading.Event()
        thread = threading.Thread(target=self._beat, args=(stop,), daemon=True, name="heartbeat")
        if enabled:
            thread.start()
        try:
            yield
        finally:
            stop.set()
            if enabled:
                thread.join()

    def done(self, trial_id: int) -> None:
        """Stop beating for a trial (call before telling it)."""
        with self._lock:
            self._ids.discard(trial_id)

    def _beat(self, stop: threading.Event) -> None:
        assert isinstance(self.storage, BaseHeartbeat)
        while True:
            with self._lock:
                ids = sorted(self._ids)
                for trial_id in ids:
                    with suppress(Exception):  # a lost beat: the next interval's comes
                        self.storage.record_heartbeat(trial_id)
            if stop.wait(self.interval):
                return


def stored_trials(study: optuna.Study) -> dict[str, Any]:
    """The study's trial counts by state name (as the summary prints them)."""
    counts: dict[str, Any] = {s.name.lower(): 0 for s in TrialState}
    for t in study.get_trials(deepcopy=False):
        counts[t.state.name.lower()] += 1
    return counts
