"""The position + approach-angle task of 4-DOF arms, compiled: its rows, error, rates and solver.

The task is y(q) = (p(q), φ(q)) (4-D): the tool point and the approach angle φ of the tool's z
axis a(q), measured as :func:`ikservo.ik.closed_form._arm4dof_kernel.direction_approach` does (the
angle of a below the plane normal to axis 1, from the side of the tool point). Its Jacobian is 4 ×
n: the ṗ rows of the world-frame Jacobian and the approach row nᵀJ_ω, n = up × r̂ (± the pitch
axis): φ̇ = n·ω. The desired φ is :attr:`Task.phi` when it is held, else the target pose's own (its
tool z axis at its tool point), with φ̇_d = n_d·ω_d and φ̈_d = n_d·ω̇_d + ṅ_d·ω_d (ṅ_d by a
directional difference along (ω_d, ṗ_d), as J̇q̇ is). Pose and position tasks use the twist rows
(:mod:`ikservo.ik.tracking._tick_ik`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit
from ikservo.ik.closed_form._arm4dof_kernel import direction_approach
from ikservo.ik.closed_form._closed_form_kernel import vec
from ikservo.ik.kinematics import fk_jacobian_kernel
from ikservo.ik.subproblems import Vec, add, cross, dot, rotate, scale, sub, wrap_to_pi
from ikservo.ik.velocity import damped_apply, damped_solve, damping_for

Array = npt.NDArray[np.float64]
ROWS = 4  # p (3) and φ
_H = 1e-7  # [s] step of the directional differences (as ikservo.ik.tracking._tick_ik's)


class Task(NamedTuple):
    """What the per-tick IK tracks, for the compiled kernels.

    Attributes:
        approach: True for position + approach angle (4 rows); False for the twist rows that the
            settings' first-row entry selects (pose or position).
        up: axis 1's direction, shape (3,) (zeros for the other tasks).
        base: a point on axis 1 [m], shape (3,).
        x0: the arm's forward direction at θ1 = 0, shape (3,): r̂ when the tool point is on axis 1.
        phi: the approach angle held [rad], or NaN to take each target pose's own.
    """

    approach: bool
    up: Array
    base: Array
    x0: Array
    phi: float


class Iteration(NamedTuple):
    """How :func:`solve` iterates.

    Attributes:
        position_tolerance: converged when ‖p_d − p‖ is below this [m] ...
        approach_tolerance: ... and |φ_d − φ| below this [rad].
        iterations: the iteration cap.
        threshold: ε of the damped pseudoinverse (0: the undamped Newton-Raphson step).
        max_damping: λ_max of the damped pseudoinverse.
        step_limit: largest joint change per iteration [rad or m] (the step is scaled down).
        project: clip q into the joint limits after every step (damped least squares).
    """

    position_tolerance: float
    approach_tolerance: float
    iterations: int
    threshold: float
    max_damping: float
    step_limit: float
    project: bool


@jit
def forward(task: Task, q: Array) -> Vec:
    """The arm's forward direction at θ1 = q[0]."""
    return rotate(vec(task.up), q[0], vec(task.x0))


@jit
def desired(task: Task, T: Array, V: Array, A: Array, forward: Vec) -> tuple[float, float, float]:
    """(φ_d [rad], φ̇_d [rad/s], φ̈_d [rad/s²]) of a target pose T (4, 4) with twist V and A (6,)."""
    if np.isfinite(task.phi):
        return task.phi, 0.0, 0.0
    up, base = vec(task.up), vec(task.base)
    a, p = (T[0, 2], T[1, 2], T[2, 2]), (T[0, 3], T[1, 3], T[2, 3])
    w, dw, v = (V[0], V[1], V[2]), (A[0], A[1], A[2]), (V[3], V[4], V[5])
    phi, n = direction_approach(up, base, a, p, forward)
    _, n2 = direction_approach(up, base, add(a, scale(_H, cross(w, a))), add(p, scale(_H, v)),
                               forward)  # fmt: skip
    return phi, dot(n, w), dot(n, dw) + dot(scale(1.0 / _H, sub(n2, n)), w)


