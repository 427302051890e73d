"""The threads that run blocks of simulations: one block per core, handed over in shared memory.

:func:`run_blocks` runs block 0 of a kernel call in the calling thread and each other block in a
worker thread of its own, started on first use and kept. A worker waits for its next job in
compiled code, polling (:mod:`sim._tick_workers`): a thread woken from a lock starts 50–100 µs
late on these machines, more than a one-tick step of 32 simulations takes. After about a
millisecond with no job it sleeps on a condition, so an idle process holds no core; the next job
wakes it (and then pays that latency once).
"""

from __future__ import annotations

import atexit
import itertools
import os
import threading
import time

import numpy as np
import numpy.typing as npt

from sim import _tick_table
from sim import _tick_workers as kernels
from sim._tick_table import Table

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.int64]
_POLL_S = 50e-6  # once a wait outlasts the compiled polling: sleep this long between looks


def blocks(nsim: int) -> list[tuple[int, int]]:
    """Disjoint blocks of simulations, one per core (at most one per simulation)."""
    threads = min(nsim, os.cpu_count() or 1)
    edges = np.linspace(0, nsim, threads + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges)]


class _Worker:
    """A thread that runs the :func:`sim._tick_table.run_table` calls posted to it, in turn."""

    def __init__(self) -> None:
        self.control = np.zeros(kernels.CONTROL, np.int64)
        self._wake = threading.Condition()
        self._asleep = False
        self._error: BaseException | None = None
        threading.Thread(target=self._serve, name="ikservo-loop", daemon=True).start()

    def _idle(self) -> bool:
        return bool(self.control[kernels.GO] == self.control[kernels.DONE])

    def _serve(self) -> None:
        c = self.control
        while True:
            try:
                kernels.serve(c, kernels.SPINS)  # returns after SPINS idle polls
            except BaseException as error:  # handed to the caller in join()
                self._error = error
                c[kernels.DONE] = c[kernels.GO]
            with self._wake:  # the poster checks _asleep under the same lock: no job is missed
                self._asleep = True
                while self._idle():
                    self._wake.wait()
                self._asleep = False

    def start(self, job: Index) -> None:
        """Post one ``run_table`` call, a ``Table.jobs`` vector (its arrays live until join)."""
        c = self.control
        c[kernels.JOB :] = job
        kernels.post(c, kernels.GO, int(c[kernels.GO]) + 1)
        with self._wake:
            if self._asleep:
                self._wake.notify()

    def join(self) -> None:
        """Wait for the job (even through Ctrl-C: the arrays it writes must stay put)."""
        job = int(self.control[kernels.GO])
        interrupted: BaseException | None = None
        if not kernels.await_done(self.control, job, kernels.SPINS):
            while self.control[kernels.DONE] < job:
                try:
                    time.sleep(_POLL_S)
                except BaseException as exc:  # Ctrl-C: wait on, then raise it
                    interrupted = exc
            kernels.await_done(self.control, job, 1)  # an acquire: the results are seen
        error, self._error = self._error, None
        if interrupted is not None:
            raise interrupted
        if error is not None:
            raise error


_WORKERS: list[_Worker] = []
_WORKERS_BUSY = threading.Lock()  # one caller at a time uses the workers


def _after_fork() -> None:
    """A forked child has none of the parent's threads: it starts its own workers."""
    global _WORKERS_BUSY
    _WORKERS.clear()
    _WORKERS_BUSY = threading.Lock()


def _settle() -> None:
    """At exit, let every worker leave compiled code first (it sleeps ~1 ms after its last job).

    A daemon thread still polling in compiled code while the interpreter tears down could run
    into freed memory; one asleep on its condition cannot.
    """
    deadline = time.monotonic() + 1.0
    for worker in _WORKERS:
        while not worker._asleep and time.monotonic() < deadline:
            time.sleep(_POLL_S)


os.register_at_fork(after_in_child=_after_fork)
atexit.register(_settle)


def run_blocks(table: Table) -> None:
    """``run_table(table.rows, table.ints[i], table.reals)`` for every block i, 0 in this thread."""
    entry = _tick_table.entry()
    with _WORKERS_BUSY:
        while len(_WORKERS) < len(table.ints) - 1:
            _WORKERS.append(_Worker())
        workers = _WORKERS[: len(table.ints) - 1]
        for worker, job in zip(workers, table.jobs[1:], strict=True):
            worker.start(job)
        try:
            entry(table.rows, table.ints[0], table.reals)
        finally:
            errors = []
            for worker in workers:  # every one, so that none is left running into the next call
                try:
                    worker.join()
                except BaseException as error:
                    errors.append(error)
            if errors:
                raise errors[0]
