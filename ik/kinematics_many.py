"""Forward kinematics of many configurations at once: the tool pose per row, every link's frame.

For a run's recorded q (thousands of rows per simulation) and the reach env's batches. Large
batches of tool poses are spread over the cores; each pose is the same bits either way.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit, jit_parallel, prange, use_threads
from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import _compose, _exp_screw, _pose_into, fk_jacobian_kernel

Array = npt.NDArray[np.float64]


@jit
def fk_many_kernel(S: Array, M: Array, Q: Array) -> Array:
    """Return T(q) for every row of Q (m, n), shape (m, 4, 4); NaN rows give NaN poses."""
    out = np.empty((Q.shape[0], 4, 4))
    no_j = np.empty((0, 0))
    for k in range(Q.shape[0]):
        cols, p = fk_jacobian_kernel(S, M, Q[k], no_j)
        _pose_into(out[k], cols, p)
    return out


@jit_parallel
def fk_many_threaded_kernel(S: Array, M: Array, Q: Array) -> Array:
    """As :func:`fk_many_kernel`, the rows spread over the cores (each pose the same bits)."""
    out = np.empty((Q.shape[0], 4, 4))
    no_j = np.empty((0, 0))
    for k in prange(Q.shape[0]):
        cols, p = fk_jacobian_kernel(S, M, Q[k], no_j)
        _pose_into(out[k], cols, p)
    return out


@jit
def tool_points_kernel(S: Array, M: Array, Q: Array, J: Array) -> Array:
    """The tool point p(q) (m, 3) of every row of Q (m, n); its Jacobian into J (m, 6, n)."""
    out = np.empty((Q.shape[0], 3))
    for k in range(Q.shape[0]):
        _, p = fk_jacobian_kernel(S, M, Q[k], J[k])
        out[k, 0], out[k, 1], out[k, 2] = p
    return out


def tool_points(chain: Chain, Q: Array, QD: Array) -> tuple[Array, Array]:
    """The tool point [m] and its velocity J_v(q)·q̇ [m/s] of every row of Q, QD (m, n); (m, 3) each.

    One compiled pass for the positions and the Jacobians (as
    :func:`ikservo.ik.kinematics.point_jacobian`, rows ω then ṗ), then the velocities.
    """
    Q = np.ascontiguousarray(Q, dtype=np.float64)
    J = np.empty((Q.shape[0], 6, chain.n))
    p = tool_points_kernel(chain.S_space, chain.M, Q, J)
    return p, (J[:, 3:] @ np.asarray(QD, dtype=np.float64)[:, :, None])[:, :, 0]


THREADED_FROM = 20_000  # poses from which threads pay (a run's recorded q: 6k per simulation)


def fk_many(chain: Chain, Q: npt.ArrayLike) -> Array:
    """Return T_world_ee for many configurations Q (..., n), shape (..., 4, 4)."""
    Q = np.asarray(Q, dtype=np.float64)
    flat = np.ascontiguousarray(Q.reshape(-1, chain.n))
    kernel = fk_many_kernel
    if len(flat) >= THREADED_FROM and use_threads():
        kernel = fk_many_threaded_kernel
    return kernel(chain.S_space, chain.M, flat).reshape(*Q.shape[:-1], 4, 4)


@jit
def link_frames_kernel(S: Array, homes: Array, depth: npt.NDArray[np.int64], Q: Array) -> Array:
    """T_l(q) = e^[S1]q1 ⋯ e^[S_d]q_d M_l, d = depth[l], for every row of Q (K, n) and link l.

    S (6, n), homes M_l (L, 4, 4); returns (K, L, 4, 4).
    """
    n, links = S.shape[1], homes.shape[0]
    out = np.empty((Q.shape[0], links, 4, 4))
    R, p = np.empty((3, 3)), np.empty(3)
    R_i, p_i = np.empty((3, 3)), np.empty(3)
    prefix_R, prefix_p = np.empty((n + 1, 3, 3)), np.empty((n + 1, 3))
    for k in range(Q.shape[0]):
        R[:, :] = np.eye(3)
        p[:] = 0.0
        prefix_R[0], prefix_p[0] = R, p
        for j in range(n):
            _exp_screw(S[:, j], Q[k, j], R_i, p_i)
            _compose(R, p, R_i, p_i)
            prefix_R[j + 1], prefix_p[j + 1] = R, p
        for m in range(links):
            d = depth[m]
            for r in range(3):
                for c in range(4):
                    acc = prefix_p[d, r] if c == 3 else 0.0
                    for i in range(3):
                        acc += prefix_R[d, r, i] * homes[m, i, c]
                    out[k, m, r, c] = acc
            out[k, m, 3, 0], out[k, m, 3, 1], out[k, m, 3, 2], out[k, m, 3, 3] = 0.0, 0.0, 0.0, 1.0
    return out


def link_frames(chain: Chain, Q: npt.ArrayLike) -> Array:
    """Every body's T_world_body for configurations Q (K, n): shape (K, nbody, 4, 4).

    Body b moved by the chain's first d joints is at e^[S1]q1 ⋯ e^[S_d]q_d M_b (MR (4.14) with
    its home pose M_b for M); a body moved by a joint off the chain gets NaN.
    """
    flat = np.ascontiguousarray(np.asarray(Q, dtype=np.float64).reshape(-1, chain.n))
    on = chain.body_depth >= 0
    out = np.full((flat.shape[0], chain.body_depth.size, 4, 4), np.nan)
    homes, depth = chain.body_homes[on], chain.body_depth[on]
    out[:, on] = link_frames_kernel(chain.S_space, homes, depth, flat)
    return out
