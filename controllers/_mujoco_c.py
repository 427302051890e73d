"""MuJoCo's C functions for compiled loops, and MuJoCo's arrays seen from compiled code by address.

The closed loop's kernel (``ikservo.sim.loop._tick``) steps the simulations itself instead of
returning to Python every servo tick. It calls ``mj_step`` and friends by their addresses, passed as
arguments (so numba can cache the kernel: no address is baked into it; ctypes function objects would
cost ~1 µs each to pass), on the same ``mjModel``/``mjData`` structs the Python bindings own, and
reads and writes their arrays through views made from addresses (:func:`floats`). The results are
bit-identical to calling ``mujoco.mj_step`` from Python (a test keeps it so).

The Python objects must outlive every call that uses their addresses (the closed loop keeps
them). :func:`inverse_rows` is ``mj_inverse`` over many rows in one compiled call.

Uncompiled (``IKSERVO_JIT=0``, see :mod:`ikservo.ik._jit`) numba is not imported: the views are
numpy arrays over ctypes buffers and :func:`call` a ctypes call, so the same kernels run as Python.
"""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import COMPILED, jit

if COMPILED:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic
    from numba.np.numpy_support import carray


def _library() -> ctypes.CDLL:
    """The MuJoCo shared library the bindings loaded (the same handle: it is already open)."""
    folder = Path(mujoco.__file__).parent
    pattern = {"darwin": "libmujoco*.dylib", "win32": "mujoco*.dll"}.get(
        sys.platform, "libmujoco.so*"
    )
    candidates = sorted(folder.glob(pattern))
    if not candidates:
        raise ImportError(f"no MuJoCo library ({pattern}) in {folder}")
    return ctypes.CDLL(str(candidates[0]))


class MjFunctions(NamedTuple):
    """Addresses of the MuJoCo functions the kernels call.

    Each but ``mul_m`` is ``f(const mjModel*, mjData*)``, called with :func:`call`; ``mul_m`` is
    ``mj_mulM(m, d, res, vec)`` (res = M(q)·vec, both (nv,)), called with :func:`call_mul`.
    """

    step: int
    fwd_position: int
    fwd_velocity: int
    set_const: int
    inverse: int
    kinematics: int
    com_pos: int
    make_m: int
    mul_m: int


def _functions() -> MjFunctions:
    lib = _library()
    names = (
        "mj_step", "mj_fwdPosition", "mj_fwdVelocity", "mj_setConst", "mj_inverse",
        "mj_kinematics", "mj_comPos", "mj_makeM", "mj_mulM",
    )  # fmt: skip
    addresses = [ctypes.cast(getattr(lib, name), ctypes.c_void_p).value for name in names]
    return MjFunctions(*(int(a or 0) for a in addresses))


FUNCTIONS = _functions()


def address(array: npt.NDArray[Any]) -> int:
    """The address of a contiguous numpy view of MuJoCo memory."""
    if not array.flags.c_contiguous:
        raise ValueError("a strided MuJoCo array cannot be passed by address")
    return int(array.ctypes.data)


if COMPILED:

    def _pointer_cast(element: Any) -> Any:
        """An intrinsic that reinterprets an int64 address as a pointer to ``element``."""
        pointer = types.CPointer(element)  # type: ignore[no-untyped-call]

        def cast(typingctx: Any, addr: Any) -> Any:
            def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
                return builder.inttoptr(args[0], context.get_value_type(pointer))

            return pointer(types.int64), codegen

        return intrinsic(cast)

    _float_pointer: Any = _pointer_cast(types.float64)  # double*
    _int_pointer: Any = _pointer_cast(types.int32)  # int*
    _long_pointer: Any = _pointer_cast(types.int64)  # int64_t*
    _byte_pointer: Any = _pointer_cast(types.uint8)  # uint8_t*

    def _call_model_data(typingctx: Any, fn: Any, model: Any, data: Any) -> Any:
        """Call ``void fn(const mjModel*, mjData*)``, all three given as int64 addresses."""

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            byte_pointer = ir.IntType(8).as_pointer()
            function = ir.FunctionType(ir.VoidType(), [byte_pointer, byte_pointer])
            target = builder.inttoptr(args[0], function.as_pointer())
            pointers = [builder.inttoptr(a, byte_pointer) for a in args[1:]]
            builder.call(target, pointers)
            return context.get_dummy_value()

        return types.void(types.int64, types.int64, types.int64), codegen

    call: Any = intrinsic(_call_model_data)  # call(f, model, data) in compiled code: f(model, data)

    def _call_model_data_out_in(
        typingctx: Any, fn: Any, model: Any, data: Any, res: Any, vec: Any
    ) -> Any:
        """Call ``void fn(const mjModel*, const mjData*, mjtNum*, const mjtNum*)`` (addresses)."""

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            byte_pointer = ir.IntType(8).as_pointer()
            function = ir.FunctionType(ir.VoidType(), [byte_pointer] * 4)
            target = builder.inttoptr(args[0], function.as_pointer())
            builder.call(target, [builder.inttoptr(a, byte_pointer) for a in args[1:]])
            return context.get_dummy_value()

        return types.void(*[types.int64] * 5), codegen

    call_mul: Any = intrinsic(_call_model_data_out_in)  # call_mul(f, m, d, res, vec) = f(m, d, ...)

    @jit
    def floats(addr: int, shape: int | tuple[int, ...]) -> npt.NDArray[np.float64]:
        """A C-ordered float64 view of ``shape`` at ``addr`` (inside compiled code only)."""
        out: npt.NDArray[np.float64] = carray(_float_pointer(addr), shape)
        return out

    @jit
    def longs(addr: int, shape: int | tuple[int, ...]) -> npt.NDArray[np.int64]:
        """A C-ordered int64 view of ``shape`` at ``addr`` (inside compiled code only)."""
        out: npt.NDArray[np.int64] = carray(_long_pointer(addr), shape)
        return out

    @jit
    def octets(addr: int, shape: int | tuple[int, ...]) -> npt.NDArray[np.uint8]:
        """A C-ordered uint8 view of ``shape`` at ``addr`` (inside compiled code only)."""
        out: npt.NDArray[np.uint8] = carray(_byte_pointer(addr), shape)
        return out

    @jit
    def ints(addr: int, size: int) -> npt.NDArray[np.int32]:
        """An int32 view of ``size`` numbers at ``addr`` (inside compiled code only)."""
        out: npt.NDArray[np.int32] = carray(_int_pointer(addr), (size,))
        return out

