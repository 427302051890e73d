"""One tuning worker's ask-and-tell loop: :func:`work`.

Per batch: fail the trials of dead workers (heartbeat), ask B trials (each beating from the
moment it exists), evaluate them in one batched simulation per scenario and anti-windup mode,
and tell each its values or its failure (``fail_reason``), until its trials are done, the time
is up, the grid is exhausted, the study's total is reached or a stop was requested (between
batches).

With a total (``--total-trials N``) a worker asks a trial only while the study's COMPLETE and
RUNNING trials (every worker's) are fewer than N, counted again before each ask, or while a trial
waits (a dead worker's, queued again): so a restarted worker fills what a killed one left, and
workers that ask at the same moment overshoot N by at most one trial each. Before it ends, a
worker waits (holding no trial) until no trial of another worker runs: a trial whose worker died
meanwhile is then failed after the grace period and run again.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from typing import Any, Literal

import optuna
from optuna.storages import fail_stale_trials
from optuna.trial import TrialState

from ikservo.sim.tuning.evaluate import Batch, Outcome
from ikservo.sim.tuning.heartbeat import Heartbeat
from ikservo.sim.tuning.storage import stored_trials
from ikservo.sim.tuning.study import FAIL_REASON, WORKER, Context, Say, make_sampler

POLL_S = 1.0  # [s] between looks at the study while a worker waits for other workers' trials
Turn = Literal["ran", "wait", "stop"]  # what a worker did with its turn: see _batch


@dataclass
class Progress:
    """One worker's counts so far."""

    told: int = 0
    failed: int = 0
    physics_steps: int = 0
    started: float = field(default_factory=time.perf_counter)
    finished: float | None = None
    stopped_by: str = ""

    @property
    def seconds(self) -> float:
        """Wall time of the worker loop so far (or in all, once it finished) [s]."""
        return (self.finished or time.perf_counter()) - self.started

    @property
    def steps_per_second(self) -> float:
        """Physics steps simulated per wall second of the loop, sampler and storage included."""
        return self.physics_steps / max(self.seconds, 1e-9)


class Gate:
    """Whether a worker starts another batch, and whether it may be ended at once.

    Args:
        stop: whether a stop was asked (Ctrl-C).
        busy: a :mod:`multiprocessing` ``Value`` shared with the parent, 1 while the worker
            holds asked trials; with its lock held the parent ends a worker that is not busy
            (starting, or between batches) instead of waiting. None: this process's own loop.
    """

    def __init__(self, stop: Callable[[], bool], busy: Any = None) -> None:
        """Hold the two."""
        self.stop, self.busy = stop, busy

    @contextmanager
    def batch(self) -> Iterator[bool]:
        """Yield False when a stop was asked (no batch starts); else True, busy until the end."""
        if self.busy is None:
            yield not self.stop()
            return
        with self.busy.get_lock():
            go = not self.stop()
            self.busy.value = int(go)
        try:
            yield go
        finally:
            self.busy.value = 0


def work(
    ctx: Context,
    trials: int,
    worker: int,
    gate: Gate,
    say: Say,
    on_batch: Callable[[list[optuna.trial.Trial], Batch], None] | None = None,
) -> Progress:
    """Run ``trials`` trials in batches (see the module docstring); returns the counts."""
    s, study = ctx.settings, ctx.study
    study.sampler = make_sampler(s, ctx.space, worker)
    heartbeat = Heartbeat(ctx.storage, s.heartbeat)
    deadline = math.inf if s.timeout is None else time.monotonic() + s.timeout
    progress = Progress()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        warnings.filterwarnings("ignore", "Heartbeat of storage", UserWarning)  # ask-and-tell
        while progress.told < trials:
            with gate.batch() as go:
                if not go:
                    progress.stopped_by = "interrupted"
                    break
                turn = _batch(ctx, trials, progress, deadline, heartbeat, on_batch)
            if turn == "stop":
                break
            if turn == "wait":  # holding no trial: the parent may end this worker meanwhile
                time.sleep(POLL_S)
                continue
            say(_line(ctx, worker, trials, progress))
    progress.finished = time.perf_counter()
    return progress


@dataclass(frozen=True)
class Tally:
    """The study's trials (every worker's) as ``--total-trials`` counts them.

    Attributes:
        counted: COMPLETE and RUNNING trials.
        running: RUNNING trials.
        waiting: WAITING trials (a dead worker's, queued again), which an ask takes first.
    """

    counted: int
    running: int
    waiting: int


