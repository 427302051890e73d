"""Newton-Raphson IK exactly as in Modern Robotics §6.2: undamped, with the iterate history.

Three forms:
- :func:`newton_body`: θ ← θ + J_b†(θ) V_b with [V_b] = log(T_sb(θ)⁻¹ T_sd) (Algorithm §6.2.2);
- :func:`newton_space`: θ ← θ + J_s†(θ) V_s with V_s = [Ad_{T_sb}] V_b;
- :func:`newton_coordinates`: the minimum-coordinate form θ ← θ + J†(θ)(x_d − f(θ)), e.g.
  :func:`newton_position` for a position-only target.
Each stops when ‖ω_b‖ < ε_ω and ‖v_b‖ < ε_v (or ‖x_d − f(θ)‖ < ε), or after ``max_iterations``.
Being undamped, they reproduce the book's worked examples iterate by iterate; for real use,
:mod:`ik.dls` is robust.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from ik.chain import Chain
from ik.kinematics import fk, jacobian_body, jacobian_space, point_jacobian
from ik.lie import adjoint, inv_se3, log_se3
from ik.result import IKResult, Iterate, pose_errors

Array = npt.NDArray[np.float64]


def _twist_loop(
    chain: Chain,
    T_sd: Array,
    q0: npt.ArrayLike,
    space: bool,
    eps_omega: float,
    eps_v: float,
    max_iterations: int,
    record: bool,
) -> IKResult:
    """The Newton-Raphson loop of both twist forms; ``space`` picks θ ← θ + J_s† [Ad_T_sb] V_b."""
    q = np.array(q0, dtype=np.float64)
    history: list[Iterate] = []
    for i in range(max_iterations + 1):
        T_sb = fk(chain, q)
        V_b = log_se3(inv_se3(T_sb) @ T_sd)
        w_norm, v_norm = float(np.linalg.norm(V_b[:3])), float(np.linalg.norm(V_b[3:]))
        if record:
            history.append(Iterate(q.copy(), w_norm, v_norm))
        if w_norm < eps_omega and v_norm < eps_v:
            position, rotation = pose_errors(chain, q, T_sd)
            return IKResult(q, True, i, 0, position, rotation, "converged", tuple(history))
        if i == max_iterations:
            break
        if space:
            q = q + np.linalg.pinv(jacobian_space(chain, q)) @ (adjoint(T_sb) @ V_b)
        else:
            q = q + np.linalg.pinv(jacobian_body(chain, q)) @ V_b
    position, rotation = pose_errors(chain, q, T_sd)
    reason = f"not converged after {max_iterations} iterations"
    return IKResult(q, False, max_iterations, 0, position, rotation, reason, tuple(history))


def newton_body(
    chain: Chain,
    T_sd: Array,
    q0: npt.ArrayLike,
    eps_omega: float = 1e-3,
    eps_v: float = 1e-4,
    max_iterations: int = 20,
    record: bool = False,
) -> IKResult:
    """Body-twist Newton-Raphson (Modern Robotics, IKinBody).

    Args:
        chain: the kinematic chain.
        T_sd: the desired tool pose in the world frame, shape (4, 4).
        q0: initial guess, shape (n,) [rad or m].
        eps_omega: tolerance on ‖ω_b‖ [rad] (the book's default 1e-3).
        eps_v: tolerance on ‖v_b‖ [m] (the book's default 1e-4).
        max_iterations: iteration limit.
        record: keep every iterate in ``history``.
    """
    return _twist_loop(chain, T_sd, q0, False, eps_omega, eps_v, max_iterations, record)


def newton_space(
    chain: Chain,
    T_sd: Array,
    q0: npt.ArrayLike,
    eps_omega: float = 1e-3,
    eps_v: float = 1e-4,
    max_iterations: int = 20,
    record: bool = False,
) -> IKResult:
    """Space-twist Newton-Raphson (Modern Robotics, IKinSpace); arguments as :func:`newton_body`.

    The stopping test uses the body twist's norms, as the book does, so both forms stop together.
    """
    return _twist_loop(chain, T_sd, q0, True, eps_omega, eps_v, max_iterations, record)


def newton_coordinates(
    f: Callable[[Array], Array],
    jacobian: Callable[[Array], Array],
    x_d: npt.ArrayLike,
    q0: npt.ArrayLike,
    eps: float = 1e-4,
    max_iterations: int = 20,
    record: bool = False,
) -> tuple[Array, bool, int, tuple[Iterate, ...]]:
    """Minimum-coordinate Newton-Raphson θ ← θ + J†(θ)(x_d − f(θ)) (Modern Robotics §6.2.1).

    Args:
        f: forward map from q (n,) to coordinates x (m,).
        jacobian: ∂f/∂q at q, shape (m, n).
        x_d: desired coordinates, shape (m,).
        q0: initial guess, shape (n,).
        eps: tolerance on ‖x_d − f(θ)‖.
        max_iterations: iteration limit.
        record: keep every iterate (its ``v_b_norm`` is ‖x_d − f(θ)‖, ``omega_b_norm`` is nan).

    Returns:
        (q, converged, iterations, history).
    """
    q = np.array(q0, dtype=np.float64)
    target = np.asarray(x_d, dtype=np.float64)
    history: list[Iterate] = []
    for i in range(max_iterations + 1):
        e = target - f(q)
        err = float(np.linalg.norm(e))
        if record:
            history.append(Iterate(q.copy(), float("nan"), err))
        if err < eps:
            return q, True, i, tuple(history)
        if i == max_iterations:
            break
        q = q + np.linalg.pinv(jacobian(q)) @ e
    return q, False, max_iterations, tuple(history)


def position_jacobian(chain: Chain, q: Array) -> Array:
    """Return ∂p/∂q of the tool point in the world frame, shape (3, n)."""
    return point_jacobian(chain, q)[3:]


def newton_position(
    chain: Chain,
    p_d: npt.ArrayLike,
    q0: npt.ArrayLike,
    eps: float = 1e-4,
    max_iterations: int = 20,
    record: bool = False,
) -> IKResult:
    """Position-only minimum-coordinate Newton-Raphson: x = p(θ), the tool point [m].

    Returns:
        An :class:`IKResult` whose ``rotation_error`` is nan (orientation is not a target).
    """
    p_target = np.asarray(p_d, dtype=np.float64)
    q, ok, iterations, history = newton_coordinates(
        lambda q: fk(chain, q)[:3, 3],
        lambda q: position_jacobian(chain, q),
        p_target,
        q0,
        eps,
        max_iterations,
        record,
    )
    err = float(np.linalg.norm(fk(chain, q)[:3, 3] - p_target))
    reason = "converged" if ok else f"not converged after {max_iterations} iterations"
    return IKResult(q, ok, iterations, 0, err, float("nan"), reason, history)
