"""The compiled tick's arguments as one address table: a kernel call passes three small arrays.

numba unboxes every array of a record it is called with, ~0.1 µs each; the tick reads 57 of them,
which cost more than a servo tick of one simulation (2.5 µs) and made a one-tick
:meth:`ikservo.sim.loop.closed_loop.ClosedLoop.step` 4.6× the planned fast path per tick. Here a
:class:`Table` holds, for each array, its address and shape (one int64 row), and the kernel
rebuilds the records as views of them (:func:`run_table`). The rebuilding and the tick
(:func:`ikservo.sim.loop._tick.run_block`, :func:`ikservo.sim.loop._tick.run_one`) are inlined into
:func:`run_table` (``ikservo.ik._jit.jit_inline``): passed between compiled functions, every array
of a record costs two reference-count calls, about 300 per call (0.8 µs); in one function numba
prunes them, and a call that runs no tick costs 0.36 µs, about what numba's call of any kernel with
three arrays does.

:mod:`ikservo.sim.loop._tick_step` makes the same call for
:meth:`~ikservo.sim.loop.closed_loop.ClosedLoop.step`, taking the step's setpoints by their tuple's
address.

This file is the one place that knows the table's layout: :data:`LAYOUT` names each row's record,
dtype and rank; :func:`pack` writes the rows in that order and checks each array against it, and
:func:`unpack` reads them in the same order. The arrays must outlive the table (``Table.keep``).
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import MjFunctions, floats, longs, octets
from ikservo.controllers._servo_kernel import ServoParams, ServoState
from ikservo.controllers.pid import ServoTerms
from ikservo.ik._jit import COMPILED, jit, jit_inline
from ikservo.sim.loop import _tick as tick
from ikservo.sim.loop._atomics import fetch_add
from ikservo.sim.loop._tick import Loop, Noise, Setpoints, Span, Trace

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.int64]

# Rows of the table, in order: (record, kind of each array); kind = dtype (i: int64, f: float64,
# u: uint8) and rank. The clock holds the first tick of the call, written before each call.
LAYOUT: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("plant", ("i1",) * len(tick.Plant._fields)),
    ("wiring", ("i1",) * len(tick.Wiring._fields)),
    ("events", ("i1", "i1", "i1", "f2")),
    ("params", ("f2",) * len(ServoParams._fields)),
    ("state", ("f2",) * len(ServoState._fields)),
    ("status", ("i1", "i1", "f1", "i1", "i1", "u1")),
    ("modes", ("i2",)),
    ("setpoints", ("f2",) * len(Setpoints._fields)),
    ("noise", ("f3",) * len(Noise._fields)),
    ("trace", ("f3",) * len(Trace._fields)),
    ("terms", ("f3",) * len(ServoTerms._fields)),
    ("now", ("f3",) * len(Trace._fields)),
    ("clock", ("i1",)),
)
KINDS = tuple(kind for _, kinds in LAYOUT for kind in kinds)
CLOCK = len(KINDS) - 1  # the clock's row
JOB_SIZE = 6  # the length of a Table.job vector
LINE = 8  # int64 per cache line: each claim counter has its own

# The int64 scalars, in order: the claims and the span, then the sizes, then MuJoCo's functions.
CLAIMS, THREADS, CHUNK, COUNT, TICKS, END, LAST, PER_SIM = range(8)
DIMS = 8
FUNCTIONS = DIMS + len(tick.Dims._fields)
# The float64 scalars.
HOLD, BOUND = range(2)


class Table(NamedTuple):
    """One kernel call's arguments.

    Attributes:
        rows: (M, 4) int64, per array: address, then its shape (unused dimensions 1).
        ints: the int64 scalars (CLAIMS ... PER_SIM, the sizes, MuJoCo's functions).
        reals: the float64 scalars (HOLD, BOUND).
        claims: int64, one cache line (LINE) per thread's block: the block's first simulation
            no thread has claimed yet in this call (see :func:`run_table`);
            :func:`open_claims` sets them before each call.
        keep: the arrays the rows point into.
        job: the call by address, as a worker thread takes it: the address and length of
            ``rows``, of ``ints`` and of ``reals`` (see :mod:`ikservo.sim.loop._tick_workers`).
    """

    rows: Index
    ints: Index
    reals: Array
    claims: Index
    keep: tuple[Any, ...]
    job: Index


def pack(
    loop: Loop, sp: Setpoints, noise: Noise, trace: Trace, terms: ServoTerms, now: Trace,
    clock: Index, span: Span, threads: int, chunk: int, ticks: int, end: int,
) -> Table:  # fmt: skip
    """The table of a call (the span's k0, k1 and offset come from the clock).

    Args:
        loop: the simulations (see :func:`ikservo.sim.loop._tick.run_one` for this and the next
            five).
        sp: the setpoints.
        noise: the sensor noise.
        trace: the measured state, written.
        terms: the servo's terms, written.
        now: the state after the call, written.
        clock: (1,) int64, the first tick of the next call.
        span: its ``last``, ``per_sim`` and ``hold`` are used.
        threads: the threads that run each call.
        chunk: simulations a thread claims at a time.
        ticks: ticks per call.
        end: no tick at or past this one (k1 = min(k0 + ticks, end)).

    Raises:
        TypeError: an array whose dtype, rank or layout differs from :data:`LAYOUT`.
    """
    records = (
        loop.plant, loop.wiring, loop.events, loop.params, loop.state, loop.status,
        (loop.modes,), sp, noise, trace, terms, now, (clock,),
    )  # fmt: skip
    arrays = [a for record in records for a in record]
    rows = np.ones((len(arrays), 4), np.int64)
    for r, (a, kind) in enumerate(zip(arrays, KINDS, strict=True)):
        dtype = {"i": np.int64, "f": np.float64, "u": np.uint8}[kind[0]]
        if a.dtype != dtype or a.ndim != int(kind[1]) or not a.flags.c_contiguous:
            raise TypeError(f"table row {r}: need a C-ordered {kind}, got {a.dtype} {a.shape}")
        rows[r, 0] = a.ctypes.data
        rows[r, 1 : 1 + a.ndim] = a.shape
    nsim = int(loop.status.alive.shape[0])
    claims = np.zeros(threads * LINE, np.int64)
    head = [claims.ctypes.data, threads, chunk, nsim, ticks, end, span.last, int(span.per_sim)]
    ints = np.array([*head, *loop.dims, *loop.fn], np.int64)
    reals = np.array([span.hold, loop.bound])
    job = np.array([rows.ctypes.data, len(rows), ints.ctypes.data, ints.size, reals.ctypes.data, 2])
    return Table(rows, ints, reals, claims, (*arrays, loop), job)


@jit_inline
def _block_start(block: int, nsim: int, threads: int) -> int:
    """The first simulation of a thread's block (the blocks split nsim as evenly as can be)."""
    return block * nsim // threads


@jit
def open_claims(S: Index) -> None:
    """Set the claims of the table whose ints are S for its next call: none claimed yet."""
    threads = S[THREADS]
    claims = longs(S[CLAIMS], threads * LINE)
    for j in range(threads):
        claims[LINE * j] = _block_start(j, S[COUNT], threads)


@jit_inline
def _i1(T: Index, r: int) -> Index:
    return longs(T[r, 0], T[r, 1])


@jit_inline
def _i2(T: Index, r: int) -> Index:
    return longs(T[r, 0], (T[r, 1], T[r, 2]))


@jit_inline
def _u1(T: Index, r: int) -> npt.NDArray[np.uint8]:
    return octets(T[r, 0], T[r, 1])


@jit_inline
def _f1(T: Index, r: int) -> Array:
    return floats(T[r, 0], T[r, 1])


@jit_inline
def _f2(T: Index, r: int) -> Array:
    return floats(T[r, 0], (T[r, 1], T[r, 2]))


@jit_inline
def _f3(T: Index, r: int) -> Array:
    return floats(T[r, 0], (T[r, 1], T[r, 2], T[r, 3]))


@jit_inline
def unpack_setpoints(T: Index) -> Setpoints:
    """The table's setpoints (see LAYOUT)."""
    return Setpoints(_f2(T, 41), _f2(T, 42), _f2(T, 43))


@jit_inline
def unpack(
    T: Index, S: Index, R: Array
) -> tuple[Loop, Span, Setpoints, Noise, Trace, ServoTerms, Trace]:
    """The records of :func:`._tick.run_one`, as views of the table's arrays (see LAYOUT)."""
    plant = tick.Plant(
        _i1(T, 0), _i1(T, 1), _i1(T, 2), _i1(T, 3), _i1(T, 4), _i1(T, 5), _i1(T, 6), _i1(T, 7),
        _i1(T, 8), _i1(T, 9), _i1(T, 10), _i1(T, 11), _i1(T, 12), _i1(T, 13), _i1(T, 14),
    )  # fmt: skip
    wiring = tick.Wiring(_i1(T, 15), _i1(T, 16), _i1(T, 17))
    events = tick.Events(_i1(T, 18), _i1(T, 19), _i1(T, 20), _f2(T, 21))
    params = ServoParams(
        _f2(T, 22), _f2(T, 23), _f2(T, 24), _f2(T, 25), _f2(T, 26), _f2(T, 27), _f2(T, 28),
        _f2(T, 29), _f2(T, 30),
    )  # fmt: skip
    state = ServoState(_f2(T, 31), _f2(T, 32), _f2(T, 33))
    status = tick.Status(_i1(T, 34), _i1(T, 35), _f1(T, 36), _i1(T, 37), _i1(T, 38), _u1(T, 39))
    modes = _i2(T, 40)
    sp = unpack_setpoints(T)
    noise = Noise(_f3(T, 44), _f3(T, 45))
    trace = Trace(_f3(T, 46), _f3(T, 47))
    terms = ServoTerms(_f3(T, 48), _f3(T, 49), _f3(T, 50), _f3(T, 51), _f3(T, 52), _f3(T, 53))
    now = Trace(_f3(T, 54), _f3(T, 55))
    k0 = _i1(T, CLOCK)[0]
    f, d = FUNCTIONS, DIMS
    fn = MjFunctions(S[f], S[f + 1], S[f + 2], S[f + 3], S[f + 4])
    dims = tick.Dims(S[d], S[d + 1], S[d + 2], S[d + 3], S[d + 4], S[d + 5])
    loop = Loop(fn, plant, dims, wiring, events, params, state, status, modes, R[BOUND])
    per_sim = S[PER_SIM] > 0
    span = Span(k0, min(k0 + S[TICKS], S[END]), S[LAST], per_sim, R[HOLD], k0 if per_sim else 0)
    return loop, span, sp, noise, trace, terms, now


@jit
def run_table(T: Index, S: Index, R: Array, home: int) -> None:
    """:func:`ikservo.sim.loop._tick.run_block` from a :class:`Table`, over blocks claimed in turn.

    The simulations are split into one block per thread. Each thread that runs this call
    claims S[CHUNK] simulations of its ``home`` block at a time until none is left, then what
    is left of the other blocks: a thread that begins late or is held up leaves its share to
    the others (a one-tick step of 64 simulations is ~2.5 µs per simulation). A thread keeps
    its home from call to call (the caller's is 0, a worker's its number), so each
    simulation's data stays in one core's cache but for what is taken over. Each simulation's
    results do not depend on the thread that runs it.
    """
    loop, span, sp, noise, trace, terms, now = unpack(T, S, R)
    threads, chunk, nsim = S[THREADS], S[CHUNK], S[COUNT]
    claims = longs(S[CLAIMS], threads * LINE)
    for j in range(threads):
        block = (home + j) % threads
        end = _block_start(block + 1, nsim, threads)
        b0 = fetch_add(claims, LINE * block, chunk)
        while b0 < end:
            tick.run_block(loop, b0, min(b0 + chunk, end), span, sp, noise, trace, terms, now)
            b0 = fetch_add(claims, LINE * block, chunk)


@functools.cache
def entry() -> Any:
    """The compiled entry of :func:`run_table`, resolved once: it skips numba's dispatch.

    The dispatch checks the argument types on every call; the types here never change.
    """
    rows, ints, reals = np.zeros((1, 4), np.int64), np.zeros(1, np.int64), np.zeros(1)
    return compiled_entry(run_table, (rows, ints, reals, 0))


def compiled_entry(kernel: Any, examples: tuple[Any, ...]) -> Any:
    """The kernel's compiled entry for arguments of the examples' types (uncompiled: itself)."""
    if not COMPILED:
        return kernel
    return kernel.compile(tuple(kernel.typeof_pyval(a) for a in examples))
