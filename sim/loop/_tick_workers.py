"""Handing kernel calls to other threads without waking them: compiled spin-waits.

A thread that sleeps on a lock takes 50–100 µs to run again once woken on these machines (the
idle core has to be woken too): a one-tick :meth:`ikservo.sim.loop.closed_loop.ClosedLoop.step` of
64 simulations, 80 µs of work per thread, cost 2.5× the fast path per tick. Here a worker thread
waits in compiled code, without the GIL, polling its :data:`CONTROL` vector for the next job and
running it at once (:func:`serve`); the caller waits for it the same way (:func:`await_done`). After
:data:`SPINS` polls with nothing to do the worker returns to Python to sleep (see
:mod:`ikservo.sim.loop.threads`), so an idle process does not hold a core for more than about a
millisecond.

A job is one :func:`ikservo.sim.loop._tick_table.run_table` call, passed by the addresses of its
three arrays. The job's fields are written first and published by a release store of its sequence
number; a worker's acquire load of that number sees them (and the caller's of ``DONE`` sees the
results).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import floats, longs
from ikservo.ik._jit import jit
from ikservo.sim.loop._atomics import load_acquire, load_seq, pause, store_release, store_seq
from ikservo.sim.loop._tick_arrays import IDENTITIES
from ikservo.sim.loop._tick_step import step_job, take_setpoints
from ikservo.sim.loop._tick_table import JOB_SIZE, open_claims, run_table, unpack_setpoints

Index = npt.NDArray[np.int64]

# The control vector of one worker (int64): the job's sequence number (GO), the last one done
# (DONE), 1 while it sleeps or is about to (ASLEEP), its home block in a call (HOME: the
# caller's is 0), and from JOB on the job, a Table.job vector: the address and length of the
# table's rows, of its ints and of the reals.
GO, DONE, ASLEEP, HOME, JOB = range(5)
ROWS, ROW_COUNT, INTS, INT_COUNT, REALS, REAL_COUNT = range(JOB, JOB + JOB_SIZE)
CONTROL = JOB + JOB_SIZE
SPINS = 80_000  # polls before giving up (a pause each: about 1 ms here, 0.2–4 ms by the CPU)


@jit
def post(control: Index, i: int, value: int) -> None:
    """``control[i] = value``, published after every earlier write (call from Python)."""
    store_release(control, i, value)


@jit
def post_job(control: Index, job: Index) -> bool:
    """Post ``job`` (a Table.job vector) to a worker; whether it is asleep (then wake it).

    The job's number goes last, sequentially consistent, and the ASLEEP mark is read after it:
    a worker that marks itself asleep (:func:`rest`) before this store sees the job, or this
    load sees the mark.
    """
    control[JOB:] = job
    store_seq(control, GO, control[GO] + 1)
    return bool(load_seq(control, ASLEEP) != 0)


@jit
def serve(control: Index, spins: int) -> None:
    """Run each job posted on ``control`` as it comes; return after ``spins`` idle polls."""
    done = control[DONE]
    idle = 0
    while idle < spins:
        go = load_acquire(control, GO)
        if go == done:
            idle += 1
            pause()
            continue
        T = longs(control[ROWS], (control[ROW_COUNT], 4))
        S = longs(control[INTS], control[INT_COUNT])
        R = floats(control[REALS], control[REAL_COUNT])
        run_table(T, S, R, control[HOME])
        done = go
        store_release(control, DONE, done)
        idle = 0


@jit
def await_done(control: Index, job: int, spins: int) -> bool:
    """Poll until job ``job`` of ``control`` is done, at most ``spins`` times; whether it is."""
    for _ in range(spins):
        if load_acquire(control, DONE) >= job:
            return True
        pause()
    return bool(load_acquire(control, DONE) >= job)


@jit
def rest(control: Index) -> bool:
    """Mark the worker asleep, then whether it has no job (it may sleep only then).

    Both sequentially consistent: a :func:`post_job` after this store sees the mark (and its
    caller wakes the worker), or else this load sees the job.
    """
    store_seq(control, ASLEEP, 1)
    return bool(load_seq(control, GO) == load_seq(control, DONE))


# What step_threads did: nothing (the setpoints are not what it takes); all of it; posted the
# jobs, of which one or more went to a worker asleep (wake it, then run the call and join);
# ran its share, with a worker not done after SPINS polls (join).
NOT_TAKEN, ALL_DONE, TO_WAKE, TO_JOIN = range(4)


@jit
def step_threads(args: int, k0: int, setpoints: int) -> int:
    """:func:`ikservo.sim.loop._tick_step.step_table` of a table run by this thread and workers.

    Args:
        args: the address of :func:`threads_args` of the table and the workers.
        k0: the first tick, written to the clock.
        setpoints: ``id()`` of the setpoints (q, q̇, τ_ff).

    Returns:
        What it did (NOT_TAKEN, ALL_DONE, TO_WAKE, TO_JOIN). The caller holds the workers.
    """
    T, S, R, ids = step_job(args, k0)
    if not take_setpoints(unpack_setpoints(T), setpoints, ids):
        return NOT_TAKEN
    open_claims(S)
    head = JOB_SIZE + IDENTITIES  # then the count of workers, then their control vectors
    A = longs(args, head + 1 + longs(args, head + 1)[head])
    controls = A[head + 1 :]
    asleep = False
    for w in range(controls.size):
        asleep |= post_job(longs(controls[w], CONTROL), A[:JOB_SIZE])
    if asleep:
        return TO_WAKE
    run_table(T, S, R, 0)
    for w in range(controls.size):
        control = longs(controls[w], CONTROL)
        if not await_done(control, control[GO], SPINS):
            return TO_JOIN
    return ALL_DONE


def threads_args(step_args: Index, controls: list[Index]) -> Index:
    """The ``args`` vector of :func:`step_threads`: ``step_args``, then the workers' controls."""
    return np.array([*step_args, len(controls), *(c.ctypes.data for c in controls)], np.int64)
