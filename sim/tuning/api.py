"""One call from scenarios to a tuned servo: :func:`tune` (``ikservo tune`` is this and printing).

Example — twelve trials of the default space and objective on a short circle, written to a
folder, then the summary's three candidates on the tuning scenario::

    import ikservo
    result = ikservo.tune(["circle"], trials=12, batch=4, overrides=["duration=2"],
                      out="runs/tune/demo")
    for name, row in result.summary["candidates"].items():
        print(name, row["objective"], row["holdout"])

The same call continues the study (same study name and storage), from any process or machine
that reaches the storage. With ``workers > 1`` the workers are processes: a script that asks for
them needs the usual ``if __name__ == "__main__":`` guard of :mod:`multiprocessing`.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ikservo.models.errors import ConfigError
from ikservo.sim.runs.files import output_folder
from ikservo.sim.tuning.settings import Settings
from ikservo.sim.tuning.study import Context, open_context, plan_scenarios
from ikservo.sim.tuning.worker import Progress, work

_SPAWN = multiprocessing.get_context("spawn")


@dataclass(frozen=True)
class TuneResult:
    """What :func:`tune` gives back.

    Attributes:
        study: the Optuna study (all its trials, every worker's).
        summary: what ``summary.json`` holds: the best trial, the baselines and their values.
        folder: the output folder.
        paths: every file written, by name.
        progress: this process's counts (trials told, failed, physics steps, why it stopped).
        interrupted: a Ctrl-C stopped it after a batch.
        dashboard: the command that opens the study in optuna-dashboard.
    """

    study: Any
    summary: dict[str, Any]
    folder: Path
    paths: dict[str, Path]
    progress: Progress
    interrupted: bool
    dashboard: str


def tune(
    scenarios: Sequence[str],
    trials: int,
    *,
    study: str | None = None,
    storage: str | None = None,
    sampler: str = Settings.sampler,
    space: str | os.PathLike[str] | None = None,
    objective: str | Sequence[str] | None = None,
    batch: int = Settings.batch,
    workers: int = Settings.workers,
    timeout: float | None = None,
    out: str | os.PathLike[str] | None = None,
    record: str = Settings.record,
    overrides: Sequence[str] = (),
    holdout: str | None = None,
    seed: int | None = None,
    heartbeat: int = Settings.heartbeat,
    say: Callable[[str], None] | None = None,
) -> TuneResult:
    """Run (or continue) a tuning study, then compare its best servo with the baselines.

    Args:
        scenarios: tuning scenarios (shipped names or TOML files).
        trials: trials to add, spread over the workers (0: only the baselines and outputs).
        study: the study's name (default ``tune-`` + the scenario names).
        storage: ``sqlite:///FILE`` or ``postgresql+psycopg://…`` (default: the journal file
            ``study.journal`` in ``out``).
        sampler: ``tpe``, ``cmaes``, ``gp``, ``nsga2`` or ``grid``.
        space: a search-space TOML file (:mod:`ikservo.sim.tuning.space`); default the defaults.
        objective: one expression or several (multi-objective), see
            :mod:`ikservo.sim.tuning.objective`.
        batch: trials per batched simulation.
        workers: worker processes on this machine.
        timeout: start no batch after this many seconds [s].
        out: output folder (default ``runs/tune/STUDY``).
        record: ``best`` (the best trial on every scenario), ``all`` (every trial) or ``none``.
        overrides: ``KEY=VALUE`` edits of every scenario, held-out one included.
        holdout: the scenario not tuned on (default: a shipped one of the same arm).
        seed: the samplers' seed.
        heartbeat: heartbeat interval [s]; a dead worker's trial fails after twice that.
        say: where progress lines go (default: stdout).

    Raises:
        IkservoError: bad input, or a study made with another space, objective or scenarios.
    """
    from ikservo.sim.tuning import outputs

    texts = (objective,) if isinstance(objective, str) else tuple(objective or ())
    settings = Settings(
        tuple(scenarios),
        trials,
        study,
        storage,
        sampler,
        None if space is None else os.fspath(space),
        texts,
        batch,
        workers,
        timeout,
        None if out is None else os.fspath(out),
        record,
        tuple(overrides),
        holdout,
        seed,
        heartbeat,
    )
    tell = say or _print
    folder = output_folder(Path(out or Path("runs", "tune", settings.study_name)), "--out")
    plans = plan_scenarios(settings.scenarios, settings.overrides)
    holdout_plan = outputs.holdout_plan(plans, settings.overrides, holdout)  # checked first
    folder.mkdir(parents=True, exist_ok=True)
    ctx = open_context(settings, folder, tell, plans=plans)
    shares = [trials // workers + (i < trials % workers) for i in range(workers)]
    stop = _StopFlag(shared=any(shares[1:]))
    with stop.handling(), _Workers(settings, folder, shares[1:], stop) as pool:
        recorder = outputs.TrialRecorder(ctx) if record == "all" else None
        progress = work(ctx, shares[0], 0, stop.is_set, tell, recorder)
        pool.join(tell)
    interrupted = stop.is_set()
    del stop, pool  # a shared flag's semaphores go now: the console script's exit skips that
    summary, paths = outputs.write_all(ctx, holdout_plan, progress, tell)
    return TuneResult(
        ctx.study,
        summary,
        folder,
        paths,
        progress,
        interrupted,
        outputs.dashboard(ctx),
    )


def _print(line: str) -> None:
    print(line, flush=True)


class _StopFlag:
    """Set by the first Ctrl-C: every worker stops after its current batch.

    A second Ctrl-C raises KeyboardInterrupt at once (the running trials are then failed by
    their stale heartbeat and retried). In the main thread only; while it handles SIGINT, the
    CLI's watchdog (which ends a command stuck in compiled code) is detached.
    """

    def __init__(self, shared: bool) -> None:
        """A flag for this process alone, or ``shared`` with worker processes.

        A shared flag is 5 named semaphores, which :mod:`multiprocessing` removes when the flag
        is deleted or at the interpreter's exit; the console script ends without that exit, and
        then its resource tracker warned of "5 leaked semaphore objects" after every ``tune``.
        """
        self.event: Any = _SPAWN.Event() if shared else threading.Event()

    def is_set(self) -> bool:
        return bool(self.event.is_set())

    @contextlib.contextmanager
    def handling(self) -> Iterator[None]:
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def handler(signum: int, frame: object) -> None:
            if self.event.is_set():
                raise KeyboardInterrupt
            self.event.set()
            print("ikservo: stopping after the current batch (Ctrl-C again: now)", file=sys.stderr)

        previous = signal.signal(signal.SIGINT, handler)
        wakeup = signal.set_wakeup_fd(-1)
        try:
            yield
        finally:
            signal.set_wakeup_fd(wakeup)
            signal.signal(signal.SIGINT, previous)


class _Workers:
    """Worker processes 1 … K−1 (spawned: each plans and opens the study itself)."""

    def __init__(self, s: Settings, folder: Path, shares: list[int], stop: _StopFlag) -> None:
        self.processes = [
            _SPAWN.Process(
                target=_worker_main,
                args=(s, folder, n, i + 1, stop.event),
                daemon=False,
                name=f"ikservo-tune-{i + 1}",
            )
            for i, n in enumerate(shares)
            if n > 0
        ]

    def __enter__(self) -> _Workers:
        for p in self.processes:
            p.start()
        return self

    def join(self, say: Callable[[str], None]) -> None:
        for p in self.processes:
            p.join()
            if p.exitcode:
                say(f"worker {p.name.rsplit('-', 1)[1]} exited with code {p.exitcode}")

    def __exit__(self, *exc: object) -> None:
        for p in self.processes:  # after an error or a second Ctrl-C in this process
            if p.is_alive():
                p.terminate()
                p.join()


def _worker_main(s: Settings, folder: Path, trials: int, index: int, event: Any) -> None:
    """A worker process: open the study and run its trials (SIGINT: the parent's flag decides)."""
    from ikservo.sim.tuning import outputs

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ctx: Context = open_context(s, folder, lambda line: None, create=False)
        recorder = outputs.TrialRecorder(ctx) if s.record == "all" else None
        work(ctx, trials, index, event.is_set, _print, recorder)
    except ConfigError as exc:
        print(f"ikservo: worker {index}: error: {exc}", file=sys.stderr)
        sys.exit(2)
