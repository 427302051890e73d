"""The threads that run a kernel call over N simulations: one per core, in shared memory.

:func:`run_threads` runs a kernel call in the calling thread and in worker threads, started on
first use and kept; they claim the simulations a few at a time (see
:func:`ikservo.sim.loop._tick_table.run_table`). A worker waits for its next job in compiled code,
polling (:mod:`ikservo.sim.loop._tick_workers`): a thread woken from a lock starts 50–100 µs late on
these machines, more than a one-tick step of 32 simulations takes. After about a millisecond with no
job it sleeps on a condition, so an idle process holds no core; the next job wakes it (and then pays
that latency once).

:func:`step` is :meth:`ikservo.sim.loop.closed_loop.ClosedLoop.step` over several threads: one
compiled call takes the setpoints, posts the job to the workers, runs its own share and waits for
theirs (:func:`ikservo.sim.loop._tick_workers.step_threads`). Done in Python, those took 8–13 µs of
a 64-simulation step of ~85 µs.
"""

from __future__ import annotations

import atexit
import functools
import os
import threading
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import COMPILED
from ikservo.sim.loop import _tick_step, _tick_table
from ikservo.sim.loop import _tick_workers as kernels
from ikservo.sim.loop._tick_arrays import layout_holds
from ikservo.sim.loop._tick_table import Table

if TYPE_CHECKING:
    from ikservo.sim.loop.records import PreparedStep

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.int64]
_POLL_S = 50e-6  # once a wait outlasts the compiled polling: sleep this long between looks
CLAIMS_PER_THREAD = 16  # 64 simulations on 2 cores: 2 per claim, ~5 µs of a one-tick step


def count(nsim: int) -> int:
    """The threads that run a call over nsim simulations: one per core, at most one each."""
    return min(nsim, os.cpu_count() or 1)


