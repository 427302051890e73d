"""The compiled per-tick IK of :mod:`ik.tracking.trajectory` and :mod:`ik.tracking.online`.

Each kernel fills R rows: either R sequential ticks of one target sequence (each warm-started from
the row before: a planned run), or R independent targets (each from its own start: one per
simulation). This file packs the rows: ``out`` (3, R, n) = (q, q̇, q̈) and ``info`` (R, 5) with the
columns below; settings (6,) = (K [1/s], ε, λ_max, position tolerance [m], rotation tolerance
[rad], first task row: 0 for the whole twist, 3 for the linear rows only). The task record
(:class:`ikservo.ik.tracking._task_kernel.Task`) switches to the position + approach-angle rows;
there the rotation column and tolerance are the approach angle's.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit
from ikservo.ik.closed_form import _arm4dof_kernel
from ikservo.ik.closed_form._arm4dof_kernel import Arm4DofGeometry
from ikservo.ik.closed_form._closed_form_kernel import nearest_row
from ikservo.ik.closed_form._puma_batch import nearest_kernel
from ikservo.ik.closed_form._stanford_kernel import MAX_SOLUTIONS, StanfordGeometry, solve_kernel
from ikservo.ik.kinematics import fk_jacobian_kernel
from ikservo.ik.tracking import _task_kernel
from ikservo.ik.tracking._task_kernel import Task
from ikservo.ik.velocity import commanded_twist, damped_apply, damping_for

Array = npt.NDArray[np.float64]

OK, NO_SOLUTION, NOT_CONVERGED, OUTSIDE_LIMITS, TOO_FAR = 0, 1, 2, 3, 4  # reasons
I_REASON, I_POSITION, I_ROTATION, I_DAMPING, I_MANIP = 0, 1, 2, 3, 4  # columns of info
_H = 1e-7  # [s] step of the directional difference for J̇q̇


@jit
def rates(
    S: Array, M: Array, q: Array, T: Array, V: Array, A: Array, settings: Array, task: Task,
    qd: Array, qdd: Array,
) -> tuple[float, float, float, float]:  # fmt: skip
    """Write q̇ = J†(V + K e) and q̈ = J†(A − J̇q̇); return (λ, manipulability, pos, rot errors).

    One SVD of J (its task rows) serves both solves. The position + approach task has its own
    rows (:func:`ikservo.ik.tracking._task_kernel.rates`).
    """
    if task.approach:
        return _task_kernel.rates(S, M, q, T, V, A, settings, task, qd, qdd)
    n = q.shape[0]
    J, J2, q2, x = np.empty((6, n)), np.empty((6, n)), np.empty(n), np.empty(6)
    pos, rot = commanded_twist(S, M, q, T, V, settings[0], J, x)
    top = int(settings[5])
    U, sigma, Vt = np.linalg.svd(np.ascontiguousarray(J[top:]), full_matrices=False)
    lam, manip, _ = damping_for(sigma, min(6 - top, n), settings[1], settings[2])
    damped_apply(U, sigma, Vt, lam, x[top:], qd)
    for i in range(n):
        q2[i] = q[i] + _H * qd[i]
    fk_jacobian_kernel(S, M, q2, J2)
    for r in range(6):
        acc = A[r]
        for i in range(n):
            acc -= (J2[r, i] - J[r, i]) / _H * qd[i]
        x[r] = acc
    damped_apply(U, sigma, Vt, lam, x[top:], qdd)
    return lam, manip, pos, rot


@jit
def judge(reason: int, pos: float, rot: float, settings: Array) -> int:
    """The tick's reason: the solver's, or TOO_FAR when the setpoint misses the pose."""
    if reason != OK:
        return reason
    if not (pos <= settings[3] and rot <= settings[4]):  # NaN fails too
        return TOO_FAR
    return OK


@jit
def _record(
    info: Array, r: int, reason: int, lam: float, manip: float, pos: float, rot: float
) -> None:
    info[r, I_REASON], info[r, I_POSITION], info[r, I_ROTATION] = reason, pos, rot
    info[r, I_DAMPING], info[r, I_MANIP] = lam, manip


@jit
def _tick(
    S: Array, M: Array, q: Array, found: bool, T: Array, V: Array, A: Array, settings: Array,
    task: Task, out: Array, info: Array, r: int,
) -> None:  # fmt: skip
    """Row r of a closed-form kernel: the setpoint q (or the held one), its rates, the record."""
    lam, manip, pos, rot = rates(S, M, q, T[r], V[r], A[r], settings, task, out[1, r], out[2, r])
    out[0, r] = q
    reason = judge(OK if found else NO_SOLUTION, pos, rot, settings)
    _record(info, r, reason, lam, manip, pos, rot)


@jit
def puma_kernel(
    T: Array, V: Array, A: Array, start: Array, sequential: bool, G: Array, S: Array,
    M: Array, settings: Array, task: Task, out: Array, info: Array,
) -> None:  # fmt: skip
    """The closed form per row, the branch nearest the previous setpoint (held when none)."""
    prev = start[0].copy()
    for r in range(T.shape[0]):
        if not sequential:
            prev = start[r].copy()
        q, _, _, _, found = nearest_kernel(T[r], prev, G, False)
        if not found:
            q = prev.copy()
        _tick(S, M, q, found > 0, T, V, A, settings, task, out, info, r)
        prev = q


@jit
def stanford_kernel(
    T: Array, V: Array, A: Array, start: Array, sequential: bool, g: StanfordGeometry,
    settings: Array, task: Task, out: Array, info: Array,
) -> None:  # fmt: skip
    """As :func:`puma_kernel`, for the Stanford-type closed form."""
    q_all = np.empty((MAX_SOLUTIONS, 6))
    codes = np.empty(MAX_SOLUTIONS, dtype=np.int64)
    no_residuals = np.empty((0, 2))  # the tick evaluates the chosen q itself
    prev = start[0].copy()
    for r in range(T.shape[0]):
        if not sequential:
            prev = start[r].copy()
        count = solve_kernel(T[r], prev, g, q_all, codes, no_residuals)[0]
        best = nearest_row(q_all, count, prev)
        q = q_all[best].copy() if best >= 0 else prev.copy()
        _tick(g.S, g.M, q, best >= 0, T, V, A, settings, task, out, info, r)
        prev = q


@jit
def arm4dof_kernel(
    T: Array, V: Array, A: Array, start: Array, sequential: bool, g: Arm4DofGeometry,
    settings: Array, task: Task, out: Array, info: Array,
) -> None:  # fmt: skip
    """The 4-DOF closed form at each row's (p, φ_d), the branch nearest the previous setpoint."""
    prev = start[0].copy()
    for r in range(T.shape[0]):
        if not sequential:
            prev = start[r].copy()
        forward = _task_kernel.forward(task, prev)
        phi_d = _task_kernel.desired(task, T[r], V[r], A[r], forward)[0]
        q = np.empty(4)
        found = _arm4dof_kernel.nearest_kernel(g, T[r, :3, 3].copy(), phi_d, prev, q, False)[0]
        if not found:
            q = prev.copy()
        _tick(g.S, g.M, q, found, T, V, A, settings, task, out, info, r)
        prev = q


@jit
def velocity_kernel(
    T: Array, V: Array, A: Array, start: Array, sequential: bool, S: Array, M: Array,
    settings: Array, task: Task, dt: float, out: Array, info: Array, after: Array,
) -> None:  # fmt: skip
    """q̇ = J†(V + K e) at each row's setpoint, integrated: q_(r+1) = q_r + dt·q̇_r.

    Sequential rows integrate from one to the next; independent rows start at their own start
    and leave q_r + dt·q̇_r in ``after`` (R, n), the next call's start.
    """
    q = start[0].copy()
    for r in range(T.shape[0]):
        if not sequential:
            q = start[r].copy()
        out[0, r] = q
        lam, manip, pos, rot = rates(
            S, M, q, T[r], V[r], A[r], settings, task, out[1, r], out[2, r]
        )
        _record(info, r, judge(OK, pos, rot, settings), lam, manip, pos, rot)
        for i in range(q.shape[0]):
            q[i] += dt * out[1, r, i]
        if after.shape[0] > 0:
            after[r] = q
