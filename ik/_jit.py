"""One typed wrapper around ``numba.njit``, so compiled kernels keep their annotations for mypy.

Kernels are compiled on first call and cached beside the source (``__pycache__``); where that is not
writable numba compiles in memory. Set ``NUMBA_DISABLE_JIT=1`` to run them as plain Python (for
debugging or coverage).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])


def jit(fn: F) -> F:
    """Compile ``fn`` in nopython mode with an on-disk cache; the result has ``fn``'s type."""
    return cast(F, numba.njit(cache=True, nogil=True, error_model="numpy")(fn))


def jit_parallel(fn: F) -> F:
    """As :func:`jit`, with ``numba.prange`` loops spread over the cores (``NUMBA_NUM_THREADS``)."""
    return cast(F, numba.njit(cache=True, nogil=True, parallel=True, error_model="numpy")(fn))
