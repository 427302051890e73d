"""Typed results of the IK solvers (records, never bare tuples) and the checks at their edge.

A target is a pose (position and orientation) unless the caller asks for its position only
(:data:`TargetKind`); solvers never quietly drop part of a target.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit
from ikservo.ik.chain import Chain
from ikservo.ik.closed_form._closed_form_kernel import is_pose
from ikservo.ik.kinematics import fk
from ikservo.ik.lie import rotation_angle
from ikservo.ik.tolerances import ORTHONORMAL
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
TargetKind = Literal["pose", "position"]
TARGET_KINDS: tuple[TargetKind, ...] = ("pose", "position")
# what IK along a trajectory tracks of each target (ikservo.ik.tracking.trajectory): the 4-DOF arm's
# position and approach angle besides the pose and the position
TaskKind = Literal["pose", "position", "position+approach"]
TASKS: tuple[TaskKind, ...] = ("pose", "position", "position+approach")


def require_finite(name: str, value: npt.ArrayLike) -> Array:
    """Return ``value`` as a float64 array, or raise when it holds NaN or ±inf.

    Raises:
        ConfigError: a non-finite entry (the message names ``name`` and the first index).
    """
    a = np.asarray(value, dtype=np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        where = f"[{', '.join(map(str, index))}]" if index else ""
        raise ConfigError(f"{name}{where} must be a finite number, got {a[bad][0]}")
    return a


def check_pose(T_sd: npt.ArrayLike, name: str = "T_sd") -> Array:
    """Return T_sd as a (4, 4) float array, or raise when it is not a finite pose.

    Raises:
        ConfigError: the wrong shape, a non-finite entry, or a top-left block that is not a
            rotation (RᵀR = I within ORTHONORMAL, det +1).
    """
    T = np.ascontiguousarray(T_sd, dtype=np.float64)
    if T.shape != (4, 4) or not is_pose(T):
        raise ConfigError(
            f"{name} must be a finite (4, 4) pose whose top-left 3x3 block is a rotation "
            f"(RᵀR = I within {ORTHONORMAL:g}, det +1); got {T.tolist()}"
        )
    return T


def check_q(q: npt.ArrayLike | None, n: int, name: str = "q_prev") -> Array:
    """Return q as a finite (n,) float array (zeros for None), or raise.

    Raises:
        ConfigError: not n finite numbers (the message names ``name``).
    """
    if q is None:
        return np.zeros(n)
    out = np.array(q, dtype=np.float64)
    if out.shape != (n,) or not np.isfinite(out).all():
        raise ConfigError(f"{name} must be {n} finite numbers, got {out.tolist()}")
    return out


def require_target_kind(target: str) -> TargetKind:
    """Return ``target`` as a :data:`TargetKind`.

    Raises:
        ConfigError: not one of :data:`TARGET_KINDS`.
    """
    for kind in TARGET_KINDS:
        if target == kind:
            return kind
    raise ConfigError(f"target {target!r}: allowed {', '.join(TARGET_KINDS)}")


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


class Solution(NamedTuple):
    """One closed-form solution.

    A named tuple (read-only, as a frozen dataclass): the closed forms make up to 8 a call, and a
    tuple is built without a Python-level constructor (``tuple.__new__``).

    Attributes:
        q: joint positions, shape (n,) [rad or m], wrapped into the joint ranges.
        branch: the branch label, e.g. ``"shoulder=right elbow=up wrist=noflip"``.
        position_error: ‖p(q) − p_d‖ [m].
        rotation_error: angle of R(q)ᵀ R_d [rad].
    """

    q: Array
    branch: str
    position_error: float
    rotation_error: float


class ClosedFormResult(NamedTuple):
    """Every closed-form solution of one target (a named tuple, as :class:`Solution`).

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


def closest(position_error: float, rotation_error: float, what: str) -> str:
    """Say how far the closest pose is, e.g. ``closest reachable pose: 1.7e-05 m, 0 rad away``.

    Args:
        position_error: its position error [m].
        rotation_error: its rotation error [rad]; NaN for a position-only target.
        what: the words before the colon (``closest reachable pose``, ``closest pose found``).
    """
    if np.isnan(rotation_error):
        return f"{what.replace('pose', 'position')}: {position_error:.2g} m away"
    return f"{what}: {position_error:.2g} m, {rotation_error:.2g} rad away"


