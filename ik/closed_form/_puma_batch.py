"""Calls of the PUMA-type closed form's kernel: one pose, the nearest solution, many poses.

The solver itself is :func:`ikservo.ik.closed_form._puma_kernel.solve_kernel`; these wrap it for
:class:`ikservo.ik.closed_form.puma.PumaIK` (one pose as rows, or as the numbers its typed records
are made of; a batch on this thread or spread over the cores) and for the online tick (the
solution nearest the previous setpoint). Everything here is numba-compiled.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit, jit_parallel, prange
from ikservo.ik.closed_form._closed_form_kernel import nearest_row
from ikservo.ik.closed_form._puma_kernel import (
    MAX_SOLUTIONS,
    NOT_FINITE,
    pose_residual,
    solve_kernel,
)

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

Outputs = tuple[Array, IntArray, Array, IntArray]


@jit
def _outputs(n: int) -> Outputs:
    """Allocate q (n, 8, 6), branch codes (n, 8), errors (n, 8, 2) and info (n, 4)."""
    return (
        np.zeros((n, MAX_SOLUTIONS, 6)),
        np.zeros((n, MAX_SOLUTIONS), dtype=np.int64),
        np.zeros((n, MAX_SOLUTIONS, 2)),
        np.zeros((n, 4), dtype=np.int64),
    )


@jit
def _fill(k: int, T: Array, prev: Array, G: Array, out: Outputs, residuals: bool) -> int:
    """Solve pose k into row k of the outputs; info = (count, dropped, status, flags).

    Returns:
        1 when pose k or its previous q is not finite, else 0.
    """
    q_out, branch_out, err_out, info_out = out
    c, dr, st, fl = solve_kernel(T[k], prev[k], G, q_out[k], branch_out[k], err_out[k], residuals)
    info_out[k, 0], info_out[k, 1], info_out[k, 2], info_out[k, 3] = c, dr, st, fl
    return int(st == NOT_FINITE)


@jit
def solve_many_kernel(T: Array, prev: Array, G: Array, residuals: bool) -> tuple[Outputs, int]:
    """Solve N poses T (N, 4, 4) near prev (N, 6) on this thread (small N: no thread start-up).

    Returns:
        The outputs and how many poses were not finite.
    """
    out = _outputs(T.shape[0])
    bad = 0
    for k in range(T.shape[0]):
        bad += _fill(k, T, prev, G, out, residuals)
    return out, bad


@jit_parallel
def solve_batch_kernel(T: Array, prev: Array, G: Array, residuals: bool) -> tuple[Outputs, int]:
    """Solve N poses T (N, 4, 4) near prev (N, 6), spread over the cores; as solve_many_kernel."""
    out = _outputs(T.shape[0])
    bad = 0
    for k in prange(T.shape[0]):
        bad += _fill(k, T, prev, G, out, residuals)
    return out, bad


@jit
def nearest_kernel(
    T: Array, prev: Array, G: Array, residual: bool = True
) -> tuple[Array, int, float, float, int]:
    """Return the solution nearest to prev: (q (6,), branch code, errors [m, rad], found 0/1).

    Only the chosen solution's residual is computed (:func:`pose_residual`), and only with
    ``residual`` (else NaN: the online tick evaluates the chosen q itself); the errors are zeros
    when nothing is found.
    """
    q = np.empty((MAX_SOLUTIONS, 6))
    branch = np.empty(MAX_SOLUTIONS, dtype=np.int64)
    err = np.empty((MAX_SOLUTIONS, 2))
    count = solve_kernel(T, prev, G, q, branch, err, False)[0]
    if count == 0:
        return np.zeros(6), 0, 0.0, 0.0, 0
    best = nearest_row(q, count, prev)
    position, rotation = pose_residual(G, q[best], T) if residual else (np.nan, np.nan)
    return q[best].copy(), branch[best], position, rotation, 1


@jit
def solve_one_kernel(
    T: Array, prev: Array, G: Array, residuals: bool
) -> tuple[Array, int, int, int]:
    """Solve one pose; return (rows, dropped, status, flags).

    rows (k, 9): q, branch code, position and rotation errors of each solution.
    """
    q = np.zeros((MAX_SOLUTIONS, 6))
    branch = np.zeros(MAX_SOLUTIONS, dtype=np.int64)
    err = np.zeros((MAX_SOLUTIONS, 2))
    count, dropped, status, flags = solve_kernel(T, prev, G, q, branch, err, residuals)
    out = np.empty((count, 9))
    for m in range(count):
        out[m, :6] = q[m]
        out[m, 6], out[m, 7], out[m, 8] = branch[m], err[m, 0], err[m, 1]
    return out, dropped, status, flags


Codes = tuple[int, int, int, int, int, int, int, int]
Errors = tuple[float, float, float, float, float, float, float, float]


@jit
def _numbers(branch: IntArray, err: Array) -> tuple[Codes, Errors, Errors]:
    """Branch codes, position errors [m] and rotation errors [rad] as MAX_SOLUTIONS-tuples (8).

    Returned as tuples of numbers, they reach Python as ints and floats in one step (numba boxes
    a tuple of scalars; an array would need its own object and a ``tolist``). The tuples are
    spelled out, 8 entries each: a test checks that MAX_SOLUTIONS is still 8.
    """
    b, p, r = branch, err[:, 0], err[:, 1]
    return (
        (int(b[0]), int(b[1]), int(b[2]), int(b[3]), int(b[4]), int(b[5]), int(b[6]), int(b[7])),
        (float(p[0]), float(p[1]), float(p[2]), float(p[3]),
         float(p[4]), float(p[5]), float(p[6]), float(p[7])),
        (float(r[0]), float(r[1]), float(r[2]), float(r[3]),
         float(r[4]), float(r[5]), float(r[6]), float(r[7])),
    )  # fmt: skip


@jit
def solve_records_kernel(
    T: Array, prev: Array, G: Array
) -> tuple[Array, Codes, Errors, Errors, int, int, int]:
    """Solve one pose; return the fields of its typed records, as few Python objects as can be.

    Returns:
        (q, codes, position errors, rotation errors, dropped, status, flags): q (k, 6) [rad] holds
        the k solutions inside the joint ranges; codes, position errors [m] and rotation errors
        [rad] are MAX_SOLUTIONS-tuples whose first k entries belong to them (see
        :func:`_numbers`). The same numbers as :func:`solve_one_kernel`'s.
    """
    q = np.zeros((MAX_SOLUTIONS, 6))
    branch = np.zeros(MAX_SOLUTIONS, dtype=np.int64)
    err = np.zeros((MAX_SOLUTIONS, 2))
    count, dropped, status, flags = solve_kernel(T, prev, G, q, branch, err, True)
    codes, position, rotation = _numbers(branch, err)
    return q[:count], codes, position, rotation, dropped, status, flags
