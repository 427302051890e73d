"""The compiled core of the 4-DOF closed form (see :mod:`ik.closed_form.arm4dof` for the method).

Geometry arrives as one :class:`Arm4DofGeometry` record. Plane coordinates (u, v) are along the
arm's forward direction f(θ1) = e^[ω1]θ1 x0 and along ω1, from the point c1 on axis 1; a pitch ψ
turns them as (u, v) → (u cos ψ + v sin ψ, −u sin ψ + v cos ψ). Everything here is
numba-compiled.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit
from ikservo.ik.closed_form._closed_form_kernel import nearest_row, vec, wrap_joints
from ikservo.ik.kinematics import fk_kernel
from ikservo.ik.lie import rotation_angle
from ikservo.ik.subproblems import Vec, cross, dot, norm, rotate, scale, sp1, sub, wrap_to_pi
from ikservo.ik.tolerances import GEOMETRY  # [m] distance to the elbow's reach, and to axis 1

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

MAX_SOLUTIONS = 4
MAX_INTERVALS = 64  # reachable approach intervals reported per target, at most
GRID = 1441  # approach angles sampled over [−π, π] (0.25° apart) before each edge is bisected
BISECTIONS = 60  # halvings of a 0.25° bracket: the edges of the reachable set to float precision
_NO_POSE = np.zeros((0, 0))  # no target pose: errors against the approach direction
# flags
ON_AXIS_1, ELBOW_COINCIDE = 1, 2
# branch code bits
OVER, DOWN = 2, 1


class Arm4DofGeometry(NamedTuple):
    """The chain's geometry as the kernel reads it (at q = 0, world frame unless noted).

    Attributes:
        w1: axis 1's direction ("up"), shape (3,).
        w2: axis 2's direction (the pitch axis at θ1 = 0), shape (3,).
        x0: the forward direction at θ1 = 0, ω2 × ω1, shape (3,).
        c1: a point on axis 1 [m], shape (3,).
        plane: plane coordinates of axes 2, 3, 4 and the tool point [m], shape (4, 2).
        sense: s3, s4, the sense (±1) of axes 3 and 4 against axis 2, shape (2,).
        S: the space screw axes, shape (6, 4) (residuals by PoE).
        M: the tool pose, shape (4, 4).
        lower: lower joint limits [rad], shape (4,) (−inf where unlimited).
        upper: upper joint limits [rad], shape (4,).
        revolute: all True, shape (4,).
        phi0: the approach angle at q = 0 [rad].
    """

    w1: Array
    w2: Array
    x0: Array
    c1: Array
    plane: Array
    sense: Array
    S: Array
    M: Array
    lower: Array
    upper: Array
    revolute: BoolArray
    phi0: float


@jit
def _turn(u: float, v: float, c: float, s: float) -> tuple[float, float]:
    """Turn plane coordinates (u, v) by a pitch with cos c and sin s."""
    return u * c + v * s, -u * s + v * c


@jit
def plane_points(g: Arm4DofGeometry, q: Array) -> Array:
    """Plane coordinates of axes 2, 3, 4 and the tool point at q (4,), shape (4, 2) [m]."""
    out = g.plane.copy()
    angle = 0.0
    for k in range(3):
        angle += q[1] if k == 0 else g.sense[k - 1] * q[k + 1]
        du, dv = _turn(g.plane[k + 1, 0] - g.plane[k, 0], g.plane[k + 1, 1] - g.plane[k, 1],
                       np.cos(angle), np.sin(angle))  # fmt: skip
        out[k + 1, 0], out[k + 1, 1] = out[k, 0] + du, out[k, 1] + dv
    return out


@jit
def label_code(g: Arm4DofGeometry, q: Array) -> int:
    """Return the branch code of q (4,): OVER + DOWN bits (see :mod:`ik.closed_form.arm4dof`)."""
    P = plane_points(g, q)
    over = P[3, 0] < 0.0
    side = (P[2, 0] - P[0, 0]) * (P[1, 1] - P[0, 1]) - (P[2, 1] - P[0, 1]) * (P[1, 0] - P[0, 0])
    up = side < 0.0 if over else side > 0.0  # turning u to r̂ flips the cross product's sign
    return OVER * int(over) + DOWN * int(not up)


@jit
def approach_of(g: Arm4DofGeometry, q: Array) -> float:
    """Return the approach angle φ [rad] of q (4,), in [−π, π)."""
    psi = q[1] + g.sense[0] * q[2] + g.sense[1] * q[3]
    over = plane_points(g, q)[3, 0] < 0.0
    return wrap_to_pi(np.pi - psi - g.phi0 if over else psi + g.phi0)


@jit
def direction_approach(up: Vec, base: Vec, a: Vec, p: Vec, forward: Vec) -> tuple[float, Vec]:
    """The approach angle φ [rad] of a tool direction a at the tool point p, and its rate axis n.

    φ is the angle of a below the plane normal to axis 1 (direction ``up``, through ``base``),
    seen from the side of p: φ = atan2(−a·up, ±‖a_h‖), a_h the horizontal part of a, signed + when
    it points away from axis 1 towards p (r̂). For a direction in the arm's plane this is the
    module's φ (a = cos φ r̂ − sin φ up); any other direction gets the angle of its elevation, so
    a tool orientation held in the world frame keeps its φ wherever p goes. The rate axis is
    n = up × u, u = ±a_h/‖a_h‖ (r̂ when a is vertical): φ̇ = ω·n for an angular velocity ω, to first
    order. ``forward`` stands for r̂ when p is on axis 1 (unit, horizontal).
    """
    rel = sub(p, base)
    rh = sub(rel, scale(dot(rel, up), up))
    length = norm(rh)
    r_hat = scale(1.0 / length, rh) if length > GEOMETRY else forward
    a_up = dot(a, up)
    ah = sub(a, scale(a_up, up))
    horizontal = norm(ah)
    if horizontal > 1e-12:
        sign = 1.0 if dot(ah, r_hat) >= 0.0 else -1.0
        u = scale(sign / horizontal, ah)
        horizontal *= sign
    else:
        u = r_hat
    return float(np.arctan2(-a_up, horizontal)), cross(up, u)


@jit
def arm_angles(g: Arm4DofGeometry, U: float, V: float, psi: float, root: float, q: Array) -> float:
    """Write θ2, θ3, θ4 of one elbow root (±1) into q[1:] for the tool point at (U, V).

    Returns:
        The gap [m] inside the shoulder-wrist annulus (< 0: the wrist is out of reach).
    """
    P = g.plane
    lt_u, lt_v = _turn(P[3, 0] - P[2, 0], P[3, 1] - P[2, 1], np.cos(psi), np.sin(psi))
    Du, Dv = U - lt_u - P[0, 0], V - lt_v - P[0, 1]
    l2u, l2v, l3u, l3v = P[1, 0] - P[0, 0], P[1, 1] - P[0, 1], P[2, 0] - P[1, 0], P[2, 1] - P[1, 1]
    d, L2, L3 = np.hypot(Du, Dv), np.hypot(l2u, l2v), np.hypot(l3u, l3v)
    # 1 − cos and 1 + cos of the elbow angle, factored to keep their digits near the boundary
    one_m = (L2 + L3 - d) * (L2 + L3 + d) / (2.0 * L2 * L3)
    one_p = (d - abs(L2 - L3)) * (d + abs(L2 - L3)) / (2.0 * L2 * L3)
    sigma = np.arctan2(root * np.sqrt(max(one_m * one_p, 0.0)), 1.0 - one_m)
    sigma -= np.arctan2(l2v, l2u) - np.arctan2(l3v, l3u)
    eu, ev = _turn(l3u, l3v, np.cos(sigma), np.sin(sigma))
    t2 = np.arctan2(l2v + ev, l2u + eu) - np.arctan2(Dv, Du)
    q[1], q[2], q[3] = t2, g.sense[0] * sigma, g.sense[1] * (psi - t2 - sigma)
    return float(min(L2 + L3 - d, d - abs(L2 - L3)))


@jit
def _plane_target(g: Arm4DofGeometry, p: Array, t1: float) -> tuple[float, float]:
    """(U, V): p in the arm's plane at θ1 [m]."""
    rel = sub(vec(p), vec(g.c1))
    return dot(rel, rotate(vec(g.w1), t1, vec(g.x0))), dot(rel, vec(g.w1))


