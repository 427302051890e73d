"""The compiled core of the Stanford-type closed form (method: :mod:`.stanford`).

Geometry arrives as one :class:`StanfordGeometry` record; results are written into caller-owned
arrays; the helpers it shares with the 4-DOF kernel are in
:mod:`ikservo.ik.closed_form._closed_form_kernel`. Everything here is numba-compiled.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit
from ikservo.ik.closed_form._closed_form_kernel import is_duplicate, pose_residual, vec, wrap_joints
from ikservo.ik.subproblems import add, dot, mat_vec, norm, rotate, row, scale, sp1, sp2, sub
from ikservo.ik.tolerances import GEOMETRY, LIMIT

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

MAX_SOLUTIONS = 8
# status
OK, TOO_NEAR, NO_SHOULDER = 0, 1, 2
# singularity and boundary flags
BOOM_COINCIDE, ON_AXIS_1, SHOULDER_COINCIDE, WRIST_ALIGNED, D3_LOWER, D3_UPPER = 1, 2, 4, 8, 16, 32
# branch code bits
LEFT, BACK, FLIP = 4, 2, 1


class StanfordGeometry(NamedTuple):
    """The chain's geometry as the kernel reads it (all at q = 0, world frame unless noted).

    Attributes:
        w: the revolute axes ω1, ω2, ω4, ω5, ω6, shape (5, 3).
        n12: ω1 × ω2, shape (3,).
        n45: ω4 × ω5, shape (3,).
        p12: where axes 1 and 2 meet [m], shape (3,).
        v3: the slide direction, shape (3,).
        u0: the wrist centre relative to p12 [m], shape (3,).
        c_tool: the wrist centre in the tool frame [m], shape (3,).
        b6: ω6 in the tool frame, shape (3,).
        bx: x6 (a unit vector ⟂ ω6, θ6's reference) in the tool frame, shape (3,).
        x6: x6 in the world frame, shape (3,).
        S: the space screw axes, shape (6, 6) (residuals by PoE).
        M: the tool pose, shape (4, 4).
        lower: lower joint limits [rad, m], shape (6,) (−inf where unlimited).
        upper: upper joint limits [rad, m], shape (6,).
        revolute: True for the hinges, shape (6,).
        d_star: the slide position nearest p12, −u0·v3 [m].
        h2: squared distance from p12 to the slide line [m²].
    """

    w: Array
    n12: Array
    n45: Array
    p12: Array
    v3: Array
    u0: Array
    c_tool: Array
    b6: Array
    bx: Array
    x6: Array
    S: Array
    M: Array
    lower: Array
    upper: Array
    revolute: BoolArray
    d_star: float
    h2: float


@jit
def label_code(g: StanfordGeometry, q: Array) -> int:
    """Return the branch code of q (6,): LEFT + BACK + FLIP bits (see :mod:`.stanford`)."""
    u = add(vec(g.u0), scale(q[2], vec(g.v3)))
    side = dot(rotate(row(g.w, 1), q[1], u), vec(g.n12))
    bend = dot(rotate(row(g.w, 3), q[4], row(g.w, 4)), vec(g.n45))
    return LEFT * int(side < 0.0) + BACK * int(q[2] < g.d_star) + FLIP * int(bend > 0.0)


@jit
def solve_kernel(
    T: Array, prev: Array, g: StanfordGeometry, q_out: Array, code_out: IntArray, err_out: Array
) -> tuple[int, int, int, int]:
    """Solve one pose T (4, 4) near prev (6,); write up to 8 solutions into q_out (8, 6).

    Their residuals go into err_out (8, 2); an err_out of shape (0, 2) skips them (their FK).

    Returns:
        (count, dropped outside the limits, status, flags).
    """
    w1, w2, w4, w5, w6 = row(g.w, 0), row(g.w, 1), row(g.w, 2), row(g.w, 3), row(g.w, 4)
    rel = sub(add(mat_vec(T, vec(g.c_tool)), (T[0, 3], T[1, 3], T[2, 3])), vec(g.p12))
    disc = dot(rel, rel) - g.h2
    if disc < -GEOMETRY * max(1.0, np.sqrt(g.h2)):
        return 0, 0, TOO_NEAR, 0
    root = np.sqrt(max(disc, 0.0))
    flags = BOOM_COINCIDE if root < GEOMETRY else 0
    on_axis = norm(sub(rel, scale(dot(w1, rel), w1))) < GEOMETRY
    if on_axis:
        flags |= ON_AXIS_1
    d0, gx0 = mat_vec(T, vec(g.b6)), mat_vec(T, vec(g.bx))
    q = np.empty(6)
    count, dropped, shoulder = 0, 0, False
    for k in range(1 if root < GEOMETRY else 2):
        d3 = g.d_star + (root if k == 0 else -root)
        u = add(vec(g.u0), scale(d3, vec(g.v3)))
        if on_axis:  # θ1 is free: keep it, then θ2 turns u onto rel if the geometry allows
            t1a, t1b, t2b = prev[0], 0.0, 0.0
            t2a = sp1(w2, u, rotate(w1, -t1a, rel))
            miss = norm(sub(rotate(w1, t1a, rotate(w2, t2a, u)), rel))
            n12 = 1 if miss < GEOMETRY * max(1.0, norm(rel)) else 0
        else:
            n12, t1a, t2a, t1b, t2b = sp2(w1, w2, u, rel, GEOMETRY)
            if n12 == 1:
                flags |= SHOULDER_COINCIDE
        for j in range(n12):
            shoulder = True
            t1, t2 = (t1a, t2a) if j == 0 else (t1b, t2b)
            # the wrist's rotation R_G = R_armᵀ R_d R_Mᵀ, applied to ω6 and x6
            d = rotate(w2, -t2, rotate(w1, -t1, d0))
            gx = rotate(w2, -t2, rotate(w1, -t1, gx0))
            aligned = norm(sub(d, scale(dot(w4, d), w4))) < GEOMETRY
            q[0], q[1], q[2] = t1, t2, d3
            if not wrap_joints(q, prev, g.lower, g.upper, g.revolute, 0, 3):
                dropped += 1 if aligned else 2  # both wrist solutions share this arm
                continue
            arm0, arm1, arm2 = q[0], q[1], q[2]
            if aligned:  # axis 6 along axis 4: θ4 is free
                flags |= WRIST_ALIGNED
                nw, t4a, t4b = 1, prev[3], 0.0
            else:
                nw, t4a, _, t4b, _ = sp2(w4, w5, w6, d, 1e-12)
            for i in range(nw):
                t4 = t4a if i == 0 else t4b
                t5 = sp1(w5, w6, rotate(w4, -t4, d))  # well conditioned near θ5 = 0
                t6 = sp1(w6, vec(g.x6), rotate(w5, -t5, rotate(w4, -t4, gx)))
                q[0], q[1], q[2], q[3], q[4], q[5] = arm0, arm1, arm2, t4, t5, t6
                if not wrap_joints(q, prev, g.lower, g.upper, g.revolute, 3, 6):
                    dropped += 1
                    continue
                if is_duplicate(q_out, count, q):
                    continue
                q_out[count] = q
                code_out[count] = label_code(g, q)
                if err_out.shape[0] > 0:
                    err_out[count, 0], err_out[count, 1] = pose_residual(g.S, g.M, q, T)
                if abs(q[2] - g.lower[2]) < LIMIT:
                    flags |= D3_LOWER
                if abs(q[2] - g.upper[2]) < LIMIT:
                    flags |= D3_UPPER
                count += 1
    if not shoulder:
        return 0, 0, NO_SHOULDER, flags
    return count, dropped, OK, flags