@jit
def rows(S: Array, M: Array, q: Array, task: Task, J: Array, Jt: Array) -> tuple[float, Vec]:
    """Write J (6, n) and the task Jacobian Jt (4, n) at q; return (φ(q) [rad], p(q) [m])."""
    cols, p = fk_jacobian_kernel(S, M, q, J)
    phi, n = direction_approach(vec(task.up), vec(task.base), cols[2], p, forward(task, q))
    for i in range(q.shape[0]):
        Jt[0, i], Jt[1, i], Jt[2, i] = J[3, i], J[4, i], J[5, i]
        Jt[3, i] = n[0] * J[0, i] + n[1] * J[1, i] + n[2] * J[2, i]
    return phi, p


@jit
def error(T: Array, phi_d: float, phi: float, p: Vec, e: Array) -> tuple[float, float]:
    """Write the task error e (4,) = (p_d − p, φ_d − φ wrapped); return (‖e_p‖ [m], |e_φ| [rad])."""
    for r in range(3):
        e[r] = T[r, 3] - p[r]
    e[3] = wrap_to_pi(phi_d - phi)
    return np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]), abs(e[3])


@jit
def rates(
    S: Array, M: Array, q: Array, T: Array, V: Array, A: Array, settings: Array, task: Task,
    qd: Array, qdd: Array,
) -> tuple[float, float, float, float]:  # fmt: skip
    """Write q̇ = Jt†(ẏ_d + K e) and q̈ = Jt†(ÿ_d − J̇t q̇); return (λ, manipulability, errors).

    settings as :func:`ikservo.ik.tracking._tick_ik.rates` (K, ε, λ_max, ...); the errors are ‖p_d −
    p‖ [m] and |φ_d − φ| [rad].
    """
    n = q.shape[0]
    J, Jt, J2, Jt2 = np.empty((6, n)), np.empty((ROWS, n)), np.empty((6, n)), np.empty((ROWS, n))
    e, x, q2 = np.empty(ROWS), np.empty(ROWS), np.empty(n)
    phi_d, dphi_d, ddphi_d = desired(task, T, V, A, forward(task, q))
    phi, p = rows(S, M, q, task, J, Jt)
    pos, rot = error(T, phi_d, phi, p, e)
    for r in range(3):
        x[r] = V[3 + r] + settings[0] * e[r]
    x[3] = dphi_d + settings[0] * e[3]
    U, sigma, Vt = np.linalg.svd(Jt, full_matrices=False)
    lam, manip, _ = damping_for(sigma, min(ROWS, n), settings[1], settings[2])
    damped_apply(U, sigma, Vt, lam, x, qd)
    for i in range(n):
        q2[i] = q[i] + _H * qd[i]
    rows(S, M, q2, task, J2, Jt2)
    for r in range(ROWS):
        acc = A[3 + r] if r < 3 else ddphi_d
        for i in range(n):
            acc -= (Jt2[r, i] - Jt[r, i]) / _H * qd[i]
        x[r] = acc
    damped_apply(U, sigma, Vt, lam, x, qdd)
    return lam, manip, pos, rot


@jit
def solve(
    S: Array, M: Array, T: Array, task: Task, q: Array, lower: Array, upper: Array,
    how: Iteration,
) -> tuple[bool, int, float, float]:  # fmt: skip
    """Iterate q ← q + Jt†e in place (from the previous setpoint) until the errors are small.

    Returns:
        (converged, iterations, ‖p_d − p‖ [m] and |φ_d − φ| [rad] at the last iterate).
    """
    n = q.shape[0]
    J, Jt, e, dq = np.empty((6, n)), np.empty((ROWS, n)), np.empty(ROWS), np.empty(n)
    still = np.zeros(6)
    phi_d = desired(task, T, still, still, forward(task, q))[0]
    for i in range(how.iterations + 1):
        phi, p = rows(S, M, q, task, J, Jt)
        pos, rot = error(T, phi_d, phi, p, e)
        if pos <= how.position_tolerance and rot <= how.approach_tolerance:
            return True, i, pos, rot
        if i == how.iterations or not (pos < np.inf and rot < np.inf):  # NaN stops here too
            return False, i, pos, rot
        damped_solve(Jt, e, how.threshold, how.max_damping, dq)
        big = np.abs(dq).max()
        shrink = how.step_limit / big if big > how.step_limit else 1.0
        for j in range(n):
            q[j] += shrink * dq[j]
            if how.project:
                q[j] = min(max(q[j], lower[j]), upper[j])
    return False, how.iterations, np.nan, np.nan  # not reached: the loop returns