@jit
def branches(g: Arm4DofGeometry, p: Array, t1_prev: float) -> tuple[int, float, bool]:
    """(number of branches, θ1 of the front branch, p on axis 1); the other is θ1 + π, over."""
    w1, rel = vec(g.w1), sub(vec(p), vec(g.c1))
    if norm(sub(rel, scale(dot(w1, rel), w1))) < GEOMETRY:
        return 1, t1_prev, True
    return 2, sp1(w1, vec(g.x0), rel), False


@jit
def _feasible(
    g: Arm4DofGeometry, p: Array, t1: float, over: bool, root: float, phi: float, q: Array
) -> bool:
    """Whether one branch reaches p at φ with every joint inside its range (q: scratch (4,))."""
    U, V = _plane_target(g, p, t1)
    q[0] = t1
    gap = arm_angles(g, U, V, np.pi - phi - g.phi0 if over else phi - g.phi0, root, q)
    return gap >= -GEOMETRY and wrap_joints(q, q, g.lower, g.upper, g.revolute, 0, 4)


@jit
def solve_at_kernel(
    g: Arm4DofGeometry,
    p: Array,
    phi: float,
    prev: Array,
    t1s: Array,
    overs: BoolArray,
    T: Array,
    q_out: Array,
    code_out: IntArray,
    err_out: Array,
) -> tuple[int, int, bool, int]:
    """All solutions at one approach angle φ on the branches (t1s[i], overs[i]) (k,).

    Writes up to 4 solutions into q_out (4, 4) and their errors into err_out (4, 2): the position
    error [m] and, when T is a (4, 4) target pose, the full rotation error, else (T of shape
    (0, 0)) the approach error [rad]. An err_out of shape (0, 2) skips the errors (their FK).

    Returns:
        (count, dropped outside the limits, some branch reached p, flags).
    """
    q = np.empty(4)
    count, dropped, reached, flags = 0, 0, False, 0
    for b in range(t1s.shape[0]):
        t1, over = t1s[b], overs[b]
        U, V = _plane_target(g, p, t1)
        psi = np.pi - phi - g.phi0 if over else phi - g.phi0
        r_hat = rotate(vec(g.w1), t1 + np.pi if over else t1, vec(g.x0))
        a_d = sub(scale(np.cos(phi), r_hat), scale(np.sin(phi), vec(g.w1)))
        for k in range(2):
            q[0] = t1
            gap = arm_angles(g, U, V, psi, 1.0 if k == 0 else -1.0, q)
            if gap < -GEOMETRY:
                break
            reached = True
            if wrap_joints(q, prev, g.lower, g.upper, g.revolute, 0, 4):
                q_out[count] = q
                code_out[count] = label_code(g, q)
                if err_out.shape[0] > 0:
                    err_out[count, 0], err_out[count, 1] = _errors(g, q, p, a_d, T)
                count += 1
            else:
                dropped += 1
            if gap <= GEOMETRY:  # stretched or folded: the two elbow roots coincide
                flags |= ELBOW_COINCIDE
                break
    return count, dropped, reached, flags


