"""Newton-Raphson IK exactly as in Modern Robotics §6.2: undamped, with the iterate history.

Three forms:
- :func:`newton_body`: θ ← θ + J_b†(θ) V_b with [V_b] = log(T_sb(θ)⁻¹ T_sd) (Algorithm §6.2.2);
- :func:`newton_space`: θ ← θ + J_s†(θ) V_s with V_s = [Ad_{T_sb}] V_b;
- :func:`newton_coordinates`: the minimum-coordinate form θ ← θ + J†(θ)(x_d − f(θ)), e.g.
  :func:`newton_position` for a position-only target.
Each stops when ‖ω_b‖ < ε_ω and ‖v_b‖ < ε_v (or ‖x_d − f(θ)‖ < ε), or after ``max_iterations``.
Being undamped, they reproduce the book's worked examples iterate by iterate; for real use,
:mod:`ikservo.ik.numerical.dls` is robust.

A target the arm cannot reach exactly (a pose off a planar arm's reach, or rounded numbers) ends
at a least-squares point, where the Newton step vanishes: the solve stops there and says how far
that closest reachable pose is. NaN or ±inf in the target or the start is refused before the loop
(a NaN pose used to make the pseudoinverse raise); an iterate that overflows stops it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk, jacobian_body, jacobian_space, point_jacobian
from ikservo.ik.lie import adjoint, inv_se3, log_se3
from ikservo.ik.result import IKResult, Iterate, closest, pose_errors, require_finite
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
STALL_STEP = 1e-12  # [rad or m] a Newton step this small (max-norm) moves nothing: stalled


def _check(eps: dict[str, float], max_iterations: int) -> None:
    """Reject tolerances that are not positive numbers and a negative iteration limit."""
    for name, value in eps.items():
        if not (np.isfinite(value) and value > 0):
            raise ConfigError(f"{name} must be a positive number, got {value}")
    if max_iterations < 0:
        raise ConfigError(f"max_iterations must be ≥ 0, got {max_iterations}")


def _stop_reason(stalled: bool, diverged: bool, i: int, max_iterations: int) -> str:
    """Why an unconverged loop stopped, before the distance is added."""
    if diverged:
        return f"diverged: the error at iterate {i} is not finite"
    if stalled:
        return f"stalled at a least-squares point after {i} iterations"
    return f"not converged after {max_iterations} iterations"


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
    T_sd = require_finite("T_sd", T_sd)
    q = require_finite("q0", q0).copy()
    _check({"eps_omega": eps_omega, "eps_v": eps_v}, max_iterations)
    history: list[Iterate] = []
    stalled = diverged = False
    i = 0
    for i in range(max_iterations + 1):
        T_sb = fk(chain, q)
        V_b = log_se3(inv_se3(T_sb) @ T_sd)
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is tested just below
            w_norm, v_norm = float(np.linalg.norm(V_b[:3])), float(np.linalg.norm(V_b[3:]))
        if not np.isfinite(w_norm + v_norm):  # overflowed: no step can be taken from here
            diverged = True
            break
        if record:
            history.append(Iterate(q.copy(), w_norm, v_norm))
        if w_norm < eps_omega and v_norm < eps_v:
            position, rotation = pose_errors(chain, q, T_sd)
            return IKResult(q, True, i, 0, position, rotation, "converged", tuple(history))
        if i == max_iterations:
            break
        if space:
            dq = np.linalg.pinv(jacobian_space(chain, q)) @ (adjoint(T_sb) @ V_b)
        else:
            dq = np.linalg.pinv(jacobian_body(chain, q)) @ V_b
        if not np.abs(dq).max(initial=0.0) > STALL_STEP:
            stalled = True
            break
        q = q + dq
    with np.errstate(over="ignore", invalid="ignore"):  # a diverged iterate reports inf
        position, rotation = pose_errors(chain, q, T_sd)
    reason = _stop_reason(stalled, diverged, i, max_iterations)
    what = "closest reachable pose" if stalled else "last iterate"
    reason += "; " + closest(position, rotation, what)
    return IKResult(q, False, i, 0, position, rotation, reason, tuple(history))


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
        (q, converged, iterations, history); an unconverged loop that stopped before
        ``max_iterations`` stalled at a least-squares point or diverged.

    Raises:
        ConfigError: x_d or q0 holds NaN or inf, or eps is not a positive number.
    """
    target = require_finite("x_d", x_d)
    q = require_finite("q0", q0).copy()
    _check({"eps": eps}, max_iterations)
    history: list[Iterate] = []
    i = 0
    for i in range(max_iterations + 1):
        e = target - f(q)
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is tested just below
            err = float(np.linalg.norm(e))
        if not np.isfinite(err):
            break
        if record:
            history.append(Iterate(q.copy(), float("nan"), err))
        if err < eps:
            return q, True, i, tuple(history)
        if i == max_iterations:
            break
        dq = np.linalg.pinv(jacobian(q)) @ e
        if not np.abs(dq).max(initial=0.0) > STALL_STEP:
            break
        q = q + dq
    return q, False, i, tuple(history)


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
    p_target = require_finite("p_d", p_d)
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
    if ok:
        reason = "converged"
    else:
        stalled = iterations < max_iterations and np.isfinite(err)
        reason = _stop_reason(stalled, not np.isfinite(err), iterations, max_iterations)
        reason += "; " + closest(
            err, float("nan"), "closest reachable pose" if stalled else "last iterate"
        )
    return IKResult(q, ok, iterations, 0, err, float("nan"), reason, history)
