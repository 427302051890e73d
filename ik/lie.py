"""SO(3) and SE(3): hat/vee, exponential and logarithm, adjoint (Modern Robotics ch. 3).

Twists are ordered (ω, v). Every function is robust at and near the identity (Taylor series below a
small angle) and near a half turn (the logarithm reads the axis from the symmetric part of R).
All functions are numba-compiled and take float64 numpy arrays.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit

Array = npt.NDArray[np.float64]

_SMALL = 1e-4  # [rad] below this, closed forms are replaced by their Taylor series
_NEAR_PI = 1e-3  # sin θ below this (θ near π): read the axis from the symmetric part of R


@jit
def hat3(w: Array) -> Array:
    """Return the skew-symmetric matrix [w] of a 3-vector, so that [w] x = w × x; shape (3, 3)."""
    out = np.zeros((3, 3))
    out[0, 1], out[0, 2] = -w[2], w[1]
    out[1, 0], out[1, 2] = w[2], -w[0]
    out[2, 0], out[2, 1] = -w[1], w[0]
    return out


@jit
def vee3(W: Array) -> Array:
    """Return the 3-vector of a skew-symmetric matrix (inverse of :func:`hat3`); shape (3,)."""
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


@jit
def hat6(V: Array) -> Array:
    """Return the se(3) matrix [V] of a twist V = (ω, v); shape (4, 4)."""
    out = np.zeros((4, 4))
    out[:3, :3] = hat3(V[:3])
    out[:3, 3] = V[3:]
    return out


@jit
def exp_coefficients(theta: float) -> tuple[float, float, float]:
    """Return (sin θ/θ, (1 − cos θ)/θ², (θ − sin θ)/θ³) for θ ≥ 0 [rad], by series near 0."""
    if theta < _SMALL:
        t2 = theta * theta
        return 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    s, c = np.sin(theta), np.cos(theta)
    return s / theta, (1.0 - c) / (theta * theta), (theta - s) / theta**3


@jit
def exp_so3(w: Array) -> Array:
    """Return R = exp([w]) for an exponential coordinate w = ω̂θ [rad]; shape (3, 3) (Rodrigues)."""
    a, b, _ = exp_coefficients(float(np.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)))
    W = hat3(w)
    return np.eye(3) + a * W + b * (W @ W)


@jit
def log_so3_tuple(R: Array) -> tuple[float, float, float]:
    """Return the exponential coordinate ω̂θ of a rotation (3, 3) as a tuple, θ ∈ [0, π] [rad].

    Accurate to machine precision at and near θ = 0 and θ = π; allocation-free.
    """
    x = 0.5 * (R[2, 1] - R[1, 2])
    y = 0.5 * (R[0, 2] - R[2, 0])
    z = 0.5 * (R[1, 0] - R[0, 1])
    s = np.sqrt(x * x + y * y + z * z)  # sin θ
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)  # cos θ
    theta = np.arctan2(s, c)
    if theta < _SMALL:
        k = 1.0 + theta * theta / 6.0  # θ / sin θ by series
        return (x * k, y * k, z * k)
    if s > _NEAR_PI or c > 0:
        k = theta / s
        return (x * k, y * k, z * k)
    # θ near π: (R + Rᵀ)/2 − cos θ I = (1 − cos θ) ω̂ ω̂ᵀ; take its largest column.
    d0, d1, d2 = R[0, 0] - c, R[1, 1] - c, R[2, 2] - c
    k = 0 if d0 >= d1 and d0 >= d2 else (1 if d1 >= d2 else 2)
    ax = 0.5 * (R[0, k] + R[k, 0]) - (c if k == 0 else 0.0)
    ay = 0.5 * (R[1, k] + R[k, 1]) - (c if k == 1 else 0.0)
    az = 0.5 * (R[2, k] + R[k, 2]) - (c if k == 2 else 0.0)
    n = np.sqrt(ax * ax + ay * ay + az * az)
    sign = 1.0 if ax * x + ay * y + az * z >= 0 else -1.0
    k2 = sign * theta / n
    return (ax * k2, ay * k2, az * k2)


@jit
def log_so3(R: Array) -> Array:
    """Return the exponential coordinate w = ω̂θ of a rotation, θ ∈ [0, π]; shape (3,) [rad].

    Accurate to machine precision at and near θ = 0 and θ = π.
    """
    x, y, z = log_so3_tuple(R)
    return np.array([x, y, z])


@jit
def exp_se3(V: Array) -> Array:
    """Return T = exp([V]) for an exponential coordinate V = (ω, v)·θ; shape (4, 4)."""
    w = V[:3]
    a, b, c = exp_coefficients(float(np.sqrt(w @ w)))
    W = hat3(w)
    W2 = W @ W
    T = np.eye(4)
    T[:3, :3] += a * W + b * W2
    T[:3, 3] = (np.eye(3) + b * W + c * W2) @ V[3:]
    return T


@jit
def log_se3(T: Array) -> Array:
    """Return the exponential coordinate V = (ω, v)·θ of a rigid transform; shape (6,)."""
    w = log_so3(T[:3, :3])
    theta = np.sqrt(w @ w)
    W = hat3(w)
    if theta < _SMALL:
        k = 1.0 / 12.0 + theta * theta / 720.0
    else:  # 1/θ² − (1 + cos θ) / (2 θ sin θ), written with cot(θ/2) so θ = π is exact
        k = 1.0 / theta**2 - 0.5 / (theta * np.tan(0.5 * theta))
    G_inv = np.eye(3) - 0.5 * W + k * (W @ W)
    out = np.empty(6)
    out[:3] = w
    out[3:] = G_inv @ np.ascontiguousarray(T[:3, 3])
    return out


@jit
def inv_se3(T: Array) -> Array:
    """Return T⁻¹ of a rigid transform using Rᵀ; shape (4, 4)."""
    R = np.ascontiguousarray(T[:3, :3].T)
    out = np.eye(4)
    out[:3, :3] = R
    out[:3, 3] = -(R @ np.ascontiguousarray(T[:3, 3]))
    return out


@jit
def adjoint(T: Array) -> Array:
    """Return [Ad_T], which maps twists (ω, v) in T's child frame to its parent; shape (6, 6)."""
    R = np.ascontiguousarray(T[:3, :3])
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    out[3:, :3] = hat3(T[:3, 3]) @ R
    return out


@jit
def rotation_angle(R: Array) -> float:
    """Return the angle [rad] of a rotation matrix, in [0, π], accurate near 0 and π."""
    x, y, z = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    s = 0.5 * np.sqrt(x * x + y * y + z * z)
    return float(np.arctan2(s, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
