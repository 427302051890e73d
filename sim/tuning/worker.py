"""One tuning worker's ask-and-tell loop: :func:`work`.

Per batch: fail the trials of dead workers (heartbeat), ask B trials, evaluate them in one
batched simulation per scenario and anti-windup mode, and tell each its values or its failure
(``fail_reason``), until its trials are done, the time is up, the grid is exhausted or a stop
was requested (between batches).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import optuna
from optuna.storages import fail_stale_trials
from optuna.trial import TrialState

from ikservo.sim.tuning.evaluate import Batch
from ikservo.sim.tuning.storage import Heartbeat, stored_trials
from ikservo.sim.tuning.study import FAIL_REASON, WORKER, Context, Say, make_sampler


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
                if not _batch(ctx, trials, progress, deadline, heartbeat, on_batch):
                    break
            say(_line(ctx, worker, trials, progress))
    progress.finished = time.perf_counter()
    return progress


def _batch(
    ctx: Context,
    trials: int,
    progress: Progress,
    deadline: float,
    heartbeat: Heartbeat,
    on_batch: Callable[[list[optuna.trial.Trial], Batch], None] | None,
) -> bool:
    """One batch: ask, evaluate, tell; False (and ``stopped_by``) when none may start."""
    s, study = ctx.settings, ctx.study
    distributions = ctx.space.distributions()
    if time.monotonic() > deadline:
        progress.stopped_by = "timeout"
        return False
    if isinstance(study.sampler, optuna.samplers.GridSampler) and study.sampler.is_exhausted(study):
        progress.stopped_by = "grid exhausted"
        return False
    fail_stale_trials(study)
    asked = [study.ask(distributions) for _ in range(min(s.batch, trials - progress.told))]
    with heartbeat.running([t._trial_id for t in asked]):
        try:
            candidates = [ctx.space.candidate(t.params) for t in asked]
            batch = ctx.evaluator.evaluate(candidates, keep=on_batch is not None)
        except BaseException as exc:  # a second Ctrl-C, or a bug: fail them now
            for t in asked:
                heartbeat.done(t._trial_id)
                t.set_user_attr(FAIL_REASON, f"not evaluated: {type(exc).__name__}")
                study.tell(t, state=TrialState.FAIL)
            raise
        for t, outcome in zip(asked, batch.outcomes, strict=True):
            heartbeat.done(t._trial_id)
            t.set_user_attr("worker", WORKER)
            for key, value in outcome.user_attrs().items():  # per scenario, terms, margins
                t.set_user_attr(key, value)
            if outcome.failure:
                t.set_user_attr(FAIL_REASON, outcome.failure)
                study.tell(t, state=TrialState.FAIL)
                progress.failed += 1
            else:
                study.tell(t, list(outcome.values))
    progress.told += len(asked)
    progress.physics_steps += batch.physics_steps
    if on_batch is not None:
        on_batch(asked, batch)
    return True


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
    return (
        f"worker {worker}: {p.told}/{trials} trials ({p.failed} failed) | study: "
        f"{counts['complete']} complete, {counts['fail']} failed, {counts['running']} running | "
        f"{lead} | {p.steps_per_second:,.0f} physics steps/s"
    )
