"""Forward kinematics by product of exponentials; space and body Jacobians (MR ch. 4-5).

Twists are (ω, v). ``fk`` is the space form T = e^[S1]q1 ⋯ e^[Sn]qn M; ``fk_body`` the body form
T = M e^[B1]q1 ⋯ e^[Bn]qn (the same pose). :func:`mujoco_jacobians` converts MuJoCo's site Jacobian
to the same conventions, for cross-checks and as the fast path when a MjData is at hand.
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit
from ikservo.ik.chain import Chain
from ikservo.ik.lie import exp_coefficients, exp_se3, hat3, log_so3_tuple
from ikservo.ik.subproblems import Vec, add, cross, dot, rotate_cs, scale, sub

Array = npt.NDArray[np.float64]
Frame = tuple[Vec, Vec, Vec]  # rotation columns


def _as_q(chain: Chain, q: npt.ArrayLike) -> Array:
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (chain.n,):
        raise ValueError(f"q must have shape ({chain.n},), got {q.shape}")
    return q


@jit
def _exp_screw(S_i: Array, theta: float, R: Array, p: Array) -> None:
    """Write e^[S_i]θ into R (3, 3) and p (3,): Rodrigues on the unit-speed screw S_i."""
    wx, wy, wz = S_i[0] * theta, S_i[1] * theta, S_i[2] * theta
    vx, vy, vz = S_i[3] * theta, S_i[4] * theta, S_i[5] * theta
    n2 = wx * wx + wy * wy + wz * wz
    a, b, c = exp_coefficients(np.sqrt(n2))
    # W = [w]; [w]² = w wᵀ − |w|² I
    W = ((0.0, -wz, wy), (wz, 0.0, -wx), (-wy, wx, 0.0))
    w = (wx, wy, wz)
    v = (vx, vy, vz)
    for r in range(3):
        acc = 0.0
        for k in range(3):
            w2 = w[r] * w[k] - (n2 if r == k else 0.0)
            R[r, k] = (1.0 if r == k else 0.0) + a * W[r][k] + b * w2
            acc += ((1.0 if r == k else 0.0) + b * W[r][k] + c * w2) * v[k]
        p[r] = acc


@jit
def _compose(R: Array, p: Array, R_i: Array, p_i: Array) -> None:
    """In place (R, p) ← (R, p)·(R_i, p_i)."""
    R_new = np.empty((3, 3))
    for r in range(3):
        x = p[r]
        for k in range(3):
            x += R[r, k] * p_i[k]
            R_new[r, k] = R[r, 0] * R_i[0, k] + R[r, 1] * R_i[1, k] + R[r, 2] * R_i[2, k]
        p[r] = x
    R[:, :] = R_new


@jit
def _ad_column(R: Array, p: Array, S_i: Array, out: Array) -> None:
    """Write [Ad_(R, p)] S_i = (R ω, p × R ω + R v) into out (6,)."""
    for r in range(3):
        out[r] = R[r, 0] * S_i[0] + R[r, 1] * S_i[1] + R[r, 2] * S_i[2]
        out[r + 3] = R[r, 0] * S_i[3] + R[r, 1] * S_i[4] + R[r, 2] * S_i[5]
    wx, wy, wz = out[0], out[1], out[2]
    out[3] += p[1] * wz - p[2] * wy
    out[4] += p[2] * wx - p[0] * wz
    out[5] += p[0] * wy - p[1] * wx


@jit
def fk_kernel(S: Array, M: Array, q: Array) -> Array:
    """Space-form PoE: e^[S1]q1 ⋯ e^[Sn]qn M. S (6, n), M (4, 4), q (n,); returns (4, 4)."""
    T = np.empty((4, 4))
    cols, p = fk_jacobian_kernel(S, M, q, np.empty((0, 0)))
    _pose_into(T, cols, p)
    return T


@jit
def _pose_into(T: Array, cols: Frame, p: Vec) -> None:
    """Write the homogeneous transform of (rotation columns, p) into T (4, 4)."""
    for r in range(3):
        T[r, 0], T[r, 1], T[r, 2], T[r, 3] = cols[0][r], cols[1][r], cols[2][r], p[r]
    T[3, 0], T[3, 1], T[3, 2], T[3, 3] = 0.0, 0.0, 0.0, 1.0


@jit
def jacobian_space_kernel(S: Array, q: Array) -> Array:
    """Space Jacobian, column i = [Ad_{e^[S1]q1 ⋯ e^[S(i-1)]q(i-1)}] S_i; returns (6, n)."""
    n = q.shape[0]
    J = np.empty((6, n))
    R, p = np.eye(3), np.zeros(3)
    R_i, p_i, col = np.empty((3, 3)), np.empty(3), np.empty(6)
    for i in range(n):
        _ad_column(R, p, S[:, i], col)
        J[:, i] = col
        _exp_screw(S[:, i], q[i], R_i, p_i)
        _compose(R, p, R_i, p_i)
    return J


@jit
def jacobian_body_kernel(B: Array, q: Array) -> Array:
    """Body Jacobian, column i = [Ad_{e^-[Bn]qn ⋯ e^-[B(i+1)]q(i+1)}] B_i; returns (6, n)."""
    n = q.shape[0]
    J = np.empty((6, n))
    R, p = np.eye(3), np.zeros(3)
    R_i, p_i, col = np.empty((3, 3)), np.empty(3), np.empty(6)
    for i in range(n - 1, -1, -1):
        _ad_column(R, p, B[:, i], col)
        J[:, i] = col
        _exp_screw(B[:, i], -q[i], R_i, p_i)
        _compose(R, p, R_i, p_i)
    return J


@jit
def fk_jacobian_kernel(S: Array, M: Array, q: Array, J: Array) -> tuple[Frame, Vec]:
    """Return T(q) as (rotation columns, position); write the tool point's Jacobian into J.

    J (6, n) gets the world-frame Jacobian of the tool point, rows (ω; ṗ), ṗ = v_s + ω × p.
    Allocation-free (tuples), for the iterative solvers' inner loops; J of shape (0, 0) skips the
    Jacobian. S (6, n) unit screws (revolute |ω| = 1, prismatic ω = 0), M (4, 4), q (n,).
    """
    c0, c1, c2, p = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    n = q.shape[0]
    want_j = J.shape[0] == 6
    for i in range(n):
        w, v = (S[0, i], S[1, i], S[2, i]), (S[3, i], S[4, i], S[5, i])
        if want_j:  # column i = [Ad_(R, p)] S_i (prefix before joint i)
            wr = add(add(scale(w[0], c0), scale(w[1], c1)), scale(w[2], c2))
            vr = add(add(add(scale(v[0], c0), scale(v[1], c1)), scale(v[2], c2)), cross(p, wr))
            J[0, i], J[1, i], J[2, i] = wr
            J[3, i], J[4, i], J[5, i] = vr
        if dot(w, w) > 0.5:
            c, s = np.cos(q[i]), np.sin(q[i])
            r = cross(w, v)  # a point on the axis
            p_i = add(sub(r, rotate_cs(w, c, s, r)), scale(dot(w, v) * q[i], w))
            e0 = rotate_cs(w, c, s, (1.0, 0.0, 0.0))
            e1 = rotate_cs(w, c, s, (0.0, 1.0, 0.0))
            e2 = rotate_cs(w, c, s, (0.0, 0.0, 1.0))
        else:
            p_i = scale(q[i], v)
            e0, e1, e2 = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
        p = add(p, add(add(scale(p_i[0], c0), scale(p_i[1], c1)), scale(p_i[2], c2)))
        c0, c1, c2 = (
            add(add(scale(e0[0], c0), scale(e0[1], c1)), scale(e0[2], c2)),
            add(add(scale(e1[0], c0), scale(e1[1], c1)), scale(e1[2], c2)),
            add(add(scale(e2[0], c0), scale(e2[1], c1)), scale(e2[2], c2)),
        )
    m_p = (M[0, 3], M[1, 3], M[2, 3])
    p = add(p, add(add(scale(m_p[0], c0), scale(m_p[1], c1)), scale(m_p[2], c2)))
    c0, c1, c2 = (
        add(add(scale(M[0, 0], c0), scale(M[1, 0], c1)), scale(M[2, 0], c2)),
        add(add(scale(M[0, 1], c0), scale(M[1, 1], c1)), scale(M[2, 1], c2)),
        add(add(scale(M[0, 2], c0), scale(M[1, 2], c1)), scale(M[2, 2], c2)),
    )
    if want_j:
        for i in range(n):
            wr = (J[0, i], J[1, i], J[2, i])
            J[3, i], J[4, i], J[5, i] = add((J[3, i], J[4, i], J[5, i]), cross(wr, p))
    return (c0, c1, c2), p


@jit
def error_twist(cols: Frame, p: Vec, T_d: Array) -> tuple[Vec, Vec]:
    """Return (log(R_d Rᵀ), p_d − p), world frame, of the pose (rotation columns, p) against T_d.

    The first part is the rotation (axis·angle [rad]) that carries R onto R_d; both vanish at
    the target. Used by the iterative solvers and inverse velocity kinematics.
    """
    A = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            A[r, c] = T_d[r, 0] * cols[0][c] + T_d[r, 1] * cols[1][c] + T_d[r, 2] * cols[2][c]
    return log_so3_tuple(A), (T_d[0, 3] - p[0], T_d[1, 3] - p[1], T_d[2, 3] - p[2])


def fk(chain: Chain, q: npt.ArrayLike) -> Array:
    """Return T_world_ee(q) by the space-form product of exponentials.

    Args:
        chain: the kinematic chain.
        q: joint positions, shape (n,) [rad or m].

    Returns:
        The tool pose in the world frame, shape (4, 4).
    """
    return fk_kernel(chain.S_space, chain.M, _as_q(chain, q))


def point_jacobian(chain: Chain, q: npt.ArrayLike) -> Array:
    """Return the world-frame Jacobian of the tool point: rows (ω; ṗ), ṗ = v_s + ω × p.

    Args:
        chain: the kinematic chain.
        q: joint positions, shape (n,) [rad or m].

    Returns:
        J, shape (6, n).
    """
    J = np.empty((6, chain.n))
    fk_jacobian_kernel(chain.S_space, chain.M, _as_q(chain, q), J)
    return J


def fk_body(chain: Chain, q: npt.ArrayLike) -> Array:
    """Return T_world_ee(q) by the body-form product M e^[B1]q1 ⋯ e^[Bn]qn, shape (4, 4)."""
    q = _as_q(chain, q)
    T = chain.M.copy()
    for i in range(chain.n):
        T = T @ exp_se3(np.ascontiguousarray(chain.B_body[:, i]) * q[i])
    return T


def jacobian_space(chain: Chain, q: npt.ArrayLike) -> Array:
    """Return the space Jacobian J_s(q): V_s = J_s q̇, V_s = (ω_s, v_s) in the world frame.

    Args:
        chain: the kinematic chain.
        q: joint positions, shape (n,) [rad or m].

    Returns:
        J_s, shape (6, n).
    """
    return jacobian_space_kernel(chain.S_space, _as_q(chain, q))


def jacobian_body(chain: Chain, q: npt.ArrayLike) -> Array:
    """Return the body Jacobian J_b(q): V_b = J_b q̇, V_b = (ω_b, v_b) in the tool frame.

    Args:
        chain: the kinematic chain.
        q: joint positions, shape (n,) [rad or m].

    Returns:
        J_b, shape (6, n).
    """
    return jacobian_body_kernel(chain.B_body, _as_q(chain, q))


def mujoco_jacobians(
    model: mujoco.MjModel, data: mujoco.MjData, chain: Chain
) -> tuple[Array, Array, Array]:
    """Return (T_world_ee, J_s, J_b) from MuJoCo's site pose and ``mj_jacSite``.

    ``data`` must hold positions and ``cdof`` for its current ``qpos`` (``mj_kinematics`` followed
    by ``mj_comPos``, or ``mj_fwdPosition``). MuJoCo's ``jacp`` is the world-frame velocity of the
    site point; the space twist's linear part is the velocity of the point at the world origin,
    v_s = jacp − ω × p, and the body twist is (Rᵀ ω, Rᵀ jacp).

    Returns:
        T_world_ee (4, 4), J_s (6, n) and J_b (6, n), columns in chain order.
    """
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, chain.site_id)
    jp, jr = jacp[:, chain.dof_adr], jacr[:, chain.dof_adr]
    R = data.site_xmat[chain.site_id].reshape(3, 3)
    p = data.site_xpos[chain.site_id]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    J_s = np.vstack([jr, jp + hat3(p.copy()) @ jr])
    J_b = np.vstack([R.T @ jr, R.T @ jp])
    return T, J_s, J_b
