"""One typed wrapper around ``numba.njit``, so compiled kernels keep their annotations for mypy.

Kernels are compiled on first call and cached beside the source (``__pycache__``); where that is not
writable numba compiles in memory. The IK kernels are plain Python that numba accepts, so they
also run uncompiled, to the same results: with ``IKSERVO_JIT=0`` in the environment when ``ik``
is first imported, :func:`jit` returns the function itself and numba is never imported. That pays
for a single solve (``ikservo ik``: numba's start-up, ~0.5 s, costs more than the solve in
Python), for debugging or coverage (as numba's own ``NUMBA_DISABLE_JIT=1``, which still imports
numba), and for a process that only unpickles and records runs (:mod:`sim.recording.serve`). The
kernels that call MuJoCo by its function pointers and read its arrays by address
(``controllers._mujoco_c``: inverse dynamics in the plan, the closed loop) do that through
ctypes when uncompiled: a scenario runs at Python's speed to the same results within rounding.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])
COMPILED = os.environ.get("IKSERVO_JIT", "1") != "0"
ROOT = Path(__file__).resolve().parents[1]  # the folder holding ik/, controllers/, sim/
# Every module that defines kernels; a kernel calls only kernels of these modules.
KERNEL_SOURCES = ("ik/*.py", "controllers/*.py", "sim/_tick*.py")
_STAMP = "ik/__pycache__/kernel-sources.stamp"


def drop_stale_caches(root: Path = ROOT) -> bool:
    """Remove numba's cached kernels when any kernel source changed; return whether it did.

    numba checks a cached kernel against its own file only: a kernel whose callee in another
    file changed (an edit, an upgrade over an old install) would run the old compiled callee.
    Here every kernel source's size and modification time together name the cache; when they
    change, every cached kernel goes (~0.3 ms of ``stat`` per import). A cache that cannot be
    written is left to numba (it compiles in memory then).
    """
    files = sorted(p for pattern in KERNEL_SOURCES for p in root.glob(pattern))
    signature = "\n".join(
        f"{p.relative_to(root)} {p.stat().st_size} {p.stat().st_mtime_ns}" for p in files
    )
    stamp = root / _STAMP
    try:
        if stamp.read_text() == signature:
            return False
    except OSError:
        pass
    try:
        for folder in {p.parent / "__pycache__" for p in files}:
            for cached in (*folder.glob("*.nbi"), *folder.glob("*.nbc")):
                cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(signature)
    except OSError:
        return False
    return True


if COMPILED:
    import numba

    drop_stale_caches()
    prange: Any = numba.prange
else:
    prange = range


def jit(fn: F) -> F:
    """Compile ``fn`` in nopython mode with an on-disk cache; the result has ``fn``'s type."""
    if not COMPILED:
        return fn
    return cast(F, numba.njit(cache=True, nogil=True, error_model="numpy")(fn))


def jit_inline(fn: F) -> F:
    """As :func:`jit`, and inlined into each compiled caller (numba's ``inline="always"``).

    For functions that take or build records of many arrays (:mod:`sim._tick_table`): across a
    call numba counts a reference per array going in and out of a record (two calls into its
    runtime each), about 300 such calls per servo-loop call, 0.8 µs, a third of a servo tick.
    Inlined, the calls fall in one function and numba's reference-count pruning removes them.
    """
    if not COMPILED:
        return fn
    return cast(F, numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")(fn))


def jit_parallel(fn: F) -> F:
    """As :func:`jit`, with ``numba.prange`` loops spread over the cores (``NUMBA_NUM_THREADS``).

    Call such a kernel only where :func:`use_threads` says so.
    """
    if not COMPILED:
        return fn
    return cast(F, numba.njit(cache=True, nogil=True, parallel=True, error_model="numpy")(fn))


_threads_started = False  # a jit_parallel kernel ran in this process
_threads_forbidden = False  # this process was forked after one ran


def use_threads() -> bool:
    """Whether a :func:`jit_parallel` kernel may run now; if so, it is noted as running.

    Not in a process forked after one ran: with numba's OpenMP layer (GNU OpenMP) such a child
    is ended on its next parallel call ("fork() called from a process already using GNU
    OpenMP"). There the caller runs its serial kernel instead.
    """
    global _threads_started
    _threads_started = _threads_started or not _threads_forbidden
    return not _threads_forbidden


def _after_fork() -> None:
    global _threads_forbidden
    _threads_forbidden = _threads_forbidden or _threads_started


os.register_at_fork(after_in_child=_after_fork)
