"""Atomic int64 operations on numpy arrays for compiled code shared between threads.

Compiled (numba intrinsics emitting LLVM's atomic instructions), the loads and stores are never
hoisted out of a polling loop and order the plain writes around them: what a thread writes
before a release store is seen by a thread whose acquire load reads that store; the
sequentially consistent ones (``_seq``) also keep a store before a later load.
:func:`fetch_add` is one read-modify-write that no other thread's can split.

Uncompiled (``IKSERVO_JIT=0``) they are plain reads and writes, which the GIL orders;
:func:`fetch_add` takes a lock, since the GIL may pass to another thread between its read and
its write.
"""

from __future__ import annotations

import platform
import threading
from typing import Any

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import COMPILED

if COMPILED:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

Index = npt.NDArray[np.int64]

if COMPILED:

    def _pointer(context: Any, builder: Any, kind: Any, array: Any, i: Any) -> Any:
        """The address of ``array[i]`` (a 1-D C-ordered int64 array)."""
        view = context.make_array(kind)(context, builder, array)
        return builder.gep(view.data, [i])

    def _loader(ordering: str) -> Any:
        """An intrinsic ``load(array, i)``: ``array[i]`` as an atomic load of this ordering."""

        def load(typingctx: Any, array: Any, i: Any) -> Any:
            def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
                pointer = _pointer(context, builder, signature.args[0], *args)
                return builder.load_atomic(pointer, ordering, 8)

            return types.int64(array, i), codegen

        return intrinsic(load)

    def _storer(ordering: str) -> Any:
        """An intrinsic ``store(array, i, value)``: ``array[i] = value``, atomic, this ordering."""

        def store(typingctx: Any, array: Any, i: Any, value: Any) -> Any:
            def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
                pointer = _pointer(context, builder, signature.args[0], args[0], args[1])
                builder.store_atomic(args[2], pointer, ordering, 8)
                return context.get_dummy_value()

            return types.void(array, i, value), codegen

        return intrinsic(store)

    def _fetch_add(typingctx: Any, array: Any, i: Any, value: Any) -> Any:
        """``array[i] += value`` in one atomic step (acquire-release); the value before."""

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            pointer = _pointer(context, builder, signature.args[0], args[0], args[1])
            return builder.atomic_rmw("add", pointer, args[2], "acq_rel")

        return types.int64(array, i, value), codegen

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

    load_acquire: Any = _loader("acquire")
    store_release: Any = _storer("release")
    # Sequentially consistent: a store then a load of another place are not reordered, so of
    # two threads that each store a flag and then load the other's, one sees the other's.
    load_seq: Any = _loader("seq_cst")
    store_seq: Any = _storer("seq_cst")
    fetch_add: Any = intrinsic(_fetch_add)
    pause: Any = intrinsic(_pause_hint)

else:
    _RMW = threading.Lock()

    def load_acquire(array: Index, i: int) -> int:
        """``array[i]``."""
        return int(array[i])

    def store_release(array: Index, i: int, value: int) -> None:
        """``array[i] = value``."""
        array[i] = value

    load_seq, store_seq = load_acquire, store_release

    def fetch_add(array: Index, i: int, value: int) -> int:
        """``array[i] += value`` under a lock; the value before."""
        with _RMW:
            before = int(array[i])
            array[i] = before + value
            return before

    def pause() -> None:
        """Nothing."""