else:  # uncompiled (IKSERVO_JIT=0): the same views and calls through ctypes, at Python's speed
    _CALL = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
    _CALL_MUL = ctypes.CFUNCTYPE(None, *[ctypes.c_void_p] * 4)

    def call(fn: int, model: int, data: int) -> None:
        """``fn(model, data)``, all three given as addresses."""
        _CALL(int(fn))(int(model), int(data))

    def call_mul(fn: int, model: int, data: int, res: int, vec: int) -> None:
        """``fn(model, data, res, vec)``, all five given as addresses."""
        _CALL_MUL(int(fn))(int(model), int(data), int(res), int(vec))

    def _view(kind: Any, addr: int, shape: int | tuple[int, ...]) -> Any:
        size = int(np.prod(shape))
        if size == 0:  # an empty view may have no address
            return np.zeros(shape, np.dtype(kind))
        return np.ctypeslib.as_array((kind * size).from_address(int(addr))).reshape(shape)

    def floats(addr: int, shape: int | tuple[int, ...]) -> npt.NDArray[np.float64]:
        """A C-ordered float64 view of ``shape`` at ``addr``."""
        return _view(ctypes.c_double, addr, shape)  # type: ignore[no-any-return]

    def longs(addr: int, shape: int | tuple[int, ...]) -> npt.NDArray[np.int64]:
        """A C-ordered int64 view of ``shape`` at ``addr``."""
        return _view(ctypes.c_int64, addr, shape)  # type: ignore[no-any-return]

    def octets(addr: int, shape: int | tuple[int, ...]) -> npt.NDArray[np.uint8]:
        """A C-ordered uint8 view of ``shape`` at ``addr``."""
        return _view(ctypes.c_uint8, addr, shape)  # type: ignore[no-any-return]

    def ints(addr: int, size: int) -> npt.NDArray[np.int32]:
        """An int32 view of ``size`` numbers at ``addr``."""
        return _view(ctypes.c_int32, addr, (size,))  # type: ignore[no-any-return]


WARNINGS = int(mujoco.mjtWarning.mjNWARNING)  # mjData.warning[i] = {int lastinfo; int number}


def warning_address(data: mujoco.MjData) -> int:
    """Address of ``data.warning[0].number``; the counters follow every 2 ints."""
    number = data.warning.number
    if number.strides[0] != 8 or number.dtype != np.int32:
        raise ImportError("this MuJoCo's mjWarningStat layout is not {int lastinfo; int number}")
    return int(number.ctypes.data)


class Scratch(NamedTuple):
    """A scratch ``mjData`` for compiled calls: its address and those of the arrays they use."""

    model: int
    data: int
    qpos: int
    qvel: int
    qacc: int
    qfrc_inverse: int
    qfrc_bias: int
    nq: int
    nv: int


def scratch(model: mujoco.MjModel, data: mujoco.MjData) -> Scratch:
    """The addresses of ``data`` (keep both objects alive while they are used)."""
    return Scratch(
        model._address, data._address, address(data.qpos), address(data.qvel),
        address(data.qacc), address(data.qfrc_inverse), address(data.qfrc_bias), model.nq,
        model.nv,
    )  # fmt: skip


@jit
def inverse_rows(
    fn: int, s: Scratch, qpos_adr: npt.NDArray[np.int64], dof_adr: npt.NDArray[np.int64],
    q: npt.NDArray[np.float64], qd: npt.NDArray[np.float64], qdd: npt.NDArray[np.float64],
    tau_inverse: npt.NDArray[np.float64], tau_bias: npt.NDArray[np.float64],
) -> None:  # fmt: skip
    """mj_inverse at each row (q, q̇, q̈) (K, n) of the chain's joints: qfrc_inverse and qfrc_bias.

    The other joints keep the scratch data's values; its qacc starts at zero.
    """
    qpos, qvel = floats(s.qpos, s.nq), floats(s.qvel, s.nv)
    qacc = floats(s.qacc, s.nv)
    inverse, bias = floats(s.qfrc_inverse, s.nv), floats(s.qfrc_bias, s.nv)
    qacc[:] = 0.0
    for k in range(q.shape[0]):
        for j in range(qpos_adr.shape[0]):
            qpos[qpos_adr[j]], qvel[dof_adr[j]], qacc[dof_adr[j]] = q[k, j], qd[k, j], qdd[k, j]
        call(fn, s.model, s.data)
        for j in range(dof_adr.shape[0]):
            tau_inverse[k, j], tau_bias[k, j] = inverse[dof_adr[j]], bias[dof_adr[j]]
