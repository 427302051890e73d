"""Reading setpoints by their objects' addresses (loop._tick_arrays) against Python."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ikservo.sim.loop import _tick_arrays as arrays
from ikservo.sim.loop._tick import Setpoints

IDS = arrays.identities(Setpoints)


@numba.njit(cache=False)
def _read(obj: int, ids: np.ndarray, rows: int, cols: int) -> tuple[int, int, int, int, int, int]:
    a, b, c = arrays.triple(obj, ids)
    fits = arrays.c_matrix(a, ids, rows, cols), arrays.c_matrix(b, ids, rows, cols)
    return a, b, c, *fits, arrays.c_matrix(c, ids, rows, cols)


def _expected(x: object, rows: int, cols: int) -> int:
    """What c_matrix should find: the data of an exact C-ordered float64 array of the shape."""
    if type(x) is not np.ndarray or x.dtype.str != "<f8" or x.shape != (rows, cols):
        return 0
    return int(x.ctypes.data) if x.flags.c_contiguous else 0


def test_the_layout_holds_in_this_process() -> None:
    assert arrays.layout_holds()


_ORDERS: dict[str, Any] = {
    "C": lambda a: a,
    "F": np.asfortranarray,
    "strided": lambda a: np.repeat(a, 2, axis=-1)[..., ::2],
    "read-only": lambda a: np.lib.stride_tricks.as_strided(a, writeable=False),
}
_HOLDERS: dict[str, Any] = {"tuple": tuple, "Setpoints": lambda x: Setpoints(*x), "list": list}


def _array(shape: tuple[int, ...], dtype: Any, order: str) -> np.ndarray:
    return _ORDERS[order](np.arange(np.prod(shape), dtype=dtype).reshape(shape))  # type: ignore[no-any-return]


_ARRAYS = st.builds(
    _array,
    st.sampled_from([(2, 3), (1, 3), (2, 1), (1, 1), (3,), (2, 3, 1), (0, 3)]),
    st.sampled_from(["<f8", ">f8", "<f4", "<i8", np.longdouble]),
    st.sampled_from(list(_ORDERS)),
)
_OTHERS = st.sampled_from([None, 5, 2.0, "abc", b"xyz", [1.0], {"q": 1}, np.float64(1.0)])


@settings(max_examples=300, deadline=None)
@given(
    items=st.lists(st.one_of(_ARRAYS, _OTHERS), min_size=3, max_size=3),
    kind=st.sampled_from(["tuple", "Setpoints", "list"]),
    rows=st.sampled_from([1, 2]),
    cols=st.sampled_from([1, 3]),
)
def test_the_kernel_reads_as_python_sees(items: list[Any], kind: str, rows: int, cols: int) -> None:
    holder = _HOLDERS[kind](items)
    a, b, c, *fits = _read(id(holder), IDS, rows, cols)
    if kind == "list":
        assert (a, b, c, *fits) == (0,) * 6
        return
    assert (a, b, c) == tuple(id(x) for x in items)
    assert fits == [_expected(x, rows, cols) for x in items]


def test_exact_float64_matrices_are_read_and_other_objects_are_no_triple() -> None:
    q, qd, ff = (np.full((2, 3), float(i)) for i in range(3))
    for holder in ((q, qd, ff), Setpoints(q, qd, ff)):
        got = _read(id(holder), IDS, 2, 3)
        assert got == (id(q), id(qd), id(ff), q.ctypes.data, qd.ctypes.data, ff.ctypes.data)
    x = np.zeros((1, 3))
    for obj in (None, 5, "abc", (x, x), (x, x, x, x), [x, x, x], {"a": x}):
        assert _read(id(obj), IDS, 1, 3) == (0,) * 6
