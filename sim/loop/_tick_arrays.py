"""A tuple of numpy arrays seen from compiled code by its object's address (``id(...)``).

:meth:`ikservo.sim.loop.closed_loop.ClosedLoop.step` takes a tuple of three setpoint arrays per
call, on a servo tick of 2.5 µs of one simulation. Passed as three arrays, checked in Python (the
kind of each, its dtype, its shape) or by numba's dispatch, they cost 0.3-0.6 µs a call; here only
the tuple's address goes to the kernel, which checks and reads the objects themselves:

- any object: CPython's head, ``ob_refcnt`` and ``ob_type`` (8-byte words 0 and 1);
- a tuple (``PyTupleObject``): ``ob_size`` (word 2), then the items' addresses;
- an array (``PyArrayObject_fields``, numpy's ``ndarraytypes.h``, part of numpy's C ABI):
  ``data``, ``nd`` (a C int), ``dimensions``, ``strides``, ``base``, ``descr`` (words 2-7).

Each field is read only once the object's type is known to have it. :func:`layout_holds` checks
these offsets against Python's and numpy's own answers once per process; where they do not hold
(another interpreter build), the caller does not use the kernel that reads them. The caller keeps
the tuple alive during the call (its items then are too: a tuple cannot change).
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from ikservo.controllers._mujoco_c import longs
from ikservo.ik._jit import jit_inline

TYPE, SIZE, ITEMS = 1, 2, 3  # words of any object, and of a tuple
DATA, NDIM, SHAPE, STRIDES, DESCR = 2, 3, 4, 5, 7  # words of an array
FLOAT64 = np.dtype(np.float64)
# The objects the kernels compare with, in this order: the array type, float64, and the two
# kinds of tuple taken (a plain tuple and one NamedTuple class, given by the caller).
ARRAY, F64, TUPLE, NAMED = range(4)
IDENTITIES = NAMED + 1  # the length of identities()


def identities(named: type[tuple[object, ...]]) -> np.ndarray:
    """The addresses the kernels compare with (ARRAY, F64, TUPLE, NAMED), int64."""
    return np.array([id(np.ndarray), id(FLOAT64), id(tuple), id(named)], np.int64)


def _words(obj: object, count: int) -> list[int]:
    return list((ctypes.c_int64 * count).from_address(id(obj)))


@functools.cache
def layout_holds() -> bool:
    """Whether this process's tuples and arrays have the layout the kernels read."""
    probe = np.zeros((3, 4))[:, 1:]
    pair = (probe, FLOAT64)
    words = _words(probe, DESCR + 1)
    shape = (ctypes.c_int64 * 2).from_address(words[SHAPE])
    strides = (ctypes.c_int64 * 2).from_address(words[STRIDES])
    return bool(
        _words(pair, ITEMS + 2) == [*_words(pair, 1), id(tuple), 2, id(probe), id(FLOAT64)]
        and words[TYPE] == id(np.ndarray)
        and words[DATA] == probe.ctypes.data
        and words[NDIM] & 0xFFFFFFFF == probe.ndim
        and tuple(shape) == probe.shape
        and tuple(strides) == probe.strides
        and words[DESCR] == id(probe.dtype) == id(FLOAT64)
    )


@jit_inline
def triple(obj: int, ids: np.ndarray) -> tuple[int, int, int]:
    """The items' addresses of the 3-tuple at ``obj`` (a tuple or of the NAMED class), else 0s."""
    kind = longs(obj, TYPE + 1)[TYPE]
    if kind not in (ids[TUPLE], ids[NAMED]) or longs(obj, SIZE + 1)[SIZE] != 3:
        return 0, 0, 0
    words = longs(obj, ITEMS + 3)
    return int(words[ITEMS]), int(words[ITEMS + 1]), int(words[ITEMS + 2])


@jit_inline
def c_matrix(obj: int, ids: np.ndarray, rows: int, cols: int) -> int:
    """The data address of the C-ordered float64 ``rows`` × ``cols`` ``numpy.ndarray`` at ``obj``.

    0 if it is not one (or ``obj`` is 0): an instance of a subclass, another dtype, rank, shape
    or order.
    """
    if obj == 0 or longs(obj, TYPE + 1)[TYPE] != ids[ARRAY]:
        return 0
    head = longs(obj, DESCR + 1)
    if head[DESCR] != ids[F64] or head[NDIM] & 0xFFFFFFFF != 2:
        return 0
    shape, strides = longs(head[SHAPE], 2), longs(head[STRIDES], 2)
    if shape[0] != rows or shape[1] != cols:
        return 0
    if (rows > 1 and strides[0] != 8 * cols) or (cols > 1 and strides[1] != 8):
        return 0
    return int(head[DATA])