def chunk(nsim: int) -> int:
    """Simulations a thread claims at a time: about CLAIMS_PER_THREAD claims each (all, alone)."""
    threads = count(nsim)
    return nsim if threads == 1 else max(1, nsim // (CLAIMS_PER_THREAD * threads))


class _Worker:
    """A thread that runs the :func:`sim.loop._tick_table.run_table` calls posted to it, in turn."""

    def __init__(self, home: int) -> None:
        """Start worker ``home`` (1, 2, …: its home block in a call; the caller's is 0)."""
        self.control = np.zeros(kernels.CONTROL, np.int64)
        self.control[kernels.HOME] = home
        self._wake = threading.Condition()
        self._error: BaseException | None = None
        self.here = True  # False in a forked child, which has no such thread
        threading.Thread(target=self._serve, name="ikservo-loop", daemon=True).start()

    def _serve(self) -> None:
        c = self.control
        while True:
            try:
                kernels.serve(c, kernels.SPINS)  # returns after SPINS idle polls
            except BaseException as error:  # handed to the caller in join()
                self._error = error
                c[kernels.DONE] = c[kernels.GO]
            # rest() marks it asleep before it looks for a job, and post_job() reads the mark
            # after posting one: of the two, one sees the other's (no job is missed)
            with self._wake:
                while kernels.rest(c):
                    self._wake.wait()
                kernels.post(c, kernels.ASLEEP, 0)

    @property
    def asleep(self) -> bool:
        """Whether it sleeps (or is about to) until woken: no longer in compiled code."""
        return bool(self.control[kernels.ASLEEP])

    def wake(self) -> None:
        """Wake the worker for a job posted to it asleep (:func:`._tick_workers.post_job`)."""
        with self._wake:
            self._wake.notify()

    def start(self, job: Index) -> None:
        """Post one ``run_table`` call, a ``Table.job`` vector (its arrays live until join)."""
        if kernels.post_job(self.control, job):
            self.wake()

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
    """A forked child has none of the parent's threads: it starts its own workers.

    A prepared step that names the parent's (:func:`step_args`) is not used here.
    """
    global _WORKERS_BUSY
    for worker in _WORKERS:
        worker.here = False
    _WORKERS.clear()
    _WORKERS_BUSY = threading.Lock()


def _settle() -> None:
    """At exit, let every worker leave compiled code first (it sleeps ~1 ms after its last job).

    A daemon thread still polling in compiled code while the interpreter tears down could run
    into freed memory; one asleep on its condition cannot.
    """
    deadline = time.monotonic() + 1.0
    for worker in _WORKERS:
        while not worker.asleep and time.monotonic() < deadline:
            time.sleep(_POLL_S)


os.register_at_fork(after_in_child=_after_fork)
atexit.register(_settle)


def _workers(count: int) -> list[_Worker]:
    """The first ``count`` workers, started here if need be (call holding _WORKERS_BUSY)."""
    while len(_WORKERS) < count:
        _WORKERS.append(_Worker(len(_WORKERS) + 1))
    return _WORKERS[:count]


def run_threads(table: Table, threads: int) -> None:
    """``run_table`` of ``table`` in this thread and in threads − 1 workers.

    They claim the simulations from ``table.claims``, opened here before the workers are
    posted the job (its release publishes them).
    """
    with _WORKERS_BUSY:
        workers = _workers(threads - 1)
        _tick_table.open_claims(table.ints)
        for worker in workers:
            worker.start(table.job)
        _run_and_join(table, workers)


def _run_and_join(table: Table, workers: Sequence[_Worker], run: bool = True) -> None:
    """Run the call in this thread (unless ``run`` is False), then wait for every worker."""
    try:
        if run:
            _tick_table.entry()(table.rows, table.ints, table.reals, 0)
    finally:
        errors = []
        for worker in workers:  # every one, so that none is left running into the next call
            try:
                worker.join()
            except BaseException as error:
                errors.append(error)
        if errors:
            raise errors[0]


@functools.cache
def step_entry() -> Any:
    """The compiled entry of :func:`ikservo.sim.loop._tick_workers.step_threads`, resolved once.

    None uncompiled (``IKSERVO_JIT=0``: :func:`run_threads` serves) or where the objects'
    layout it reads is not this process's (:func:`ikservo.sim.loop._tick_arrays.layout_holds`).
    """
    if not COMPILED or not layout_holds():
        return None
    return _tick_table.compiled_entry(kernels.step_threads, (0, 0, 0))


def step_args(table: Table, threads: int) -> tuple[Index, tuple[_Worker, ...]]:
    """The ``args`` vector of :func:`step` for calls of ``table``, and the workers it names."""
    with _WORKERS_BUSY:
        workers = tuple(_workers(threads - 1))
    controls = [worker.control for worker in workers]
    return kernels.threads_args(_tick_step.step_args(table), controls), workers


def step(prepared: PreparedStep, k0: int, setpoints: int) -> bool:
    """A step over several threads in one compiled call (:func:`._tick_workers.step_threads`).

    Args:
        prepared: the step (its call, args, table and workers).
        k0: the first tick.
        setpoints: ``id()`` of the setpoints.

    Returns:
        False, having run nothing, where the setpoints are not what the call takes or the
        workers are not this process's (a forked child): then :func:`run_threads` serves.
    """
    workers = prepared.workers
    if prepared.call is None or not workers or not workers[0].here:
        return False
    with _WORKERS_BUSY:
        try:
            did = prepared.call(prepared.args, k0, setpoints)
        except BaseException:  # Ctrl-C, raised as the call returns: the workers may be running
            for worker in workers:
                worker.wake()  # in case the job went to one asleep: they finish the call
            _run_and_join(prepared.table, workers, run=False)
            raise
        if did == kernels.NOT_TAKEN:
            return False
        if did == kernels.TO_WAKE:
            for worker in workers:
                worker.wake()
        _run_and_join(prepared.table, workers, run=did == kernels.TO_WAKE)
    return True
