"""The heartbeat that finds the trials of dead workers, from the moment a trial is asked.

A worker beats for its running trials every ``interval`` seconds; before each batch a worker
fails the trials whose last beat is older than the grace period (twice the interval), and
Optuna's ``RetryHeartbeatStaleTrialCallback`` queues each again with the parameters it had (a
WAITING trial, which the next ``ask`` takes first).

From the ask on: ``study.ask`` creates the trial (RUNNING) and only then samples its parameters,
and Optuna's own ``optimize`` beats once ``ask`` has returned, so a worker killed inside the ask
left a trial with no beat that nobody ever failed. Here the storage itself records the first beat
as it creates a RUNNING trial or takes a WAITING one (:class:`BeatFromTheAsk`) and hands the
trial to this process's :class:`Heartbeat`, whose thread beats for it from then on. A kill can
still land between the trial's creation and that first beat (one storage call apart); a trial
RUNNING with no beat at all is failed too: the journal counts from the trial's start, a database
from when this worker first saw it without a beat (no clock of another machine involved).

``RDBStorage`` has the heartbeat built in (:class:`HeartbeatRDBStorage` adds the above); the
journal does not, so :class:`HeartbeatJournalStorage` adds Optuna's heartbeat interface to it,
keeping each beat as a trial system attribute (a line in the journal; UNIX time of the worker's
clock). Optuna's ``optimize`` beats from a thread per trial; with ask-and-tell :class:`Heartbeat`
does it for every trial of a batch.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from typing import Any

import optuna
from optuna.storages import BaseStorage, JournalStorage, RDBStorage
from optuna.storages._heartbeat import BaseHeartbeat
from optuna.storages.journal import JournalFileBackend
from optuna.trial import FrozenTrial, TrialState

from ikservo.models.errors import ConfigError, shown_path
from ikservo.sim.tuning.journal_check import DAMAGED

BEAT = "heartbeat_unix_s"  # the journal's heartbeat, a trial system attribute
StaleCallback = Callable[[optuna.Study, FrozenTrial], None]


class BeatFromTheAsk(BaseStorage, BaseHeartbeat):
    """A storage that beats for a trial as it makes it RUNNING, and says so to a listener.

    Its subclasses call :meth:`_started` where they create a RUNNING trial; a WAITING trial
    made RUNNING (by ``ask``) is handled here.

    Attributes:
        on_running: called with the id of each trial this process made RUNNING (after its
            first beat); :class:`Heartbeat` sets it to beat on from its thread.
    """

    on_running: Callable[[int], None] | None = None

    def _started(self, trial_id: int) -> None:
        self.record_heartbeat(trial_id)
        if self.on_running is not None:
            self.on_running(trial_id)

    def set_trial_state_values(
        self, trial_id: int, state: TrialState, values: Sequence[float] | None = None
    ) -> bool:
        """Set a trial's state (Optuna's); one taken from WAITING gets its first beat at once."""
        # a mixin: super() is the concrete storage after it (the journal or the database)
        set_state = super().set_trial_state_values  # type: ignore[safe-super]
        changed = bool(set_state(trial_id, state, values))
        if changed and state == TrialState.RUNNING:
            self._started(trial_id)
        return changed


class HeartbeatJournalStorage(BeatFromTheAsk, JournalStorage):
    """Optuna's journal storage with Optuna's heartbeat interface (see the module docstring).

    Args:
        backend: the journal file (:class:`~.storage.JournalFile`).
        interval: seconds between beats.
        callback: what to do with a trial failed for its stale heartbeat.
    """

    def __init__(
        self, backend: JournalFileBackend, interval: int, callback: StaleCallback | None = None
    ) -> None:
        """Open (or create) the journal.

        Raises:
            ConfigError: ``FILE: line N: …``, a line Optuna cannot replay.
        """
        self._interval, self._callback = interval, callback
        try:
            super().__init__(backend)
        except (KeyError, ValueError, TypeError, IndexError, AttributeError, AssertionError) as exc:
            line = self._replay_result.log_number_read  # counted before the line is applied
            why = (str(exc).strip().splitlines() or [""])[0][:80]
            raise ConfigError(
                f"{shown_path(backend._file_path)}: line {line}: not a record Optuna can replay "
                f"({type(exc).__name__}: {why}); {DAMAGED}"
            ) from None

    def create_new_trial(self, study_id: int, template_trial: FrozenTrial | None = None) -> int:
        """Create a trial (Optuna's); a RUNNING one gets its first beat at once."""
        trial_id = super().create_new_trial(study_id, template_trial)
        if template_trial is None or template_trial.state == TrialState.RUNNING:
            self._started(trial_id)
        return trial_id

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

    def get_heartbeat_stale_trial_callback(self) -> StaleCallback | None:
        """The callback for a trial failed by its stale heartbeat."""
        return self._callback


class HeartbeatRDBStorage(BeatFromTheAsk, RDBStorage):
    """Optuna's ``RDBStorage`` (same arguments), beating from the ask (see the module docstring).

    Optuna wraps an ``RDBStorage`` in its cache, which creates trials through the private
    ``_create_new_trial``: that is the one overridden here.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """Open the database (Optuna's); no trial seen without a beat yet."""
        super().__init__(*args, **kwargs)
        self._unbeaten: dict[int, float] = {}  # trial id -> first seen with no beat (monotonic)

    def _create_new_trial(
        self, study_id: int, template_trial: FrozenTrial | None = None
    ) -> FrozenTrial:
        """Create a trial (Optuna's); a RUNNING one gets its first beat at once."""
        trial = super()._create_new_trial(study_id, template_trial)
        if trial.state == TrialState.RUNNING:
            self._started(trial._trial_id)
        return trial

    def _get_stale_trial_ids(self, study_id: int) -> list[int]:
        """Optuna's stale trials, and those seen RUNNING with no beat for the grace period."""
        from optuna.storages._rdb import models  # SQLAlchemy: 0.3 s a journal study never needs
        from optuna.storages._rdb.storage import _create_scoped_session

        stale = super()._get_stale_trial_ids(study_id)
        with _create_scoped_session(self.scoped_session, True) as session:
            rows = (
                session.query(models.TrialModel.trial_id)
                .filter(models.TrialModel.study_id == study_id)
                .filter(models.TrialModel.state == TrialState.RUNNING)
                .filter(~models.TrialModel.heartbeats.any())
                .all()
            )
        now, grace = time.monotonic(), self.grace_period or 2 * (self.heartbeat_interval or 0)
        self._unbeaten = {i: self._unbeaten.get(i, now) for (i,) in rows}
        return stale + [i for i, seen in self._unbeaten.items() if now - seen > grace]


class Heartbeat:
    """Beats from a thread, every ``interval`` seconds, for the trials this process runs.

    Inside :meth:`running` (around a batch, its asks included) the storage hands over every
    trial it makes RUNNING (:class:`BeatFromTheAsk`); a trial leaves the set before it is told
    (:meth:`done`), so no beat lands on a finished trial.
    """

    def __init__(self, storage: BaseStorage, interval: float) -> None:
        """Start nothing yet: the thread runs inside :meth:`running`."""
        self.storage, self.interval = storage, interval
        self._ids: set[int] = set()
        self._lock = threading.Lock()

    @contextmanager
    def running(self) -> Iterator[None]:
        """Beat for the trials started inside the block until it ends."""
        backend = getattr(self.storage, "_backend", self.storage)  # Optuna's cache around a DB
        enabled = isinstance(self.storage, BaseHeartbeat)
        stop = threading.Event()
        thread = threading.Thread(target=self._beat, args=(stop,), daemon=True, name="heartbeat")
        if isinstance(backend, BeatFromTheAsk):
            backend.on_running = self._add
        if enabled:
            thread.start()
        try:
            yield
        finally:
            stop.set()
            if isinstance(backend, BeatFromTheAsk):
                backend.on_running = None
            if enabled:
                thread.join()
            with self._lock:
                self._ids.clear()

    def _add(self, trial_id: int) -> None:
        with self._lock:
            self._ids.add(trial_id)

    def done(self, trial_id: int) -> None:
        """Stop beating for a trial (call before telling it)."""
        with self._lock:
            self._ids.discard(trial_id)

    def _beat(self, stop: threading.Event) -> None:
        assert isinstance(self.storage, BaseHeartbeat)
        while not stop.wait(self.interval):
            with self._lock:
                for trial_id in sorted(self._ids):
                    with suppress(Exception):  # a lost beat: the next interval's comes
                        self.storage.record_heartbeat(trial_id)
