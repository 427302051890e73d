"""Distributed tuning is crash-safe at every instant (issue 28, point 1).

In this process: workers opening a fresh PostgreSQL database at the same instant (the table
race), a trial's heartbeat from its creation inside ``study.ask``, and a trial left RUNNING with
no beat at all (a kill between the two) failed after the grace period and queued again. With
real processes: benchmarks/_tuning_crash.py's chaos, two workers on a fresh database (and on one
journal file), one SIGKILLed at seeded moments — during its start-up, inside the ask, anywhere in
a batch — and restarted; the invariants are checked, not the timing.
"""

from __future__ import annotations

import random
import threading
import time
from pathlib import Path

import optuna
import pytest
from optuna.storages import fail_stale_trials
from optuna.storages._rdb import models
from optuna.storages._rdb.storage import _create_scoped_session
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState

from benchmarks._postgres import new_database
from benchmarks._tuning_crash import BATCH, chaos, problems, report, stale_fails
from ikservo.sim.tuning.heartbeat import BEAT, HeartbeatRDBStorage
from ikservo.sim.tuning.storage import JOURNAL, open_storage

INTERVAL = 1  # [s] heartbeat; the grace period is twice that
pytestmark = pytest.mark.filterwarnings(
    "ignore::optuna.exceptions.ExperimentalWarning", "ignore:Heartbeat of storage:UserWarning"
)


def test_workers_opening_a_fresh_database_together_all_succeed(postgres: str) -> None:
    """Three threads, one fresh database, six times: without the advisory lock this fails
    (``UniqueViolation`` on pg_type's index, or ``relation "studies" already exists``)."""
    failures = []
    for _ in range(6):
        url, barrier = new_database(postgres), threading.Barrier(3)

        def open_now(url: str = url, barrier: threading.Barrier = barrier) -> None:
            barrier.wait()
            try:
                open_storage(url, Path("unused"), INTERVAL)
            except Exception as exc:  # the ConfigError of a lost race
                failures.append(str(exc)[:200])

        threads = [threading.Thread(target=open_now) for _ in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
    assert not failures, failures


def _storages(tmp_path: Path, kind: str) -> tuple[optuna.storages.BaseStorage, optuna.Study]:
    url = None if kind == "journal" else f"sqlite:///{tmp_path / 'study.db'}"
    storage, _ = open_storage(url, tmp_path, INTERVAL)
    study = optuna.create_study(storage=storage, study_name="s")
    return storage, study


def _beats(storage: optuna.storages.BaseStorage, trial_id: int) -> int:
    """How many heartbeat records the trial has (journal: 0 or 1 attribute; database: rows)."""
    if isinstance(storage, HeartbeatRDBStorage):
        with _create_scoped_session(storage.scoped_session) as session:
            return int(models.TrialHeartbeatModel.where_trial_id(trial_id, session) is not None)
    return int(BEAT in storage.get_trial(trial_id).system_attrs)


@pytest.mark.parametrize("kind", ["journal", "sqlite"])
def test_a_trial_beats_from_its_creation_inside_ask(tmp_path: Path, kind: str) -> None:
    """No heartbeat thread runs: the beat comes from the storage as ``ask`` creates the trial,
    before the sampler runs; a queued trial that ``ask`` takes gets its beat the same way."""
    storage, study = _storages(tmp_path, kind)
    seen: list[int] = []

    class Probe(optuna.samplers.RandomSampler):
        def sample_independent(self, study: optuna.Study, trial: object, *args: object) -> float:
            seen.append(_beats(storage, trial._trial_id))  # type: ignore[attr-defined]
            return float(super().sample_independent(study, trial, *args))  # type: ignore[arg-type]

    study.sampler = Probe(seed=0)
    trial = study.ask({"x": optuna.distributions.FloatDistribution(0, 1)})
    assert seen == [1] and _beats(storage, trial._trial_id) == 1
    study.enqueue_trial({"x": 0.5})
    queued = study.ask({"x": optuna.distributions.FloatDistribution(0, 1)})
    assert queued.params == {"x": 0.5} and _beats(storage, queued._trial_id) == 1


@pytest.mark.parametrize("kind", ["journal", "sqlite"])
def test_a_running_trial_with_no_beat_is_failed_after_the_grace_period(
    tmp_path: Path, kind: str
) -> None:
    """A worker killed between the trial's creation and its first beat: plain Optuna made the
    trial here, so it has none. Not failed at once; failed and queued again after the grace."""
    storage, study = _storages(tmp_path, kind)
    plain = (
        optuna.storages.JournalStorage(JournalFileBackend(str(tmp_path / JOURNAL)))
        if kind == "journal"
        else optuna.storages.RDBStorage(f"sqlite:///{tmp_path / 'study.db'}")
    )
    other = optuna.load_study(study_name="s", storage=plain)
    orphan = other.ask({"x": optuna.distributions.FloatDistribution(0, 1)})
    assert _beats(storage, orphan._trial_id) == 0
    fail_stale_trials(study)
    assert study.trials[0].state == TrialState.RUNNING
    time.sleep(2 * INTERVAL + 0.2)
    fail_stale_trials(study)
    failed, retry = study.trials
    assert failed.state == TrialState.FAIL and retry.state == TrialState.WAITING
    assert retry.params == failed.params == orphan.params


def _chaos_checked(storage: str | None, tmp_path: Path, kills: tuple[str, ...]) -> None:
    """The seeded scenario; where the kills landed, the invariants, and one kill inside ask."""
    result = chaos(storage, tmp_path, random.Random(28), kills)
    print(report(result))
    assert tuple(result.kills) == kills, result.kills
    assert not problems(result), report(result)
    n_params = max(len(t.params) for t in result.trials)
    assert any(len(t.params) < n_params for t in stale_fails(result.trials))  # killed in ask
    complete = sum(t.state == TrialState.COMPLETE for t in result.trials)
    assert result.total <= complete <= result.total + BATCH


def test_two_workers_on_a_fresh_database_one_killed_at_random_moments(
    postgres: str, tmp_path: Path
) -> None:
    _chaos_checked(new_database(postgres), tmp_path, ("start-up", "ask"))


def test_two_workers_on_one_journal_file_one_killed_at_random_moments(tmp_path: Path) -> None:
    _chaos_checked(None, tmp_path, ("ask",))  # its start-up: the shared-journal tests
