"""A call of the compiled tick: its records as one table, and the kernels that run it.

numba unboxes every array a kernel is passed: a :class:`~ikservo.sim.loop._tick.Call` of ~60
arrays costs 22 µs a call, five servo ticks of one simulation. So a call passes one int64 table
(M, 4), a row per array (its address, then its shape) or scalar (its value), and the kernel
rebuilds the records as views of those addresses. :data:`LAYOUT` is the one declaration of the
rows: each record's fields in order, by kind; :func:`pack` writes them in that order (and checks
each array against its kind) and :func:`record` reads them back, in Python and in compiled code.
Adding an array to the tick is adding it to its record and its kind here.

In compiled code :func:`record` is its constructor call written out from LAYOUT, inlined by LLVM
(``forceinline``): the views it makes own no memory, and seeing that, LLVM drops the reference
counts numba gives every array of a record at each use; out of line they cost a third of a tick.
(numba's own ``inline="always"`` of the overload lost the tick's stores: it is not used.)

:func:`run` runs a call's ticks of every simulation in this thread, or over the cores with numba's
``prange`` (its OpenMP threads spin a while after a call, so the next one starts in a few µs);
:func:`step` first copies a step's setpoints into the call's own.
"""

from __future__ import annotations

import typing
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import MjFunctions, floats, longs, octets
from ikservo.controllers._servo_kernel import ServoParams, ServoState
from ikservo.controllers.nominal_track import NominalTrack
from ikservo.controllers.pid import ServoTerms
from ikservo.ik._jit import COMPILED, jit, jit_parallel, prange
from ikservo.sim.loop import _tick as tick
from ikservo.sim.loop._tick import Call

Index = npt.NDArray[np.int64]
Array = npt.NDArray[np.float64]
R = typing.TypeVar("R")


def _all(kind: str, record: Any) -> tuple[str, ...]:
    return (kind,) * len(record._fields)


# Each record's fields in order. An array's kind is its dtype (i: int64, f: float64, u: uint8)
# and rank; "int" and "real" are scalars; a record of records names their classes.
LAYOUT: dict[type[tuple[Any, ...]], tuple[Any, ...]] = {
    MjFunctions: _all("int", MjFunctions),
    tick.Dims: _all("int", tick.Dims),
    tick.Span: ("int", "int", "int", "int", "real", "real"),
    tick.Plant: _all("i1", tick.Plant),
    tick.Wiring: _all("i1", tick.Wiring),
    tick.Events: ("i1", "i1", "i1", "f2"),
    ServoParams: _all("f2", ServoParams),
    ServoState: _all("f2", ServoState),
    tick.Modes: _all("i1", tick.Modes),
    tick.Status: ("i1", "i1", "f1", "i1", "i1", "u1"),
    tick.Setpoints: _all("f2", tick.Setpoints),
    tick.Noise: _all("f3", tick.Noise),
    tick.Trace: _all("f3", tick.Trace),
    ServoTerms: _all("f3", ServoTerms),
    tick.ObserverParams: ("f1", "f2", "real", "f1", "i1"),
    tick.ObserverState: (*("f2",) * 7, "i1", "f2", "f2"),
    tick.Measured: _all("f2", tick.Measured),
    NominalTrack: ("f2", "f2", "f3", "f2", "f3", "f3"),
    Call: tuple(typing.get_type_hints(Call).values()),
}
DTYPES = {"i": np.int64, "f": np.float64, "u": np.uint8}
VIEWS = {"i": longs, "f": floats, "u": octets}


def _rows(kind: Any) -> int:
    """The table rows of a kind or record."""
    return sum(_rows(k) for k in LAYOUT[kind]) if isinstance(kind, type) else 1


class Table(NamedTuple):
    """One call's table: ``rows`` (M, 4) int64, and ``keep``, the arrays it points into."""

    rows: Index
    keep: tuple[Any, ...]


def pack(c: Call) -> Table:
    """The table of a call (see :data:`LAYOUT`).

    Raises:
        TypeError: an array whose dtype, rank or order differs from its kind (named by field).
    """
    values: list[tuple[Any, str, str]] = []

    def flatten(value: Any, kind: Any, name: str) -> None:
        for field, v, k in zip(kind._fields, value, LAYOUT[kind], strict=True):
            at = f"{name}.{field}"
            flatten(v, k, at) if isinstance(k, type) else values.append((v, k, at))

    flatten(c, Call, "call")
    rows = np.ones((len(values), 4), np.int64)
    for r, (v, kind, at) in enumerate(values):
        if kind in ("int", "real"):
            rows[r, 0] = np.float64(v).view(np.int64) if kind == "real" else int(v)
            continue
        if v.dtype != DTYPES[kind[0]] or v.ndim != int(kind[1]) or not v.flags.c_contiguous:
            raise TypeError(f"{at}: need a C-ordered {kind}, got {v.dtype} {v.shape}")
        rows[r, 0] = v.ctypes.data
        rows[r, 1 : 1 + v.ndim] = v.shape
    return Table(rows, tuple(v for v, _, _ in values))