def pose_errors(chain: Chain, q: Array, T_target: Array) -> tuple[float, float]:
    """Return (position error [m], rotation error [rad]) of FK(q) against a target pose."""
    T = fk(chain, q)
    position = float(np.linalg.norm(T[:3, 3] - T_target[:3, 3]))
    rotation = rotation_angle(np.ascontiguousarray(T[:3, :3].T @ T_target[:3, :3]))
    return position, rotation


def pose_errors_many(T: Array, T_d: Array) -> tuple[Array, Array]:
    """Position [m] and rotation-angle [rad] errors of poses T (..., K, 4, 4) against T_d.

    The vectorized form of :func:`pose_errors` (the angle from the trace and the skew part of
    Rᵀ R_d, exact near zero, as :func:`ikservo.ik.lie.rotation_angle`). T_d broadcasts against T.
    """
    T = np.asarray(T, dtype=np.float64)
    if T.ndim < 2 or T.shape[-2:] != (4, 4):
        raise ValueError(f"pose_errors_many: T must be (..., 4, 4), got {T.shape}")
    T_d = np.broadcast_to(np.asarray(T_d, dtype=np.float64), T.shape)
    lead = 0  # the leading axes along which T_d repeats: the kernel cycles through the rest
    while lead < T.ndim - 2 and T_d.strides[lead] == 0:
        lead += 1
    block = T_d[(0,) * lead]
    flat = np.ascontiguousarray(T.reshape(-1, 4, 4))
    position, sin, cos = pose_errors_kernel(flat, np.ascontiguousarray(block).reshape(-1, 4, 4))
    rotation = np.arctan2(sin, cos)  # numpy's, whose SIMD form can differ from libm's by an ulp
    return position.reshape(T.shape[:-2]), rotation.reshape(T.shape[:-2])


@jit
def pose_errors_kernel(T: Array, T_d: Array) -> tuple[Array, Array, Array]:
    """Position error [m] and the rotation angle's sin and cos, each (m,), of T against T_d.

    T is (m, 4, 4), T_d (k, 4, 4): row r against T_d[r % k]. Each sum runs left to right, as
    numpy's over three terms, so the figures are the bits of the numpy form (einsum, norm,
    trace; a test compares them).
    """
    m, k = T.shape[0], T_d.shape[0]
    position, sin, cos = np.empty(m), np.empty(m), np.empty(m)
    R = np.empty((3, 3))
    for r in range(m):
        A, B = T[r], T_d[r % k]
        dx, dy, dz = A[0, 3] - B[0, 3], A[1, 3] - B[1, 3], A[2, 3] - B[2, 3]
        position[r] = np.sqrt(dx * dx + dy * dy + dz * dz)
        for i in range(3):  # R = Aᵀ B
            for c in range(3):
                R[i, c] = A[0, i] * B[0, c] + A[1, i] * B[1, c] + A[2, i] * B[2, c]
        s0, s1, s2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
        sin[r] = 0.5 * np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        cos[r] = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    return position, sin, cos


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


def enforce_limits(chain: Chain, result: IKResult, q_near: Array) -> IKResult:
    """Return ``result`` with q shifted by 2π per revolute joint into the limits, nearest q_near.

    Shifting a revolute angle by 2π leaves the pose unchanged, so the errors stay valid. A
    successful result with some joint that has no representative inside its range becomes a
    failure saying which; an unsuccessful one keeps its q when it cannot be shifted in.

    Args:
        chain: the kinematic chain (its limits and joint types).
        result: a solver's outcome, q of shape (n,).
        q_near: the configuration to stay near, shape (n,) (e.g. the previous setpoint).
    """
    wrapped = wrap_into_limits(result.q, chain.q_lower, chain.q_upper, chain.revolute, q_near)
    if wrapped is not None:
        return replace(result, q=wrapped)
    if not result.success:
        return result
    i = next(
        i
        for i in range(chain.n)
        if wrap_into_limits(
            result.q[i : i + 1],
            chain.q_lower[i : i + 1],
            chain.q_upper[i : i + 1],
            chain.revolute[i : i + 1],
            q_near[i : i + 1],
        )
        is None
    )
    unit = "rad" if chain.revolute[i] else "m"
    reason = (
        f"converged outside the joint limits: {chain.joint_names[i]} = {result.q[i]:.6g} {unit}"
        f" (range [{chain.q_lower[i]:.6g}, {chain.q_upper[i]:.6g}])"
    )
    return replace(result, success=False, reason=reason)
