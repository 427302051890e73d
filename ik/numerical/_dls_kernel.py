"""The compiled damped-least-squares attempts of :func:`.dls.solve_dls` (see its docstring).

Each attempt iterates Δq = (JᵀJ + λI)⁻¹ Jᵀ e with λ = λ₀‖e‖² (Chan and Lawrence's damping: it
vanishes with the error, so the last steps are Gauss-Newton's even beside a singularity), raised
×5 per rejected trial step. The iterates are not confined to the joint limits: a converged q has
its angles shifted by 2πk into the limits (nearest the attempt's start). A solution outside them
ends the attempt OUTSIDE_LIMITS when the target has as many rows as there are joints or more (a
pose: isolated solutions); a redundant target's (fewer rows, e.g. a position) goes on from q
clipped into the limits, its iterates then projected into them, along which its solutions may
go on. An attempt also stops exhausted (iterations) or stalled (the cost has not halved in a
window, or λ has grown past its bound). Whatever the ending, the q an attempt leaves is inside the
limits and its errors are those of that q. Every loop is bounded, NaN or not.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit
from ikservo.ik.closed_form._closed_form_kernel import wrap_joints
from ikservo.ik.kinematics import error_twist, fk_jacobian_kernel
from ikservo.ik.subproblems import wrap_to_pi

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

CONVERGED, EXHAUSTED, STALLED, BAD_INPUT, OUTSIDE_LIMITS = 0, 1, 2, 3, 4
ENDINGS = 5  # the statuses above: the length of the per-status attempt counts
_LAMBDA_MIN, _LAMBDA_MAX = 1e-12, 1e8  # the damping's floor; past its bound: the attempt stalled
_DAMPING_TRIALS = 64  # λ grows ×5 per trial: from 1e-12 past _LAMBDA_MAX in 29, NaN or not
_WINDOW, _PROGRESS = 4, 0.5  # an attempt stalls when its cost has not halved in 4 iterations


class Arm(NamedTuple):
    """The chain as an attempt reads it.

    Attributes:
        S: the space screw axes (ω, v), (6, n).
        M: the home pose of the tool, (4, 4).
        lower, upper: the joint limits, (n,) each [rad or m].
        revolute: which joints are angles, (n,).
    """

    S: Array
    M: Array
    lower: Array
    upper: Array
    revolute: BoolArray


class Budget(NamedTuple):
    """An attempt's tolerances and bounds.

    Attributes:
        max_iterations: iterations at most.
        tol_p: position tolerance [m].
        tol_r: rotation tolerance [rad].
        step_limit: the largest |Δq| entry of a step [rad or m].
        lam0: λ₀ in λ = λ₀‖e‖².
        top: the first row of the error that is a target: 0 for a pose, 3 for a position.
    """

    max_iterations: int
    tol_p: float
    tol_r: float
    step_limit: float
    lam0: float
    top: int


class Ending(NamedTuple):
    """How an attempt ended.

    Attributes:
        iterations: iterations run.
        status: CONVERGED, EXHAUSTED, STALLED or OUTSIDE_LIMITS.
        position: the position error of the q it left [m].
        rotation: the rotation error of that q [rad] (0 for a position target).
    """

    iterations: int
    status: int
    position: float
    rotation: float


@jit
def _error(S: Array, M: Array, q: Array, T_d: Array, e: Array, J: Array) -> tuple[float, float]:
    """Write e = (log(R_d Rᵀ), p_d − p) (6,) at q, and J (6, n) unless it is (0, 0).

    Returns:
        (‖p − p_d‖ [m], rotation error angle [rad]).
    """
    cols, p = fk_jacobian_kernel(S, M, q, J)
    w, dp = error_twist(cols, p, T_d)
    e[0], e[1], e[2], e[3], e[4], e[5] = w[0], w[1], w[2], dp[0], dp[1], dp[2]
    pos = np.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
    return pos, np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])


@jit
def _all_finite(a: Array) -> bool:
    """Return whether every entry of a (any shape) is finite (NaN fails every comparison)."""
    acc = 0.0
    for x in a.flat:
        acc += x * 0.0
    return acc == 0.0


@jit
def _sq(x: Array) -> float:
    """Return ‖x‖²."""
    acc = 0.0
    for v in x:
        acc += v * v
    return acc


@jit
def _drop_rotation(e: Array, J: Array) -> None:
    """Zero the rotation rows of e (6,) and J (6, n) or (0, 0): a position-only target."""
    e[0] = e[1] = e[2] = 0.0
    for r in range(3 if J.shape[0] == 6 else 0):
        for i in range(J.shape[1]):
            J[r, i] = 0.0


@jit
def _damped_step(J: Array, e: Array, lam: float, dq: Array, A: Array, g: Array) -> None:
    """Solve (JᵀJ + λI) dq = Jᵀe by Cholesky, in place; A (n, n) and g (n,) are scratch."""
    n = J.shape[1]
    for i in range(n):
        acc = 0.0
        for k in range(6):
            acc += J[k, i] * e[k]
        g[i] = acc
        for j in range(i + 1):
            acc = 0.0
            for k in range(6):
                acc += J[k, i] * J[k, j]
            A[i, j] = acc
        A[i, i] += lam
    for j in range(n):  # A = L Lᵀ, L in the lower triangle
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        A[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / A[j, j]
    for i in range(n):  # L y = g
        s = g[i]
        for k in range(i):
            s -= A[i, k] * g[k]
        g[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ dq = y
        s = g[i]
        for k in range(i + 1, n):
            s -= A[k, i] * dq[k]
        dq[i] = s / A[i, i]


@jit
def _into_limits(q: Array, start: Array, lower: Array, upper: Array, revolute: BoolArray) -> bool:
    """Bring q (n,) into the limits, in place; return whether it was inside them up to 2πk shifts.

    Each angle is shifted by 2πk into its limits nearest start (n,) (within LIMIT of a limit:
    onto it); an angle no shift brings inside is taken nearest start and clipped, a slide clipped.
    """
    inside = True
    for i in range(q.shape[0]):
        if not wrap_joints(q, start, lower, upper, revolute, i, i + 1):  # q[i] left as it was
            inside = False
            if revolute[i]:
                q[i] = start[i] + wrap_to_pi(q[i] - start[i])
            q[i] = min(max(q[i], lower[i]), upper[i])
    return inside


@jit
def _attempt(arm: Arm, budget: Budget, T_d: Array, q: Array, history: Array, h0: int) -> Ending:
    """Run one LM attempt from q (n,), in place, recording iterates into history[h0:] if sized.

    The iterates may leave the limits (they are not projected): a converged q is shifted by 2πk
    per angle into them, or, outside them, ends the attempt (a redundant target's is clipped
    into them); iterations that follow a shift (its rounding may have cost the tolerance) or a
    clip are projected into the limits. q is left inside the limits, and the ending's errors
    are those of that q.
    """
    S, M, lower, upper, revolute = arm
    max_iterations, tol_p, tol_r, step_limit, lam0, top = budget
    n = q.shape[0]
    e, e_new, dq, q_new = np.empty(6), np.empty(6), np.empty(n), np.empty(n)
    J, no_j = np.empty((6, n)), np.empty((0, 0))
    N, g = np.empty((n, n)), np.empty(n)
    for i in range(n):
        q[i] = min(max(q[i], lower[i]), upper[i])
    start = q.copy()
    pos, rot = _error(S, M, q, T_d, e, J)
    if top == 3:
        _drop_rotation(e, J)
    cost = _sq(e)
    record = history.shape[0] > 0
    project = False  # after a shift or a clip into the limits, the iterates stay inside them
    outside = False  # it converged outside the limits once (and goes on from a clipped q)
    redundant = 6 - top < n  # fewer target rows than joints: solutions come in families
    recent = np.full(_WINDOW, np.inf)  # cost over the last iterations, for the progress test
    status, it = EXHAUSTED, 0
    for it in range(max_iterations + 1):
        if record:
            history[h0 + it] = q
        if pos < tol_p and (rot < tol_r or top == 3):
            q_new[:] = q
            if not _into_limits(q_new, start, lower, upper, revolute):
                outside = True
                if not redundant:  # its solutions are isolated: none nearer inside the limits
                    status = OUTSIDE_LIMITS
                    break
            same = True
            for i in range(n):
                same = same and q_new[i] == q[i]
            if same:
                return Ending(it, CONVERGED, pos, rot)
            # shifted by 2πk, or (redundant) clipped: from here on the iterates stay inside the
            # limits, where a redundant target's solutions may go on along them
            q[:] = q_new
            pos, rot = _error(S, M, q, T_d, e, J)
            if top == 3:
                _drop_rotation(e, J)
            cost, project = _sq(e), True
            recent[:] = np.inf
            if pos < tol_p and (rot < tol_r or top == 3):
                return Ending(it, CONVERGED, pos, rot)
        if it == max_iterations:
            break
        if cost > _PROGRESS * recent[it % _WINDOW]:  # not halved in _WINDOW iterations: restart
            status = OUTSIDE_LIMITS if outside else STALLED
            break
        recent[it % _WINDOW] = cost
        accepted = False
        lam = max(lam0 * cost, _LAMBDA_MIN)  # NaN fails every comparison below
        for _ in range(_DAMPING_TRIALS):
            _damped_step(J, e, lam, dq, N, g)
            big = 0.0
            for i in range(n):
                big = max(big, abs(dq[i]))
            shrink = step_limit / big if big > step_limit else 1.0
            for i in range(n):
                q_new[i] = q[i] + shrink * dq[i]
                if project:
                    q_new[i] = min(max(q_new[i], lower[i]), upper[i])
            pos_new, rot_new = _error(S, M, q_new, T_d, e_new, no_j)
            if top == 3:
                _drop_rotation(e_new, no_j)
            cost_new = _sq(e_new)
            if cost_new < cost:
                accepted = True
                break
            lam *= 5.0
            if not lam <= _LAMBDA_MAX:  # NaN fails this test too
                break
        if not accepted:
            status = OUTSIDE_LIMITS if outside else STALLED
            break
        q[:] = q_new
        e[:] = e_new
        pos, rot, cost = pos_new, rot_new, cost_new
        fk_jacobian_kernel(S, M, q, J)
        if top == 3:
            _drop_rotation(e, J)
    its = max_iterations if status == EXHAUSTED else it
    _into_limits(q, start, lower, upper, revolute)
    pos, rot = _error(S, M, q, T_d, e, no_j)
    return Ending(its, status, pos, (0.0 if top == 3 else rot))


def pack(S: Array, lower: Array, upper: Array, box_lo: Array, box_hi: Array) -> Array:
    """The chain for :func:`attempts_kernel` as one array (10, n), which it reads back.

    Rows: S (0-5), the limits (6, 7), the restart box (8, 9). One array, not a record: numba
    unboxes a record of five arrays in ~1.5 µs a call, a tenth of a warm-started solve.
    """
    return np.vstack([S, lower, upper, box_lo, box_hi])


@jit
def attempts_kernel(
    P: Array,
    M: Array,
    revolute: BoolArray,
    T_d: Array,
    q: Array,
    first: int,
    attempts: int,
    seed: int,
    max_iterations: int,
    settings: Array,
    top: int,
    history: Array,
    endings: IntArray,
) -> tuple[int, int, int, float, float]:
    """Run attempts first..first+attempts−1; attempt k > 0 starts at a uniform draw in the box.

    P (10, n) is the chain as :func:`pack` packs it (screw axes, limits, restart box); revolute
    (n,) marks the angles; settings are (position tolerance, rotation tolerance, step limit,
    λ₀); ``top`` is 0 for a pose target, 3 for a position. q (n,) holds the start of attempt 0
    (when first is 0) and receives the best q found. endings (ENDINGS,) counts the attempts run
    by status (added to, not reset).

    Returns:
        (iterations, attempts run, status of the last, position error, rotation error) of the best;
        status BAD_INPUT (nothing run) when T_d is not (4, 4), q not (n,), or either not finite.
    """
    shapes_ok = T_d.shape[0] == 4 and T_d.shape[1] == 4 and q.shape[0] == P.shape[1]
    if not (shapes_ok and _all_finite(T_d) and (first > 0 or _all_finite(q))):
        return 0, 0, BAD_INPUT, np.nan, np.nan
    n = q.shape[0]
    arm, box_lo, box_hi = Arm(P[:6], M, P[6], P[7], revolute), P[8], P[9]
    budget = Budget(max_iterations, settings[0], settings[1], settings[2], settings[3], top)
    start, best = q.copy(), q.copy()
    best_pos, best_rot, total, status = np.inf, np.inf, 0, EXHAUSTED
    h0, seeded = 0, False
    for k in range(attempts):
        if first + k > 0:
            if not seeded:  # once per call, and only when restarting
                np.random.seed(seed + first)  # noqa: NPY002 (numba's generator: one per thread)
                seeded = True
            for i in range(n):
                start[i] = np.random.uniform(box_lo[i], box_hi[i])  # noqa: NPY002
        its, status, pos, rot = _attempt(arm, budget, T_d, start, history, h0)
        total += its
        h0 += its + 1
        endings[status] += 1
        if top == 3:
            rot = 0.0  # not a target
        if pos + rot < best_pos + best_rot:
            best[:] = start
            best_pos, best_rot = pos, rot
        if status == CONVERGED:
            q[:] = best
            return total, k + 1, status, best_pos, best_rot
    q[:] = best
    return total, attempts, status, best_pos, best_rot