def tally(study: optuna.Study) -> Tally:
    """Count the study's trials now (see :class:`Tally`)."""
    states = [t.state for t in study.get_trials(deepcopy=False)]
    running = states.count(TrialState.RUNNING)
    complete, waiting = states.count(TrialState.COMPLETE), states.count(TrialState.WAITING)
    return Tally(complete + running, running, waiting)


def _may_ask(ctx: Context) -> bool:
    """Whether the study's total leaves room for one more trial (always, without a total)."""
    total = ctx.settings.total_trials
    if total is None:
        return True
    now = tally(ctx.study)
    return now.counted < total or now.waiting > 0


def _batch(
    ctx: Context,
    trials: int,
    progress: Progress,
    deadline: float,
    heartbeat: Heartbeat,
    on_batch: Callable[[list[optuna.trial.Trial], Batch], None] | None,
) -> Turn:
    """One batch: ask, evaluate, tell.

    Returns:
        "ran"; "stop" (and ``stopped_by``) when none may start; "wait" when the study's total
        is reached but other workers' trials still run.
    """
    s, study = ctx.settings, ctx.study
    distributions = ctx.space.distributions()
    if time.monotonic() > deadline:
        progress.stopped_by = "timeout"
        return "stop"
    if isinstance(study.sampler, optuna.samplers.GridSampler) and study.sampler.is_exhausted(study):
        progress.stopped_by = "grid exhausted"
        return "stop"
    fail_stale_trials(study)
    if not _may_ask(ctx):
        if tally(study).running:
            return "wait"
        progress.stopped_by = "total reached"
        return "stop"
    asked: list[optuna.trial.Trial] = []
    with heartbeat.running():  # each trial beats from its creation inside ask
        try:
            while len(asked) < min(s.batch, trials - progress.told) and _may_ask(ctx):
                asked.append(study.ask(distributions))
            if not asked:  # another worker took the last of the total meanwhile
                return "wait"
            candidates = [ctx.space.candidate(t.params) for t in asked]
            batch = ctx.evaluator.evaluate(candidates, keep=on_batch is not None)
        except BaseException as exc:  # a second Ctrl-C, or a bug: fail them now
            for t in asked:
                heartbeat.done(t._trial_id)
                with suppress(optuna.exceptions.UpdateFinishedTrialError):
                    t.set_user_attr(FAIL_REASON, f"not evaluated: {type(exc).__name__}")
                    study.tell(t, state=TrialState.FAIL, skip_if_finished=True)
            raise
        for t, outcome in zip(asked, batch.outcomes, strict=True):
            heartbeat.done(t._trial_id)
            progress.failed += bool(outcome.failure)
            _tell(study, t, outcome)
    progress.told += len(asked)
    progress.physics_steps += batch.physics_steps
    if on_batch is not None:
        on_batch(asked, batch)
    return "ran"


def _tell(study: optuna.Study, t: optuna.trial.Trial, outcome: Outcome) -> None:
    """Store a trial's result; nothing when another worker failed it meanwhile.

    That happens when this worker stalled past the grace period (a machine overloaded, a
    suspended process): its trial was taken for a dead worker's and queued again, and the retry
    is the one that counts.
    """
    with suppress(optuna.exceptions.UpdateFinishedTrialError):
        t.set_user_attr("worker", WORKER)
        for key, value in outcome.user_attrs().items():  # per scenario, terms, margins
            t.set_user_attr(key, value)
        if outcome.failure:
            t.set_user_attr(FAIL_REASON, outcome.failure)
            study.tell(t, state=TrialState.FAIL, skip_if_finished=True)
        else:
            study.tell(t, list(outcome.values), skip_if_finished=True)


def _line(ctx: Context, worker: int, trials: int, p: Progress) -> str:
    counts = stored_trials(ctx.study)
    if len(ctx.objectives) == 1:
        try:
            best = ctx.study.best_trial
            lead = f"best {best.value:.5g} (trial {best.number})"
        except ValueError:
            lead = "no complete trial yet"
    else:
        lead = f"Pareto front {len(ctx.study.best_trials)} trials"
    total = "" if ctx.settings.total_trials is None else f" of {ctx.settings.total_trials}"
    return (
        f"worker {worker}: {p.told}/{trials} trials ({p.failed} failed) | study: "
        f"{counts['complete']}{total} complete, {counts['fail']} failed, "
        f"{counts['running']} running | "
        f"{lead} | {p.steps_per_second:,.0f} physics steps/s"
    )