@jit
def nearest_kernel(
    g: Arm4DofGeometry, p: Array, phi: float, prev: Array, q: Array, errors: bool = True
) -> tuple[bool, int, float, float]:
    """Write the solution of (p, φ) nearest to prev (4,) (Euclidean) into q (4,).

    Returns:
        (found, its branch code, position error [m], approach error [rad]); the errors are NaN
        without ``errors`` (the online tick, which evaluates the chosen q itself).
    """
    n_branch, t1, _ = branches(g, p, prev[0])
    t1s, overs = np.array([t1, t1 + np.pi])[:n_branch], np.array([False, True])[:n_branch]
    q_all = np.empty((MAX_SOLUTIONS, 4))
    codes = np.empty(MAX_SOLUTIONS, dtype=np.int64)
    err = np.full((MAX_SOLUTIONS if errors else 0, 2), np.nan)
    count = solve_at_kernel(g, p, phi, prev, t1s, overs, _NO_POSE, q_all, codes, err)[0]
    best = nearest_row(q_all, count, prev)
    if best < 0:
        return False, 0, np.nan, np.nan
    q[:] = q_all[best]
    if not errors:
        return True, codes[best], np.nan, np.nan
    return True, codes[best], err[best, 0], err[best, 1]


@jit
def _errors(g: Arm4DofGeometry, q: Array, p: Array, a_d: Vec, T: Array) -> tuple[float, float]:
    """(‖p(q) − p‖ [m], rotation error against T (4, 4), or approach error against a_d [rad])."""
    T_q = fk_kernel(g.S, g.M, q)
    position = np.sqrt((T_q[0, 3] - p[0]) ** 2 + (T_q[1, 3] - p[1]) ** 2 + (T_q[2, 3] - p[2]) ** 2)
    if T.shape[0] == 4:
        R = np.ascontiguousarray(T_q[:3, :3].T) @ np.ascontiguousarray(T[:3, :3])
        return position, rotation_angle(R)
    a = (T_q[0, 2], T_q[1, 2], T_q[2, 2])
    return position, float(np.arctan2(norm(cross(a, a_d)), dot(a, a_d)))


@jit
def range_kernel(g: Arm4DofGeometry, p: Array, t1_prev: float, out: Array) -> int:
    """Write the reachable approach intervals at p into out and return how many.

    out (MAX_INTERVALS, 3) gets one row per interval: branch code, lower φ, upper φ [rad].
    """
    n_branch, t1_front, _ = branches(g, p, t1_prev)
    phi = np.linspace(-np.pi, np.pi, GRID)
    q = np.empty(4)
    n = 0
    for b in range(n_branch):
        over = b == 1
        t1 = t1_front + np.pi if over else t1_front
        for k in range(2):
            root = 1.0 if k == 0 else -1.0
            start, inside, code = phi[0], False, -1
            for i in range(GRID):
                ok = _feasible(g, p, t1, over, root, phi[i], q)
                if ok and code < 0:
                    code = label_code(g, q)
                if ok != inside:
                    if i > 0:
                        a, b_ = phi[i - 1], phi[i]  # bisect the edge between them
                        for _ in range(BISECTIONS):
                            mid = 0.5 * (a + b_)
                            if _feasible(g, p, t1, over, root, mid, q) == inside:
                                a = mid
                            else:
                                b_ = mid
                        edge = a if inside else b_
                    else:
                        edge = phi[0]
                    if inside and n < MAX_INTERVALS:
                        out[n, 0], out[n, 1], out[n, 2] = code, start, edge
                        n += 1
                    start, inside = edge, ok
            if inside and n < MAX_INTERVALS:
                out[n, 0], out[n, 1], out[n, 2] = code, start, phi[-1]
                n += 1
    return n
