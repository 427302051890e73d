"""IK along a sampled end-effector trajectory, tick by tick: setpoints, rates, accelerations.

At each tick k the desired pose T_k goes to the chosen IK, warm-started from the previous tick's
setpoint (the closed form keeps the branch nearest to it); the setpoint rates come from inverse
velocity kinematics, q̇ = J†(q)·V_k, and the accelerations from q̈ = J†(A_k − J̇q̇), J̇q̇ taken as a
directional difference of J along q̇. In ``velocity`` mode the setpoints are integrated instead:
q_(k+1) = q_k + dt·J†(V_k + K e_k), the pose error e_k keeping them on the path.
Setpoints depend only on the trajectory, never on the simulation, so a whole trajectory is tracked
in one call (compiled for the closed form and the velocity mode).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ik._jit import jit
from ik._puma_kernel import nearest_kernel
from ik.chain import Chain
from ik.closed_form import closed_form_solver
from ik.dls import DLSOptions, solve_dls
from ik.kinematics import fk_jacobian_kernel
from ik.newton import newton_body
from ik.puma import PumaIK
from ik.velocity import (
    VelocityIKOptions,
    commanded_twist,
    damped_apply,
    damping_for,
    task_rows,
)
from models.errors import ConfigError

Array = npt.NDArray[np.float64]
MODES = ("analytic", "nr", "dls", "velocity")
_H = 1e-7  # [s] step of the directional difference for J̇q̇


@dataclass(frozen=True)
class Tracking:
    """Setpoints for K ticks.

    Attributes:
        q: joint setpoints, shape (K, n) [rad].
        qd: setpoint rates, shape (K, n) [rad/s].
        qdd: setpoint accelerations, shape (K, n) [rad/s²].
        success: the IK met its tolerance at this tick (else the previous setpoint is held),
            shape (K,).
        iterations: solver iterations (0 for closed forms and the velocity mode), shape (K,).
        position_error: ‖p(q_k) − p_k‖ [m], shape (K,).
        rotation_error: rotation error angle [rad], shape (K,).
        damping: λ of the damped pseudoinverse, shape (K,).
        manipulability: √det(J Jᵀ), shape (K,).
    """

    q: Array
    qd: Array
    qdd: Array
    success: npt.NDArray[np.bool_]
    iterations: npt.NDArray[np.int64]
    position_error: Array
    rotation_error: Array
    damping: Array
    manipulability: Array


@jit
def _rates(
    S: Array,
    M: Array,
    q: Array,
    T: Array,
    V: Array,
    A: Array,
    settings: Array,
    qd: Array,
    qdd: Array,
) -> tuple[float, float, float, float]:
    """Write q̇ = J†(V + K e) and q̈ = J†(A − J̇q̇); return (λ, manipulability, pos, rot errors).

    settings = (K, ε, λ_max); one SVD of J serves both solves; the rows are :func:`task_rows`.
    """
    n = q.shape[0]
    J, J2, q2, x = np.empty((6, n)), np.empty((6, n)), np.empty(n), np.empty(6)
    pos, rot = commanded_twist(S, M, q, T, V, settings[0], J, x)
    top = task_rows(n)
    U, sigma, Vt = np.linalg.svd(np.ascontiguousarray(J[top:]), full_matrices=False)
    lam, manip, _ = damping_for(sigma, min(6 - top, n), settings[1], settings[2])
    damped_apply(U, sigma, Vt, lam, x[top:], qd)
    for i in range(n):
        q2[i] = q[i] + _H * qd[i]
    fk_jacobian_kernel(S, M, q2, J2)
    for r in range(6):
        acc = A[r]
        for i in range(n):
            acc -= (J2[r, i] - J[r, i]) / _H * qd[i]
        x[r] = acc
    damped_apply(U, sigma, Vt, lam, x[top:], qdd)
    return lam, manip, pos, rot


@jit
def _track_puma_kernel(
    T: Array, V: Array, A: Array, q0: Array, G: Array,
    S: Array, M: Array, settings: Array, out: Array, info: Array,
) -> None:  # fmt: skip
    """Closed form per tick; out (3, K, n) = (q, q̇, q̈), info (K, 5) = (ok, pos, rot, λ, w)."""
    prev = q0.copy()
    for k in range(T.shape[0]):
        q, _, _, _, found = nearest_kernel(T[k], prev, G)
        if not found:
            q = prev.copy()
        lam, manip, pos, rot = _rates(S, M, q, T[k], V[k], A[k], settings, out[1, k], out[2, k])
        out[0, k] = q
        info[k, 0], info[k, 1], info[k, 2], info[k, 3], info[k, 4] = found, pos, rot, lam, manip
        prev = q


@jit
def _track_velocity_kernel(
    T: Array, V: Array, A: Array, q0: Array, S: Array, M: Array, settings: Array, dt: float,
    out: Array, info: Array,
) -> None:  # fmt: skip
    """Integrate q̇ = J†(V + K e) per tick; same outputs as :func:`_track_puma_kernel`."""
    q = q0.copy()
    for k in range(T.shape[0]):
        out[0, k] = q
        lam, manip, pos, rot = _rates(S, M, q, T[k], V[k], A[k], settings, out[1, k], out[2, k])
        info[k, 0], info[k, 1], info[k, 2], info[k, 3], info[k, 4] = 1.0, pos, rot, lam, manip
        for i in range(q.shape[0]):
            q[i] += dt * out[1, k, i]


def track(
    chain: Chain,
    mode: str,
    T: Array,
    V: Array,
    A: Array,
    q0: npt.ArrayLike,
    dt: float,
    gain: float = 20.0,
    velocity: VelocityIKOptions | None = None,
) -> Tracking:
    """Track K sampled poses.

    Args:
        chain: the kinematic chain.
        mode: ``"analytic"``, ``"nr"``, ``"dls"`` or ``"velocity"``.
        T: desired poses, shape (K, 4, 4).
        V: desired twists (ω, ṗ) in the world frame, shape (K, 6).
        A: desired accelerations (ω̇, p̈), shape (K, 6).
        q0: the configuration before the first tick (warm start), shape (n,) [rad].
        dt: time between ticks [s].
        gain: the velocity mode's closed-loop gain K [1/s].
        velocity: damping settings of the pseudoinverse (its gain is ignored).

    Raises:
        ConfigError: an unknown mode, or ``analytic`` for a chain with no closed form.
    """
    if mode not in MODES:
        raise ConfigError(f"IK mode {mode!r}: allowed {', '.join(MODES)}")
    opt = velocity or VelocityIKOptions()
    K, n = T.shape[0], chain.n
    T, V, A = (np.ascontiguousarray(x, dtype=np.float64) for x in (T, V, A))
    out, info = np.zeros((3, K, n)), np.zeros((K, 5))
    iterations = np.zeros(K, dtype=np.int64)
    start = np.array(q0, dtype=np.float64)
    open_loop = np.array([0.0, opt.threshold, opt.max_damping])
    S, M = chain.S_space, chain.M
    puma = _puma_or_none(chain) if mode == "analytic" else None
    if puma is not None:
        G = puma.geometry
        _track_puma_kernel(T, V, A, start, G, S, M, open_loop, out, info)
    elif mode == "velocity":
        closed = np.array([gain, opt.threshold, opt.max_damping])
        _track_velocity_kernel(T, V, A, start, S, M, closed, dt, out, info)
    else:
        solve = _per_tick_solver(chain, mode)
        prev = start
        for k in range(K):
            q, ok, iterations[k] = solve(T[k], prev)
            q = q if ok else prev
            lam, manip, pos, rot = _rates(
                S, M, q, T[k], V[k], A[k], open_loop, out[1, k], out[2, k]
            )
            out[0, k], info[k] = q, (ok, pos, rot, lam, manip)
            prev = q
    return Tracking(
        out[0],
        out[1],
        out[2],
        info[:, 0] > 0.5,
        iterations,
        info[:, 1],
        info[:, 2],
        info[:, 3],
        info[:, 4],
    )


def _puma_or_none(chain: Chain) -> PumaIK | None:
    try:
        return PumaIK.from_chain(chain)
    except ConfigError:
        return None


TickSolver = Callable[[Array, Array], tuple[Array, bool, int]]


def _per_tick_solver(chain: Chain, mode: str) -> TickSolver:
    """Return solve(T, q_prev) -> (q, success, iterations) for the Python-level modes."""
    if mode == "analytic":
        closed = closed_form_solver(chain)
        if closed is None:
            raise ConfigError("IK mode 'analytic': this model has no closed form (use dls)")

        def analytic(T: Array, prev: Array) -> tuple[Array, bool, int]:
            result = closed(T, prev)
            if not result.solutions:
                return prev, False, 0
            best = min(result.solutions, key=lambda s: float(np.sum((s.q - prev) ** 2)))
            return best.q, True, 0

        return analytic
    if mode == "nr":

        def nr(T: Array, prev: Array) -> tuple[Array, bool, int]:
            r = newton_body(chain, T, prev, 1e-10, 1e-10, 50)
            return r.q, r.success, r.iterations

        return nr
    options = DLSOptions(max_restarts=5)

    def dls(T: Array, prev: Array) -> tuple[Array, bool, int]:
        r = solve_dls(chain, T, prev, options)
        return r.q, r.success, r.iterations

    return dls
