"""Handing blocks of simulations to other threads without waking them: compiled spin-waits.

A thread that sleeps on a lock takes 50–100 µs to run again once woken on these machines (the
idle core has to be woken too): a one-tick :meth:`sim.closed_loop.ClosedLoop.step` of 64
simulations, 80 µs of work per thread, cost 2.5× the fast path per tick. Here a worker thread
waits in compiled code, without the GIL, polling its :data:`CONTROL` vector for the next job and
running it at once (:func:`serve`); the caller waits for it the same way (:func:`await_done`).
After :data:`SPINS` polls with nothing to do the worker returns to Python to sleep (see
:mod:`sim.threads`), so an idle process does not hold a core for more than about a
millisecond.

A job is one :func:`sim._tick_table.run_table` call, passed by the addresses of its three arrays.
The job's fields are written first and published by a release store of its sequence number; a
worker's acquire load of that number sees them (and the caller's of ``DONE`` sees the results).
"""

from __future__ import annotations

import platform
from typing import Any

import numpy as np
import numpy.typing as npt

from controllers._mujoco_c import floats, longs
from ik._jit import COMPILED, jit
from sim._tick_table import run_table

if COMPILED:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

Index = npt.NDArray[np.int64]

# The control vector of one worker (int64): the job's sequence number (GO), the last one done
# (DONE), and from JOB on the job, a Table.jobs vector: the address and length of the table's
# rows, of the block's ints and of the reals.
GO, DONE, JOB = range(3)
ROWS, ROW_COUNT, INTS, INT_COUNT, REALS, REAL_COUNT = range(JOB, JOB + 6)
CONTROL = JOB + 6
SPINS = 80_000  # polls before giving up (a pause each: about 1 ms here, 0.2–4 ms by the CPU)


if COMPILED:

    def _load_acquire(typingctx: Any, array: Any, i: Any) -> Any:
        """``array[i]`` (int64) as an atomic acquire load: never hoisted out of a polling loop."""

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            kind = signature.args[0]
            view = context.make_array(kind)(context, builder, args[0])
            pointer = builder.gep(view.data, [args[1]])  # a 1-D C-ordered int64 array
            return builder.load_atomic(pointer, "acquire", 8)

        return types.int64(array, i), codegen

    def _store_release(typingctx: Any, array: Any, i: Any, value: Any) -> Any:
        """``array[i] = value`` (int64) as an atomic release store: what precedes it goes first."""

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            kind = signature.args[0]
            view = context.make_array(kind)(context, builder, args[0])
            pointer = builder.gep(view.data, [args[1]])
            builder.store_atomic(args[2], pointer, "release", 8)
            return context.get_dummy_value()

        return types.void(array, i, value), codegen

    def _pause_hint(typingctx: Any) -> Any:
        """The CPU's spin-wait hint (x86 ``pause``, nothing elsewhere): spares the sibling."""

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            if platform.machine().lower() in ("x86_64", "amd64"):
                name, module = "llvm.x86.sse2.pause", builder.module
                hint = module.globals.get(name) or ir.Function(
                    module, ir.FunctionType(ir.VoidType(), []), name
                )
                builder.call(hint, [])
            return context.get_dummy_value()

        return types.void(), codegen

    load_acquire: Any = intrinsic(_load_acquire)
    store_release: Any = intrinsic(_store_release)
    pause: Any = intrinsic(_pause_hint)

else:  # uncompiled (IKSERVO_JIT=0): the GIL orders the plain reads and writes

    def load_acquire(array: Index, i: int) -> int:
        """``array[i]``."""
        return int(array[i])

    def store_release(array: Index, i: int, value: int) -> None:
        """``array[i] = value``."""
        array[i] = value

    def pause() -> None:
        """Nothing."""


@jit
def post(control: Index, i: int, value: int) -> None:
    """``control[i] = value``, published after every earlier write (call from Python)."""
    store_release(control, i, value)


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
        run_table(T, S, R)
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
