"""Paden-Kahan subproblems (Murray, Li & Sastry 1994, §3.2.2) on 3-vectors held as tuples.

The closed-form solvers call these from compiled code thousands of times per pose batch, so every
3-vector is a ``(x, y, z)`` tuple (no allocation) and every function is numba-compiled. Points are
given relative to a point on the axis; an axis is its unit direction ω. Angles are [rad]. Rigid
frames are tuples too (at the end: the joint turns and the residual of a solution's pose).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit

Vec = tuple[float, float, float]
Array = npt.NDArray[np.float64]

# Two branches coincide only when a cosine is ±1 to within rounding: the angles then differ by less
# than √(2·1e-14) ≈ 1.4e-7 rad and taking either costs a residual below 1e-14 of the lengths. A
# wider band would snap reachable targets onto the boundary (a band of 2.5e-9 on the cosine moved
# solutions up to 7e-5 rad and left residuals of 5.6e-10 m).
COS_ROUNDING = 1e-14
_TWO_PI = 2.0 * np.pi


@jit
def row(A: Array, i: int) -> Vec:
    """Return the first three entries of row i of a 2-D array as a tuple (no view is made)."""
    return (A[i, 0], A[i, 1], A[i, 2])


@jit
def add(a: Vec, b: Vec) -> Vec:
    """Return a + b."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@jit
def sub(a: Vec, b: Vec) -> Vec:
    """Return a − b."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@jit
def scale(s: float, a: Vec) -> Vec:
    """Return s·a."""
    return (s * a[0], s * a[1], s * a[2])


@jit
def dot(a: Vec, b: Vec) -> float:
    """Return a · b."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@jit
