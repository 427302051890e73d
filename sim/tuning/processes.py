"""The processes of a tuning run: the stop flag of Ctrl-C, and worker processes 1 … K−1.

:class:`StopFlag` turns the first Ctrl-C into "stop after the current batch" for every worker;
:class:`Workers` starts the other workers (spawned) and ends them: one that holds no trials
(starting, or between batches) at once, a busy one after its batch (:class:`~.worker.Gate`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from ikservo.models.errors import ConfigError
from ikservo.sim.tuning.settings import Settings
from ikservo.sim.tuning.study import Context, worker_context
from ikservo.sim.tuning.worker import Gate, work

_SPAWN = multiprocessing.get_context("spawn")


def _print(line: str) -> None:
    print(line, flush=True)


class StopFlag:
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
        """Whether a stop was asked."""
        return bool(self.event.is_set())

    def gate(self, busy: Any) -> Gate:
        """The gate of a worker: ``busy``, its shared flag, or None for this process's own."""
        return Gate(self.is_set, busy)

    @contextlib.contextmanager
    def handling(self) -> Iterator[None]:
        """Handle SIGINT inside the block (in the main thread): the first sets the flag."""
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


class Workers:
    """Worker processes 1 … K−1 (spawned: each plans and opens the study itself).

    Each has a shared ``busy`` byte, 1 while it holds asked trials (:class:`Gate`). After a stop,
    :meth:`join` ends at once a worker that is not busy — still starting, or between batches,
    with nothing to lose — and lets a busy one finish its batch: every worker is gone within a
    batch's time. They start with SIGINT blocked (a terminal's Ctrl-C reaches the whole process
    group; the parent alone decides), and :meth:`__exit__` leaves none behind.
    """

    def __init__(self, s: Settings, folder: Path, shares: list[int], stop: StopFlag) -> None:
        """One process per positive share of trials (started by ``with``)."""
        self.stop, self.ended = stop, set[str]()
        self.workers: list[tuple[Any, Any]] = []
        for i, n in enumerate(shares):
            if n <= 0:
                continue
            busy = _SPAWN.Value("b", 0)
            process = _SPAWN.Process(
                target=_worker_main,
                args=(s, folder, n, i + 1, stop.event, busy),
                daemon=False,
                name=f"ikservo-tune-{i + 1}",
            )
            self.workers.append((process, busy))

    def __enter__(self) -> Workers:
        """Start the workers, SIGINT blocked in them."""
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})  # inherited
        try:
            for p, _ in self.workers:
                p.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)  # a Ctrl-C meanwhile comes now
        return self

    def join(self, say: Callable[[str], None]) -> None:
        """Wait for every worker; after a stop, end at once those that are not busy."""
        for p, busy in self.workers:
            while p.is_alive():
                if self.stop.is_set():
                    with busy.get_lock():  # the worker cannot start a batch meanwhile
                        if not busy.value:
                            p.terminate()
                            self.ended.add(p.name)
                p.join(0.05)
            if p.exitcode and p.name not in self.ended:
                say(f"worker {p.name.rsplit('-', 1)[1]} exited with code {p.exitcode}")

    def __exit__(self, *exc: object) -> None:
        """End the workers still running (after an error)."""
        for p, _ in self.workers:  # after an error or a second Ctrl-C in this process
            if p.is_alive():
                p.terminate()
                p.join()


def _worker_main(s: Settings, folder: Path, trials: int, index: int, event: Any, busy: Any) -> None:
    """A worker process: open the study and run its trials (SIGINT: the parent's flag decides)."""
    from ikservo.sim.tuning import outputs
    from ikservo.sim.tuning.kept_warnings import KeptWarnings

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with KeptWarnings().keeping():  # the parent's warnings.log has the same ones
            ctx: Context = worker_context(s, folder)
            recorder = outputs.TrialRecorder(ctx) if s.record == "all" else None
            work(ctx, trials, index, Gate(event.is_set, busy), _print, recorder)
    except ConfigError as exc:
        print(f"ikservo: worker {index}: error: {exc}", file=sys.stderr)
        sys.exit(2)
