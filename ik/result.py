"""Typed results of the IK solvers: records, never bare tuples."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ik.chain import Chain
from ik.kinematics import fk
from ik.lie import rotation_angle

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Iterate:
    """One iterate of an iterative solver.

    Attributes:
        q: joint positions at this iterate, shape (n,) [rad or m].
        omega_b_norm: ‖ω_b‖ of the error twist [rad] (``nan`` for position-only forms).
        v_b_norm: ‖v_b‖ of the error twist [m] (the coordinate error for minimum-coordinate forms).
    """

    q: Array
    omega_b_norm: float
    v_b_norm: float


@dataclass(frozen=True)
class IKResult:
    """The outcome of an iterative IK solve.

    Attributes:
        q: the final joint positions, shape (n,).
        success: both errors within tolerance (and, for solvers that enforce them, q inside the
            joint limits).
        iterations: iterations taken, summed over restarts.
        restarts: random restarts used (0 when the first start succeeded).
        position_error: ‖p(q) − p_d‖ [m].
        rotation_error: angle of R(q)ᵀ R_d [rad] (``nan`` for position-only targets).
        reason: why the solver stopped, in words.
        history: every iterate when requested, else empty.
    """

    q: Array
    success: bool
    iterations: int
    restarts: int
    position_error: float
    rotation_error: float
    reason: str
    history: tuple[Iterate, ...] = field(default=())


@dataclass(frozen=True)
class Solution:
    """One closed-form solution.

    Attributes:
        q: joint positions, shape (n,), wrapped into the joint ranges.
        branch: the branch label, e.g. ``"shoulder=right elbow=up wrist=noflip"``.
        position_error: ‖p(q) − p_d‖ [m].
        rotation_error: angle of R(q)ᵀ R_d [rad].
    """

    q: Array
    branch: str
    position_error: float
    rotation_error: float


@dataclass(frozen=True)
class ClosedFormResult:
    """Every closed-form solution of one target.

    Attributes:
        solutions: the distinct solutions inside the joint ranges.
        dropped_outside_limits: solutions that had no representative inside the ranges.
        reason: ``"inside the workspace"``, ``"on the workspace boundary"``, ``"singular: ..."``,
            ``"outside the workspace: ..."`` and similar, in words.
        singular: the target is at a singularity (some joints were chosen, not determined).
    """

    solutions: tuple[Solution, ...]
    dropped_outside_limits: int
    reason: str
    singular: bool = False

    @property
    def success(self) -> bool:
        """At least one solution exists."""
        return len(self.solutions) > 0


def pose_errors(chain: Chain, q: Array, T_target: Array) -> tuple[float, float]:
    """Return (position error [m], rotation error [rad]) of FK(q) against a target pose."""
    T = fk(chain, q)
    position = float(np.linalg.norm(T[:3, 3] - T_target[:3, 3]))
    rotation = rotation_angle(np.ascontiguousarray(T[:3, :3].T @ T_target[:3, :3]))
    return position, rotation


def pose_errors_many(T: Array, T_d: Array) -> tuple[Array, Array]:
    """Position [m] and rotation-angle [rad] errors of poses T (..., 4, 4) against T_d.

    The vectorized form of :func:`pose_errors` (the angle from the trace and the skew part of
    Rᵀ R_d, exact near zero, as :func:`ik.lie.rotation_angle`).
    """
    position = np.linalg.norm(T[..., :3, 3] - T_d[..., :3, 3], axis=-1)
    R = np.einsum("...ji,...jk->...ik", T[..., :3, :3], T_d[..., :3, :3])
    skew = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1
    )
    cos = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return position, np.arctan2(0.5 * np.linalg.norm(skew, axis=-1), cos)


def wrap_angle(angle: float, near: float = 0.0) -> float:
    """Return ``angle`` [rad] shifted by a multiple of 2π into (near − π, near + π]."""
    return float(np.mod(angle - near + np.pi, 2 * np.pi) - np.pi + near)


def wrap_into_limits(
    q: Array, lower: Array, upper: Array, revolute: npt.NDArray[np.bool_], q_near: Array
) -> Array | None:
    """Shift each revolute angle by multiples of 2π into [lower, upper], nearest to ``q_near``.

    Returns:
        The wrapped q, shape (n,), or None when some joint has no representative in its range.
    """
    out = q.copy()
    two_pi = 2 * np.pi
    for i in np.flatnonzero(revolute):
        lo, hi = lower[i], upper[i]
        base = wrap_angle(q[i], q_near[i])
        if lo <= base <= hi:
            out[i] = base
            continue
        candidates = [base + k * two_pi for k in (-2, -1, 1, 2)]
        inside = [c for c in candidates if lo <= c <= hi]
        if not inside:
            return None
        out[i] = min(inside, key=lambda c: abs(c - q_near[i]))
    if np.any(out[~revolute] < lower[~revolute]) or np.any(out[~revolute] > upper[~revolute]):
        return None
    return out