def cross(a: Vec, b: Vec) -> Vec:
    """Return a × b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@jit
def norm(a: Vec) -> float:
    """Return ‖a‖."""
    return float(np.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]))


@jit
def rotate(w: Vec, theta: float, u: Vec) -> Vec:
    """Return e^[ω]θ u (Rodrigues) for a unit axis ω through the origin."""
    return rotate_cs(w, np.cos(theta), np.sin(theta), u)


@jit
def rotate_cs(w: Vec, c: float, s: float, u: Vec) -> Vec:
    """Return e^[ω]θ u given c = cos θ and s = sin θ."""
    k = dot(w, u) * (1.0 - c)
    wxu = cross(w, u)
    return (
        u[0] * c + wxu[0] * s + w[0] * k,
        u[1] * c + wxu[1] * s + w[1] * k,
        u[2] * c + wxu[2] * s + w[2] * k,
    )


@jit
def mat_vec(R: Array, u: Vec) -> Vec:
    """Return R u for a (≥3, ≥3) array R (only its top-left 3×3 block is read)."""
    return (
        R[0, 0] * u[0] + R[0, 1] * u[1] + R[0, 2] * u[2],
        R[1, 0] * u[0] + R[1, 1] * u[1] + R[1, 2] * u[2],
        R[2, 0] * u[0] + R[2, 1] * u[1] + R[2, 2] * u[2],
    )


@jit
def wrap_to_pi(angle: float) -> float:
    """Return ``angle`` shifted by a multiple of 2π into [−π, π): (angle + π) mod 2π − π.

    (π itself comes out where the modulo rounds up to 2π.) The modulo is a library call; within
    one turn of the range it reduces to one exact step, taken here instead, to the same bit:
    x mod 2π is x on [0, 2π), x − 2π on [2π, 4π) (exact: x ≤ 2·2π) and x + 2π on [−2π, 0) (the
    modulo's own last step). NaN and farther angles take the modulo.
    """
    x = angle + np.pi
    if x < 0.0:
        if x >= -_TWO_PI:
            return (x + _TWO_PI) - np.pi
    elif x < _TWO_PI:
        return x - np.pi
    elif x < 2.0 * _TWO_PI:
        return (x - _TWO_PI) - np.pi
    return float(np.mod(x, _TWO_PI) - np.pi)


@jit
def _sp1_sides(w: Vec, u: Vec, v: Vec) -> tuple[float, float]:
    """Return (y, x) with θ = atan2(y, x) the angle of subproblem 1 (‖u_p‖‖v_p‖ sin θ, cos θ)."""
    u_p = sub(u, scale(dot(w, u), w))
    v_p = sub(v, scale(dot(w, v), w))
    return dot(w, cross(u_p, v_p)), dot(u_p, v_p)


@jit
def sp1(w: Vec, u: Vec, v: Vec) -> float:
    """Subproblem 1: the θ with e^[ω]θ u = v (v's projection on the plane normal to ω).

    Returns:
        θ in (−π, π]; 0 when u is on the axis (any θ works).
    """
    y, x = _sp1_sides(w, u, v)
    return float(np.arctan2(y, x))


@jit
def sp1_cs(w: Vec, u: Vec, v: Vec) -> tuple[float, float, float]:
    """Subproblem 1 with the cosine and sine of its angle: (θ, cos θ, sin θ), θ as :func:`sp1`.

    θ = atan2(y, x), so (x, y)/‖(x, y)‖ are its cosine and sine, to rounding, without the
    trigonometric calls (a solve needs both for every angle it finds).
    """
    y, x = _sp1_sides(w, u, v)
    theta = float(np.arctan2(y, x))
    h = np.sqrt(x * x + y * y)
    if h > 0.0:
        return theta, x / h, y / h
    return theta, float(np.cos(theta)), float(np.sin(theta))


@jit
def sp2_points(w1: Vec, w2: Vec, u: Vec, v: Vec, tol: float) -> tuple[int, Vec, Vec]:
    """The points of subproblem 2: c with e^[ω2]θ2 u = c = e^[−ω1]θ1 v, the axes through the origin.

    θ1 = sp1(ω1, c, v) and θ2 = sp1(ω2, u, c) for each c; a caller that needs only one of the
    angles (or one point) skips the other arctangents.

    Returns:
        (count, c_a, c_b): two points, one (the circles touch within ``tol`` [m]: c_b = c_a) or
        none (zeros).
    """
    c12 = dot(w1, w2)
    den = c12 * c12 - 1.0
    alpha = (c12 * dot(w2, u) - dot(w1, v)) / den
    beta = (c12 * dot(w1, v) - dot(w2, u)) / den
    w12 = cross(w1, w2)
    uu = dot(u, u)
    g2 = (uu - alpha * alpha - beta * beta - 2.0 * alpha * beta * c12) / dot(w12, w12)
    if g2 < -tol * max(1.0, np.sqrt(uu)):
        return 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    gamma = np.sqrt(max(g2, 0.0))
    base = add(scale(alpha, w1), scale(beta, w2))
    c_a = add(base, scale(gamma, w12))
    if gamma < tol:
        return 1, c_a, c_a
    return 2, c_a, sub(base, scale(gamma, w12))


@jit
def sp2(w1: Vec, w2: Vec, u: Vec, v: Vec, tol: float) -> tuple[int, float, float, float, float]:
    """Subproblem 2: (θ1, θ2) with e^[ω1]θ1 e^[ω2]θ2 u = v, the two axes through the origin.

    Returns:
        (count, θ1a, θ2a, θ1b, θ2b): two pairs, one (the circles touch within ``tol`` [m]) or none.
    """
    count, c_a, c_b = sp2_points(w1, w2, u, v, tol)
    if count == 0:
        return 0, 0.0, 0.0, 0.0, 0.0
    if count == 1:
        return 1, sp1(w1, c_a, v), sp1(w2, u, c_a), 0.0, 0.0
    return 2, sp1(w1, c_a, v), sp1(w2, u, c_a), sp1(w1, c_b, v), sp1(w2, u, c_b)


@jit
def sp3(w: Vec, u: Vec, v: Vec, delta: float, tol: float) -> tuple[int, float, float]:
    """Subproblem 3: the θ with ‖e^[ω]θ u − v‖ = δ (u, v relative to a point on the axis).

    Two solutions θ0 ± φ whenever the circles cross (however close to tangent); one when they
    touch to within rounding (see :data:`COS_ROUNDING`) or miss by at most ``tol`` [m] (the
    nearest point, its residual at most ``tol``); none beyond that.

    Returns:
        (count, θa, θb): two angles, one or none.
    """
    u_p = sub(u, scale(dot(w, u), w))
    v_p = sub(v, scale(dot(w, v), w))
    theta0 = np.arctan2(dot(w, cross(u_p, v_p)), dot(u_p, v_p))
    along = dot(w, sub(u, v))
    d2 = delta * delta - along * along
    nu, nv = norm(u_p), norm(v_p)
    if nu < tol or nv < tol:
        return 0, 0.0, 0.0
    c = (nu * nu + nv * nv - d2) / (2.0 * nu * nv)
    slack = tol / min(nu, nv)
    if abs(c) > 1.0 + slack:
        return 0, 0.0, 0.0
    if abs(c) >= 1.0 - COS_ROUNDING:  # tangent, or out of reach by at most tol: one branch
        return 1, theta0 + (0.0 if c > 0 else np.pi), 0.0
    phi = np.arccos(c)
    return 2, theta0 + phi, theta0 - phi


# Rigid frames as tuples, for the forward kinematics of the closed forms' residuals.
Frame = tuple[Vec, Vec, Vec, Vec]  # rotation columns x, y, z and the origin
Rows = tuple[Vec, Vec, Vec]  # a 3 × 3 matrix by rows
IDENTITY: Frame = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


@jit
def by_rows(R: Rows, u: Vec) -> Vec:
    """Return R u."""
    return dot(R[0], u), dot(R[1], u), dot(R[2], u)


@jit
def turn(w: Vec, r: Vec, c: float, s: float, f: Frame) -> Frame:
    """Return e^[S]θ · f for the joint of axis ω through r (c = cos θ, s = sin θ).

    The rotation R = cI + s[ω] + (1 − c)ωωᵀ is built once for the four vectors it turns.
    """
    t = 1.0 - c
    tx, ty, tz = t * w[0], t * w[1], t * w[2]
    sx, sy, sz = s * w[0], s * w[1], s * w[2]
    xy, xz, yz = tx * w[1], tx * w[2], ty * w[2]
    R = (
        (tx * w[0] + c, xy - sz, xz + sy),
        (xy + sz, ty * w[1] + c, yz - sx),
        (xz - sy, yz + sx, tz * w[2] + c),
    )
    c0, c1, c2, p = f
    return by_rows(R, c0), by_rows(R, c1), by_rows(R, c2), add(r, by_rows(R, sub(p, r)))


@jit
def frame(A: Array, first: int, p: Vec) -> Frame:
    """Return the frame of rotation A[first : first + 3, :3] and origin p."""
    return (
        (A[first, 0], A[first + 1, 0], A[first + 2, 0]),
        (A[first, 1], A[first + 1, 1], A[first + 2, 1]),
        (A[first, 2], A[first + 1, 2], A[first + 2, 2]),
        p,
    )


@jit
def pull_back(arm: Frame, target: Frame) -> Frame:
    """Return arm⁻¹ · target for a rigid frame ``arm``."""
    a0, a1, a2, pa = arm
    d0, d1, d2, pd = target
    Rt = (a0, a1, a2)  # the columns of R_arm are the rows of its transpose
    return by_rows(Rt, d0), by_rows(Rt, d1), by_rows(Rt, d2), by_rows(Rt, sub(pd, pa))


@jit
def frame_residual(wrist: Frame, seen: Frame) -> tuple[float, float]:
    """Return (‖p(q) − p_d‖ [m], angle of R(q)ᵀ R_d [rad]) of a PoE pose T(q) = A · W.

    W = e^[S4]θ4 e^[S5]θ5 e^[S6]θ6 M is ``wrist``; A = e^[S1]θ1 e^[S2]θ2 e^[S3]θ3 is shared by
    the wrists of one arm, so the target comes pulled back, ``seen`` = A⁻¹ T_d
    (:func:`pull_back`): T(q) − T_d = A (W − A⁻¹ T_d) has the same position error, and
    R(q)ᵀ R_d = R_Wᵀ (R_Aᵀ R_d) is the same matrix.
    """
    c0, c1, c2, p = wrist
    d0, d1, d2, pd = seen
    dp = sub(p, pd)
    # Rᵀ R_d: the angle from its trace (cos) and its skew part (sin), exact near zero.
    cos_t = 0.5 * (dot(c0, d0) + dot(c1, d1) + dot(c2, d2) - 1.0)
    sin_v = (dot(c2, d1) - dot(c1, d2), dot(c0, d2) - dot(c2, d0), dot(c1, d0) - dot(c0, d1))
    sin_t = 0.5 * norm(sin_v)
    if sin_t <= 1e-8 * cos_t:  # atan z = z (1 − z²/3 + …) is z to within an ulp for z ≤ 1e-8
        return norm(dp), sin_t / cos_t
    return norm(dp), float(np.arctan2(sin_t, cos_t))
