"""Compiled helpers the Stanford and 4-DOF closed forms share (and the per-tick IK that calls them).

Joint wrapping into the limits, duplicate detection, the nearest solution, a pose check and the PoE
residual, on caller-owned arrays. The PUMA kernel (:mod:`ikservo.ik.closed_form._puma_kernel`) keeps
its own versions: its limits arrive packed in its geometry rows and it does not snap values within
LIMIT onto a limit, so sharing these would change its results by rounding. Everything here is
numba-compiled.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit
from ikservo.ik.kinematics import fk_kernel
from ikservo.ik.lie import rotation_angle
from ikservo.ik.subproblems import Vec, cross, dot, wrap_to_pi
from ikservo.ik.tolerances import DUPLICATE, LIMIT, ORTHONORMAL

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_TWO_PI = 2.0 * np.pi


@jit
def vec(a: Array) -> Vec:
    """Return a (3,) array as a tuple."""
    return (a[0], a[1], a[2])


@jit
def is_pose(T: Array) -> bool:
    """Whether T (4, 4) is finite with a rotation block (RᵀR = I within ORTHONORMAL, det +1)."""
    for i in range(4):
        for j in range(4):
            if not np.isfinite(T[i, j]):
                return False
    for i in range(3):
        for j in range(3):
            gram = T[0, i] * T[0, j] + T[1, i] * T[1, j] + T[2, i] * T[2, j]
            if abs(gram - (1.0 if i == j else 0.0)) > ORTHONORMAL:
                return False
    x, y, z = vec(T[:3, 0]), vec(T[:3, 1]), vec(T[:3, 2])
    return dot(cross(x, y), z) > 0.0


@jit
def wrap_joints(
    q: Array, prev: Array, lower: Array, upper: Array, revolute: BoolArray, start: int, stop: int
) -> bool:
    """Shift angles start..stop−1 by 2πk into their limits nearest to prev, in place.

    Slides are only checked. A value within LIMIT of a limit (rounding) is moved onto it. Returns
    False when some joint has no value inside its range.
    """
    for i in range(start, stop):
        lo, hi = lower[i] - LIMIT, upper[i] + LIMIT
        if not revolute[i]:
            if not (lo <= q[i] <= hi):
                return False
        else:
            base = prev[i] + wrap_to_pi(q[i] - prev[i])
            best, found = base, lo <= base <= hi
            for k in (-2, -1, 1, 2):
                c = base + k * _TWO_PI
                if lo <= c <= hi and (not found or abs(c - prev[i]) < abs(best - prev[i])):
                    best, found = c, True
            if not found:
                return False
            q[i] = best
        q[i] = min(max(q[i], lower[i]), upper[i])
    return True


@jit
def is_duplicate(q_out: Array, count: int, q: Array) -> bool:
    """Return whether q equals (within DUPLICATE) one of the first ``count`` rows of q_out."""
    for m in range(count):  # loops, not array expressions: no temporary per row (online IK)
        same = True
        for i in range(q.shape[0]):
            if not abs(q_out[m, i] - q[i]) < DUPLICATE:
                same = False
                break
        if same:
            return True
    return False


@jit
def nearest_row(q_out: Array, count: int, prev: Array) -> int:
    """Return the index of the row of q_out[:count] nearest to prev (Euclidean); −1 if none."""
    best, best_d = -1, np.inf
    for m in range(count):
        d = 0.0
        for i in range(prev.shape[0]):
            d += (q_out[m, i] - prev[i]) ** 2
        if d < best_d:
            best, best_d = m, d
    return best


@jit
def pose_residual(S: Array, M: Array, q: Array, T: Array) -> tuple[float, float]:
    """Return (‖p(q) − p_d‖ [m], angle of R(q)ᵀ R_d [rad]) by PoE."""
    T_q = fk_kernel(S, M, q)
    position = np.sqrt(np.sum((T_q[:3, 3] - T[:3, 3]) ** 2))
    R = np.ascontiguousarray(T_q[:3, :3].T) @ np.ascontiguousarray(T[:3, :3])
    return position, rotation_angle(R)