def _view(kind: str, T: Index, r: int) -> Any:
    """Row r of the table as its kind: a scalar, or a view of the array it addresses."""
    if kind == "int":
        return T[r, 0]
    if kind == "real":
        return T[r].view(np.float64)[0]
    return VIEWS[kind[0]](T[r, 0], tuple(T[r, 1 : 1 + int(kind[1])]))


def record(kind: type[R], T: Index, first: int) -> R:
    """The record ``kind`` whose fields are the table's rows from ``first`` on (see LAYOUT)."""
    fields, r = [], first
    for k in LAYOUT[kind]:  # type: ignore[index]
        fields.append(record(k, T, r) if isinstance(k, type) else _view(k, T, r))
        r += _rows(k)
    return kind(*fields)


def _source(kind: str, r: int) -> str:
    """:func:`_view` of row ``first + r`` as compiled source."""
    i = f"first + {r}"
    if kind in ("int", "real"):
        return f"T[{i}, 0]" if kind == "int" else f"T[{i}].view(np.float64)[0]"
    shape = "".join(f"T[{i}, {d}], " for d in range(1, int(kind[1]) + 1))
    return f"{VIEWS[kind[0]].__name__}(T[{i}, 0], ({shape}))"


def _constructor(kind: type[tuple[Any, ...]], r: int = 0) -> str:
    """The source that builds record ``kind`` from the table's rows ``first + r`` on."""
    args = []
    for k in LAYOUT[kind]:
        args.append(_constructor(k, r) if isinstance(k, type) else _source(k, r))
        r += _rows(k)
    return f"{kind.__name__}({', '.join(args)})"


if COMPILED:
    from numba.extending import overload

    @overload(record, jit_options={"nogil": True, "forceinline": True})
    def _compiled_record(kind: Any, T: Any, first: Any) -> Any:
        """:func:`record` in compiled code: its constructor call, written out from LAYOUT."""
        scope = {**globals(), **{k.__name__: k for k in LAYOUT}}
        body = _constructor(kind.instance_class)
        exec(f"def impl(kind: Any, T: Any, first: Any) -> Any:\n    return {body}\n", scope)
        return scope["impl"]


@jit
def count(T: Index) -> int:
    """The simulations of a call."""
    return int(record(Call, T, 0).status.alive.shape[0])


@jit
def _run_sim(T: Index, k0: int, b: np.int64) -> None:
    tick.run_one(record(Call, T, 0), int(b), k0)


@jit_parallel
def _run_threads(T: Index, k0: int) -> None:
    for b in prange(count(T)):
        _run_sim(T, k0, np.int64(b))  # prange's index is unsigned: int64, as the tick's others


@jit
def run(T: Index, k0: int, threads: bool) -> None:
    """Run the call's ticks from tick k0, every simulation in this thread or over the cores."""
    if threads:
        _run_threads(T, k0)
        return
    c = record(Call, T, 0)
    for b in range(c.status.alive.shape[0]):
        tick.run_one(c, b, k0)


def _step(T: Index, k0: int, q: Array, qd: Array, tau_ff: Array, threads: bool) -> bool:
    """:func:`run` after copying a step's setpoints (N, n) into the call's (False: other shapes)."""
    sp = record(Call, T, 0).setpoints
    if q.shape != sp.q.shape or qd.shape != sp.qd.shape or tau_ff.shape != sp.tau_ff.shape:
        return False
    sp.q[:], sp.qd[:], sp.tau_ff[:] = q, qd, tau_ff
    run(T, k0, threads)
    return True


# step() takes C-ordered float64 setpoints, writable or not, and nothing else: numba refuses
# others (TypeError) and compiles no other version. None uncompiled: the caller copies them.
step: Any = None
if COMPILED:
    from numba import njit, types

    _given = types.Array(types.float64, 2, "C", readonly=True)  # a writable array converts
    step = njit(
        types.boolean(types.int64[:, ::1], types.int64, _given, _given, _given, types.boolean),
        cache=True, nogil=True, error_model="numpy",
    )(_step)  # fmt: skip


def take(T: Index, k0: int, setpoints: tick.Setpoints, threads: bool) -> bool:
    """Whether the compiled :data:`step` took the setpoints (C-ordered float64 (N, n)) and ran.

    Three 2-D ndarrays go to the kernel, which refuses another dtype or order (TypeError, in
    ~0.2 ms); anything else is left to the caller to copy at once.
    """
    try:
        q, qd, tau_ff = setpoints
        arrays = q.__class__ is qd.__class__ is tau_ff.__class__ is np.ndarray
        if step is None or not arrays:
            return False
        return q.ndim == qd.ndim == tau_ff.ndim == 2 and step(T, k0, q, qd, tau_ff, threads)
    except (TypeError, ValueError):  # not three arrays of its types: the caller's copy says why
        return False
