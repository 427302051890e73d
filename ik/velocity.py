"""Inverse velocity kinematics: θ̇ = J†(θ)(V_d + K e) with a singularity-robust damped pseudoinverse.

Twists here are the tool point's world-frame velocity (ω, ṗ), the frame of
:func:`ikservo.ik.kinematics.fk_jacobian_kernel`'s Jacobian J. The pseudoinverse is damped by a λ
that rises smoothly from 0 as the smallest singular value σ_min falls below ``threshold`` ε: λ =
λ_max (1 − (σ_min/ε)²)², continuous with its slope at ε (the classic λ² = (1 − (σ_min/ε)²)λ_max² of
Nakamura & Hanafusa 1986 has an infinite slope there), so J† = Σ σ_i / (σ_i² + λ²) v_i u_iᵀ keeps
joint rates bounded through singularities and equals the exact pseudoinverse away from them. The
closed-loop term K e (e = (log(R_d Rᵀ), p_d − p)) pulls integrated setpoints back onto the path, so
they do not drift. Joint rates are scaled down together (direction kept) to respect per-joint rate
limits.

:func:`finite_difference_rates` is the other method, differences of successive IK solutions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit
from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import error_twist, fk_jacobian_kernel
from ikservo.ik.result import wrap_angle
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class VelocityIKOptions:
    """Settings of :func:`velocity_ik`, validated on construction.

    Attributes:
        gain: closed-loop gain K on the pose error [1/s] (0 for open loop).
        threshold: σ_min below which damping starts, ε [same unit as J].
        max_damping: λ_max, the damping reached at σ_min = 0.
        rate_limit: per-joint |θ̇| limits, shape (n,) [rad/s or m/s], or None.
    """

    gain: float = 20.0
    threshold: float = 0.04
    max_damping: float = 0.04
    rate_limit: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        """Reject negative gains and non-positive thresholds or limits."""
        if not (math.isfinite(self.gain) and self.gain >= 0):
            raise ConfigError(f"VelocityIKOptions.gain must be ≥ 0, got {self.gain}")
        for name in ("threshold", "max_damping"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"VelocityIKOptions.{name} must be positive, got {value}")
        if self.rate_limit is not None and not all(r > 0 for r in self.rate_limit):
            raise ConfigError("VelocityIKOptions.rate_limit entries must be positive")


@dataclass(frozen=True)
class VelocityResult:
    """One inverse-velocity solve.

    Attributes:
        qdot: joint rates, shape (n,) [rad/s or m/s].
        damping: the λ used (0 away from singularities).
        manipulability: Yoshikawa's w = √det(J Jᵀ) = ∏ σ_i.
        condition: σ_max / σ_min of J (inf at a singularity).
        position_error: ‖p_d − p‖ at q [m].
        rotation_error: angle of R_d Rᵀ at q [rad].
        rate_limited: the rates were scaled down to meet the limits.
    """

    qdot: Array
    damping: float
    manipulability: float
    condition: float
    position_error: float
    rotation_error: float
    rate_limited: bool


@jit
def damping_for(sigma: Array, rank: int, eps: float, lam_max: float) -> tuple[float, float, float]:
    """Return (λ, manipulability ∏σ_i, condition σ_max/σ_min) from J's singular values σ.

    ``rank`` is min(rows, columns) of J: fewer singular values than that means σ_min = 0.
    """
    k = sigma.shape[0]
    s_min = sigma[k - 1] if k == rank else 0.0
    lam = 0.0 if s_min >= eps else lam_max * (1.0 - (s_min / eps) ** 2) ** 2
    manip = 1.0
    for i in range(k):
        manip *= sigma[i]
    return lam, manip, (sigma[0] / s_min if s_min > 0 else np.inf)


@jit
def damped_apply(U: Array, sigma: Array, Vt: Array, lam: float, x: Array, out: Array) -> None:
    """Write Σ σ_i/(σ_i² + λ²) v_i u_iᵀ x into out (n,), from the SVD J = U Σ Vᵀ."""
    k = sigma.shape[0]
    coeff = np.empty(k)
    for i in range(k):
        ui = 0.0
        for r in range(U.shape[0]):
            ui += U[r, i] * x[r]
        coeff[i] = sigma[i] / (sigma[i] * sigma[i] + lam * lam) * ui
    for j in range(Vt.shape[1]):
        acc = 0.0
        for i in range(k):
            acc += Vt[i, j] * coeff[i]
        out[j] = acc


@jit
def damped_solve(
    J: Array, V: Array, eps: float, lam_max: float, out: Array
) -> tuple[float, float, float]:
    """Write J† V into out (n,), J† damped as in the module docstring.

    Returns:
        (λ, manipulability ∏σ_i, condition σ_max/σ_min).
    """
    U, sigma, Vt = np.linalg.svd(J, full_matrices=False)
    lam, manip, condition = damping_for(sigma, min(J.shape[0], J.shape[1]), eps, lam_max)
    damped_apply(U, sigma, Vt, lam, V, out)
    return lam, manip, condition


@jit
def commanded_twist(
    S: Array, M: Array, q: Array, T_d: Array, V_d: Array, gain: float, J: Array, x: Array
) -> tuple[float, float]:
    """Write J(q) (6, n) and the commanded twist x = V_d + K e (6,); return (‖p_d − p‖, angle).

    e = (log(R_d Rᵀ), p_d − p) is the pose error at q, world frame.
    """
    cols, p = fk_jacobian_kernel(S, M, q, J)
    w, dp = error_twist(cols, p, T_d)
    for r in range(3):
        x[r] = V_d[r] + gain * w[r]
        x[3 + r] = V_d[3 + r] + gain * dp[r]
    pos = np.sqrt(dp[0] * dp[0] + dp[1] * dp[1] + dp[2] * dp[2])
    return pos, np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])


@jit
def task_rows(n: int) -> int:
    """Return the first row of J an n-joint arm tracks: 0 (all six) or 3 (the linear rows).

    Below six joints (the planar arm) the orientation follows from the position.
    """
    return 0 if n >= 6 else 3


@jit
def velocity_kernel(
    S: Array,
    M: Array,
    q: Array,
    T_d: Array,
    V_d: Array,
    settings: Array,
    rate_limit: Array,
    qdot: Array,
) -> tuple[float, float, float, float, float, bool]:
    """Write θ̇ into qdot (n,); settings = (K, ε, λ_max); rate_limit (n,) or (0,).

    Returns:
        (λ, manipulability, condition, position error, rotation error, rate limited).
    """
    n = q.shape[0]
    J, V = np.empty((6, n)), np.empty(6)
    pos, rot = commanded_twist(S, M, q, T_d, V_d, settings[0], J, V)
    top = task_rows(n)
    Jr = np.ascontiguousarray(J[top:])
    lam, manip, condition = damped_solve(Jr, V[top:], settings[1], settings[2], qdot)
    limited = False
    if rate_limit.shape[0] == n:
        ratio = 1.0
        for j in range(n):
            ratio = max(ratio, abs(qdot[j]) / rate_limit[j])
        if ratio > 1.0:
            limited = True
            for j in range(n):
                qdot[j] /= ratio
    return lam, manip, condition, pos, rot, limited


_NO_LIMIT = np.empty(0)


def velocity_ik(
    chain: Chain,
    q: npt.ArrayLike,
    T_d: npt.ArrayLike,
    V_d: npt.ArrayLike,
    options: VelocityIKOptions | None = None,
) -> VelocityResult:
    """Return the joint rates that track the desired pose and twist.

    Args:
        chain: the kinematic chain.
        q: current joint setpoint, shape (n,) [rad or m].
        T_d: desired tool pose in the world frame, shape (4, 4).
        V_d: desired tool-point twist (ω, ṗ) in the world frame, shape (6,) [rad/s, m/s].
        options: gain, damping and rate limits; default :class:`VelocityIKOptions`.
    """
    opt = options or VelocityIKOptions()
    limit = _NO_LIMIT if opt.rate_limit is None else np.asarray(opt.rate_limit, dtype=np.float64)
    if limit.shape[0] not in (0, chain.n):
        raise ConfigError(f"rate_limit needs {chain.n} entries, got {limit.shape[0]}")
    qdot = np.empty(chain.n)
    lam, manip, cond, pos, rot, limited = velocity_kernel(
        chain.S_space,
        chain.M,
        np.asarray(q, dtype=np.float64),
        np.ascontiguousarray(T_d, dtype=np.float64),
        np.asarray(V_d, dtype=np.float64),
        np.array([opt.gain, opt.threshold, opt.max_damping]),
        limit,
        qdot,
    )
    return VelocityResult(qdot, lam, manip, cond, pos, rot, limited)


def finite_difference_rates(
    q_prev: npt.ArrayLike, q_next: npt.ArrayLike, dt: float, revolute: npt.ArrayLike
) -> Array:
    """Return (q_next − q_prev) / dt, revolute differences wrapped into (−π, π].

    Args:
        q_prev: the previous IK solution, shape (n,).
        q_next: the next IK solution, shape (n,).
        dt: the time between them [s], > 0.
        revolute: which joints are revolute, shape (n,) bool.
    """
    if not dt > 0:
        raise ConfigError(f"dt must be positive, got {dt}")
    a, b = np.asarray(q_prev, dtype=np.float64), np.asarray(q_next, dtype=np.float64)
    d = b - a
    for i in np.flatnonzero(np.asarray(revolute)):
        d[i] = wrap_angle(float(d[i]))
    return d / dt
