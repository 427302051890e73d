"""The compiled core of the PUMA-type closed form (method, labels: :mod:`.puma`).

Geometry arrives packed in one (ROWS, 3) array (row indices below); results are written into
caller-owned arrays so a batch allocates nothing per pose. Everything here is numba-compiled.
A branch code is 4·(shoulder left) + 2·(elbow down) + (wrist flip), computed by
:func:`branch_code` from the solution's own angles (the definitions are in
:mod:`ikservo.ik.closed_form.puma`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit
from ikservo.ik.subproblems import (
    IDENTITY,
    Vec,
    add,
    by_rows,
    cross,
    dot,
    frame,
    frame_residual,
    mat_vec,
    norm,
    pull_back,
    rotate_cs,
    row,
    scale,
    sp1_cs,
    sp2_points,
    sp3,
    sub,
    turn,
    wrap_to_pi,
)
from ikservo.ik.tolerances import DUPLICATE, GEOMETRY

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

# Rows of the packed geometry: axes ω_i (0-5), points r_i on them (6-11), then the points below.
W0, R0 = 0, 6
P12 = 12  # where axes 1 and 2 meet [m]
CW = 13  # wrist centre at q = 0 [m]
CW_TOOL = 14  # wrist centre in the tool frame [m]
ELBOW = 15  # elbow point on axis 3 at q = 0, relative to P12 [m]
B6, BX = 16, 17  # ω6 and a unit vector ⟂ ω6, both in the tool frame
XP = 18  # that unit vector ⟂ ω6 in the world frame at q = 0
RM = 19  # rows 19-21: R of M (the tool pose at q = 0); row 22: p of M
PM = 22
LOWER, UPPER = 23, 25  # rows 23-24: lower joint limits, rows 25-26: upper (3 per row) [rad]
FLIP = 27  # [1, 0, 0] when the wrist's second solution is (θ4 + π, −θ5, θ6 + π), else zeros
ROWS = 28

# Status and singularity flags returned by the kernel.
OK, WRIST_OUT_OF_REACH, NO_SHOULDER, NOT_FINITE = 0, 1, 2, 3
STRETCHED, ON_AXIS_1, SHOULDER_COINCIDE, WRIST_ALIGNED = 1, 2, 4, 8
MAX_SOLUTIONS = 8
_TWO_PI = 2.0 * np.pi


Angles = tuple[float, float, float, float, float, float]
_ZERO: Vec = (0.0, 0.0, 0.0)

# The per-arm and per-solution helpers take tuples and floats rather than arrays: a compiled call
# that passes an array increments and decrements its reference count (atomically).


@jit
def _six_rows(G: Array, first: int) -> tuple[Vec, Vec, Vec, Vec, Vec, Vec]:
    """Return rows first..first+5 of G (the six axes ω_i, or the six points r_i)."""
    return (
        row(G, first),
        row(G, first + 1),
        row(G, first + 2),
        row(G, first + 3),
        row(G, first + 4),
        row(G, first + 5),
    )


@jit
def _into_limits(angle: float, near: float, lo: float, hi: float) -> tuple[bool, float]:
    """Return (found, angle + 2πk inside [lo, hi] nearest to ``near``); found is False if none."""
    base = near + wrap_to_pi(angle - near)
    if lo <= base <= hi:
        return True, base
    best, found = 0.0, False
    for k in (-2, -1, 1, 2):
        c = base + k * _TWO_PI
        if lo <= c <= hi and (not found or abs(c - near) < abs(best - near)):
            best, found = c, True
    return found, best


@jit
def _is_duplicate(q_out: Array, count: int, q: Angles) -> bool:
    """Return whether q equals (within DUPLICATE) one of the first ``count`` rows of q_out."""
    for m in range(count):
        if (
            abs(q_out[m, 0] - q[0]) < DUPLICATE
            and abs(q_out[m, 1] - q[1]) < DUPLICATE
            and abs(q_out[m, 2] - q[2]) < DUPLICATE
            and abs(q_out[m, 3] - q[3]) < DUPLICATE
            and abs(q_out[m, 4] - q[4]) < DUPLICATE
            and abs(q_out[m, 5] - q[5]) < DUPLICATE
        ):
            return True
    return False


@jit
def _arm_code(w0: Vec, w1: Vec, u: Vec, elbow: Vec, c2: float, s2: float) -> int:
    """Return 4·(shoulder left) + 2·(elbow down) of an arm with θ2 given as cos, sin.

    u is the wrist centre turned by θ3, minus p_12; elbow the point of axis 3 at q = 0, minus
    p_12. With a = ω2 at q (axes 2 and 3), d = p_w(q) − p_12 and e = a point of axis 3 at q, minus
    p_12: the shoulder is left when (ω1 × a)·d < 0; the elbow is up when e and +ω1 lie on the same
    side of the line d within the arm's plane, i.e. (e·n)((ω1 × a)·d) > 0 with n = a × d.
    Rotations about ω1 and ω2 preserve these products: with R1 = e^[ω1]θ1 and R2 = e^[ω2]θ2,
    (ω1 × a)·d = (ω1 × ω2)·(R2 u) and e·n = elbow·(ω2 × u), so θ1 drops out.
    """
    forward = dot(cross(w0, w1), rotate_cs(w1, c2, s2, u))
    up = dot(elbow, cross(w1, u)) * forward > 0.0
    return 4 * int(forward < 0.0) + 2 * int(not up)


@jit
def _wrist_flip(w3: Vec, w4: Vec, w5: Vec, c5: float, s5: float) -> int:
    """Return 1 when the wrist is flipped: det[ω4, ω5, ω6] > 0 at q (a function of θ5 alone).

    The determinant is invariant under the rotations of joints 1-4, so it equals
    det[ω4, ω5, e^[ω5]θ5 ω6] with the axes at q = 0.
    """
    return int(dot(cross(w3, w4), rotate_cs(w4, c5, s5, w5)) > 0.0)


@jit
def _wrist_centre_turned(G: Array, c3: float, s3: float) -> Vec:
    """Return the wrist centre turned by θ3 about axis 3, minus p_12 [m]."""
    r2 = row(G, R0 + 2)
    return sub(add(r2, rotate_cs(row(G, W0 + 2), c3, s3, sub(row(G, CW), r2))), row(G, P12))


@jit
def branch_code(G: Array, q: Array) -> int:
    """Return the branch code of a configuration q (6,) [rad] of the chain packed in G."""
    c, s = np.cos(q), np.sin(q)
    u = _wrist_centre_turned(G, c[2], s[2])
    arm = _arm_code(row(G, W0), row(G, W0 + 1), u, row(G, ELBOW), c[1], s[1])
    return arm + _wrist_flip(row(G, W0 + 3), row(G, W0 + 4), row(G, W0 + 5), c[4], s[4])


@jit
def _finite(T: Array, prev: Array) -> bool:
    """Return whether every entry of T (4, 4) and prev (6,) is finite (NaN fails every test)."""
    acc = 0.0
    for i in range(4):
        for j in range(4):
            acc += T[i, j] * 0.0
    for i in range(prev.shape[0]):
        acc += prev[i] * 0.0
    return acc == 0.0


@jit
def solve_kernel(
    T: Array,
    prev: Array,
    G: Array,
    q_out: Array,
    branch_out: IntArray,
    err_out: Array,
    residuals: bool = True,
) -> tuple[int, int, int, int]:
    """Solve one pose T (4, 4) near prev (6,); write up to 8 solutions into q_out (8, 6).

    With ``residuals`` each solution's FK residual goes into err_out (8, 2); without, NaN.

    Returns:
        (count, dropped outside the limits, status, singularity flags).
    """
    if not _finite(T, prev):
        return 0, 0, NOT_FINITE, 0
    w0, w1, w2, w3, w4, w5 = _six_rows(G, W0)
    r0, r1, r2, r3, r4, r5 = _six_rows(G, R0)
    p12, cw, elbow, x = row(G, P12), row(G, CW), row(G, ELBOW), row(G, XP)
    lo, hi = row(G, LOWER) + row(G, LOWER + 1), row(G, UPPER) + row(G, UPPER + 1)
    m_frame = frame(G, RM, row(G, PM))
    target = frame(T, 0, (T[0, 3], T[1, 3], T[2, 3]))
    p0, p1, p2, p3, p4, p5 = prev[0], prev[1], prev[2], prev[3], prev[4], prev[5]
    p_w = add(mat_vec(T, row(G, CW_TOOL)), target[3])
    rel = sub(p_w, p12)
    n3, t3a, t3b = sp3(w2, sub(cw, r2), sub(p12, r2), norm(rel), GEOMETRY)
    if n3 == 0:
        return 0, 0, WRIST_OUT_OF_REACH, 0
    flags = STRETCHED if n3 == 1 else 0
    on_axis_1 = norm(sub(rel, scale(dot(w0, rel), w0))) < GEOMETRY
    if on_axis_1:
        flags |= ON_AXIS_1
    d6_s, dx_s = mat_vec(T, row(G, B6)), mat_vec(T, row(G, BX))
    flip_rule = G[FLIP, 0] > 0.5
    count, dropped, shoulder = 0, 0, False
    for k in range(n3):
        t3 = t3a if k == 0 else t3b
        c3, s3 = np.cos(t3), np.sin(t3)
        u = _wrist_centre_turned(G, c3, s3)
        c_a, c_b = _ZERO, _ZERO  # the points of subproblem 2 (θ1, θ2 of each shoulder)
        if on_axis_1:
            n12 = 1
        else:
            n12, c_a, c_b = sp2_points(w0, w1, u, rel, GEOMETRY)
            if n12 == 1:
                flags |= SHOULDER_COINCIDE
        for j in range(n12):
            shoulder = True
            if on_axis_1:
                t1, c1, s1 = p0, np.cos(p0), np.sin(p0)
                t2, c2, s2 = sp1_cs(w1, u, rotate_cs(w0, c1, -s1, rel))
            else:
                t1, c1, s1 = sp1_cs(w0, c_a if j == 0 else c_b, rel)
                t2, c2, s2 = sp1_cs(w1, u, c_a if j == 0 else c_b)
            arm_frame = turn(w2, r2, c3, s3, IDENTITY)  # e^[S1]θ1 e^[S2]θ2 e^[S3]θ3
            arm_frame = turn(w0, r0, c1, s1, turn(w1, r1, c2, s2, arm_frame))
            # R_G = R_123ᵀ R_sd R_Mᵀ = e^[ω4]θ4 e^[ω5]θ5 e^[ω6]θ6 about the wrist centre.
            Rt = (arm_frame[0], arm_frame[1], arm_frame[2])  # R_123ᵀ by rows
            d, gx = by_rows(Rt, d6_s), by_rows(Rt, dx_s)
            aligned = norm(sub(d, scale(dot(w3, d), w3))) < GEOMETRY
            ok1, q1 = _into_limits(t1, p0, lo[0], hi[0])
            ok2, q2 = _into_limits(t2, p1, lo[1], hi[1])
            ok3, q3 = _into_limits(t3, p2, lo[2], hi[2])
            if not (ok1 and ok2 and ok3):
                dropped += 1 if aligned else 2  # both wrist solutions share this arm
                continue
            arm = _arm_code(w0, w1, u, elbow, c2, s2)
            seen = pull_back(arm_frame, target) if residuals else IDENTITY
            w_a, w_b = _ZERO, _ZERO  # the points of the wrist's subproblem 2 (θ4 of each)
            if aligned:  # axis 6 along axis 4: only θ4 ± θ6 is determined
                flags |= WRIST_ALIGNED
                nw = 1
            else:  # θ5 comes from sp1 below, well conditioned near θ5 = 0 where sp2 is not
                nw, w_a, w_b = sp2_points(w3, w4, w5, d, 1e-12)
            flip = flip_rule and not aligned
            t4 = t5 = t6 = c4 = s4 = c5 = s5 = c6 = s6 = 0.0
            for i in range(nw):
                if i == 1 and flip:  # the other wrist: (θ4 + π, −θ5, θ6 + π), exactly
                    t4, t5, t6 = t4 + np.pi, -t5, t6 + np.pi
                    c4, s4, s5, c6, s6 = -c4, -s4, -s5, -c6, -s6
                else:
                    if aligned:
                        t4, c4, s4 = p3, np.cos(p3), np.sin(p3)
                    else:
                        t4, c4, s4 = sp1_cs(w3, w_a if i == 0 else w_b, d)
                    t5, c5, s5 = sp1_cs(w4, w5, rotate_cs(w3, c4, -s4, d))
                    g = rotate_cs(w4, c5, -s5, rotate_cs(w3, c4, -s4, gx))
                    t6, c6, s6 = sp1_cs(w5, x, g)
                if aligned:
                    sign = 1.0 if dot(rotate_cs(w4, c5, s5, w5), w3) > 0 else -1.0
                    delta = wrap_to_pi(t4 + sign * t6 - (p3 + sign * p5))
                    t4, t6 = p3 + delta / 2, p5 + sign * delta / 2
                    c4, s4, c6, s6 = np.cos(t4), np.sin(t4), np.cos(t6), np.sin(t6)
                ok4, q4 = _into_limits(t4, p3, lo[3], hi[3])
                ok5, q5 = _into_limits(t5, p4, lo[4], hi[4])
                ok6, q6 = _into_limits(t6, p5, lo[5], hi[5])
                if not (ok4 and ok5 and ok6):
                    dropped += 1
                    continue
                q = (q1, q2, q3, q4, q5, q6)
                if _is_duplicate(q_out, count, q):
                    continue
                for n in range(6):
                    q_out[count, n] = q[n]
                branch_out[count] = arm + _wrist_flip(w3, w4, w5, c5, s5)
                if residuals:
                    wrist = turn(w5, r5, c6, s6, m_frame)
                    wrist = turn(w3, r3, c4, s4, turn(w4, r4, c5, s5, wrist))
                    err_out[count, 0], err_out[count, 1] = frame_residual(wrist, seen)
                else:
                    err_out[count, 0], err_out[count, 1] = np.nan, np.nan
                count += 1
    if not shoulder:
        return 0, 0, NO_SHOULDER, flags
    return count, dropped, OK, flags


@jit
def pose_residual(G: Array, q: Array, T: Array) -> tuple[float, float]:
    """Return (‖p(q) − p_d‖ [m], angle of R(q)ᵀ R_d [rad]) of q (6,) [rad] against T (4, 4).

    The PoE forward kinematics of the chain packed in G, computed as the solver's residuals.
    """
    w0, w1, w2, w3, w4, w5 = _six_rows(G, W0)
    r0, r1, r2, r3, r4, r5 = _six_rows(G, R0)
    arm = turn(w2, r2, np.cos(q[2]), np.sin(q[2]), IDENTITY)
    arm = turn(w1, r1, np.cos(q[1]), np.sin(q[1]), arm)
    arm = turn(w0, r0, np.cos(q[0]), np.sin(q[0]), arm)
    wrist = turn(w5, r5, np.cos(q[5]), np.sin(q[5]), frame(G, RM, row(G, PM)))
    wrist = turn(w4, r4, np.cos(q[4]), np.sin(q[4]), wrist)
    wrist = turn(w3, r3, np.cos(q[3]), np.sin(q[3]), wrist)
    return frame_residual(wrist, pull_back(arm, frame(T, 0, (T[0, 3], T[1, 3], T[2, 3]))))
