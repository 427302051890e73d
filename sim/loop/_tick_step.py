"""A step's kernel call: the setpoints taken by their tuple's address into the table's.

:func:`step_table` is :func:`ikservo.sim.loop._tick_table.run_table` for
:meth:`~ikservo.sim.loop.closed_loop.ClosedLoop.step` in one thread: it takes the step's setpoints
by their tuple's address (see :mod:`ikservo.sim.loop._tick_arrays`) and copies them into the
table's, so a one-tick step of one simulation costs 1.3-1.4× the fast path per tick.
:func:`step_job` and :func:`take_setpoints` serve the threaded step too
(:func:`ikservo.sim.loop._tick_workers.step_threads`).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import floats, longs
from ikservo.ik._jit import jit, jit_inline
from ikservo.sim.loop import _tick as tick
from ikservo.sim.loop._tick import Setpoints
from ikservo.sim.loop._tick_arrays import IDENTITIES, c_matrix, identities, layout_holds, triple
from ikservo.sim.loop._tick_table import CLOCK, COUNT, JOB_SIZE, Table, compiled_entry, unpack

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.int64]


@jit
def step_table(args: int, k0: int, setpoints: int) -> bool:
    """:func:`run_table` from tick k0, after copying a step's setpoints into the table's.

    Args:
        args: the address of an int64 vector: a ``Table.job`` vector, then
            :func:`ikservo.sim.loop._tick_arrays.identities` of :class:`Setpoints`.
        k0: the first tick, written to the clock.
        setpoints: ``id()`` of the setpoints (q, q̇, τ_ff).

    Returns:
        False, having run nothing (but written the clock), unless the setpoints are a tuple or
        a :class:`Setpoints` of three C-ordered float64 ``numpy.ndarray`` of the table's shape
        (checked on their objects: see :mod:`ikservo.sim.loop._tick_arrays`).
    """
    T, S, R, ids = step_job(args, k0)
    loop, span, sp, noise, trace, terms, now = unpack(T, S, R)
    if not take_setpoints(sp, setpoints, ids):
        return False
    tick.run_block(loop, 0, S[COUNT], span, sp, noise, trace, terms, now)
    return True


@jit_inline
def step_job(args: int, k0: int) -> tuple[Index, Index, Array, Index]:
    """The table (rows, ints, reals) and the identities of a :func:`step_args` vector.

    Writes k0 to the table's clock: the step's first tick.
    """
    J = longs(args, JOB_SIZE + IDENTITIES)
    T, S, R = longs(J[0], (J[1], 4)), longs(J[2], J[3]), floats(J[4], J[5])
    longs(T[CLOCK, 0], 1)[0] = k0
    return T, S, R, J[JOB_SIZE:]


@jit_inline
def take_setpoints(sp: Setpoints, setpoints: int, ids: Index) -> bool:
    """Copy the step's setpoints (by ``id()``) into ``sp``, if they are what a kernel takes.

    That is a tuple or a :class:`Setpoints` of three C-ordered float64 ``numpy.ndarray`` of
    ``sp``'s shape, checked on their objects (see :mod:`ikservo.sim.loop._tick_arrays`); otherwise
    nothing is copied.
    """
    rows, cols = sp.q.shape
    q, qd, tau_ff = triple(setpoints, ids)
    a, b = c_matrix(q, ids, rows, cols), c_matrix(qd, ids, rows, cols)
    c = c_matrix(tau_ff, ids, rows, cols)
    if a == 0 or b == 0 or c == 0:
        return False
    sp.q[:] = floats(a, (rows, cols))
    sp.qd[:] = floats(b, (rows, cols))
    sp.tau_ff[:] = floats(c, (rows, cols))
    return True


def step_args(table: Table) -> npt.NDArray[np.int64]:
    """The ``args`` vector of :func:`step_table`: the table's job, then the identities."""
    return np.concatenate([table.job, identities(Setpoints)])


@functools.cache
def step_entry() -> Any:
    """The compiled entry of :func:`step_table` (three integers), resolved once.

    None where the objects' layout it reads is not this process's
    (:func:`ikservo.sim.loop._tick_arrays.layout_holds`).
    """
    return compiled_entry(step_table, (0, 0, 0)) if layout_holds() else None
