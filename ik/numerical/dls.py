"""Robust numerical IK: damped least squares (Levenberg-Marquardt) inside the joint limits.

Each attempt iterates Δq = (JᵀJ + λI)⁻¹ Jᵀ e, with e = (ω_err, p_d − p): ω_err = log(R_d Rᵀ) and the
position error, both in the world frame, and J the world-frame geometric Jacobian of the tool point
(J_s with its linear rows moved to the tool point). The damping follows the error, λ = λ₀‖e‖²
(Chan and Lawrence): a trial step that does not lower ½‖e‖² is undone and λ grows ×5, and as the
error vanishes so does λ, so the last steps are Gauss-Newton's, also beside a wrist singularity
(where a slowly shrinking λ used to stall attempts a few micrometres from the target). Steps are
limited to ``step_limit`` [rad or m]. The iterates are free to leave the joint limits on their way:
a converged q has each angle shifted by 2πk into the limits (nearest the attempt's start), and one
that no shift brings inside ends the attempt, unless the target is redundant (a position: fewer
rows than joints), whose solutions come in families that may go on inside the limits: the attempt
then goes on from q clipped into the limits, projected into them. (Projecting every iterate into
the limits pinned most attempts on a limit short of a pose solution near one: per attempt 1-7 %
of random starts reached such targets, and 51 attempts missed about 1 target in 1000.) An attempt
that stalls, or whose solution is outside the limits, is restarted from a uniformly random q
inside the limits, within a restart and a time budget. Success is strict: position and rotation
errors below their tolerances (1e-10 m and 1e-10 rad by default) at a q inside the limits; a
failure's q is inside them too. A position-only target zeroes the rotation rows of e and J. Every
loop is bounded (iterations, damping trials, attempts), and NaN or ±inf in the target or the
start is refused before any of them runs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import NoReturn

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk_kernel
from ikservo.ik.lie import inv_se3, log_se3
from ikservo.ik.numerical._dls_kernel import (
    BAD_INPUT,
    CONVERGED,
    ENDINGS,
    EXHAUSTED,
    OUTSIDE_LIMITS,
    STALLED,
    attempts_kernel,
    pack,
)
from ikservo.ik.result import IKResult, Iterate, TargetKind, closest, require_target_kind
from ikservo.ik.tolerances import STRICT
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]

_TOP_ROW = {"pose": 0, "position": 3}  # the first row of the error that is a target
# how attempts that did not converge ended, in the order the reason lists them
_ENDED = (
    (STALLED, "stalled"),
    (OUTSIDE_LIMITS, "converged outside the joint limits"),
    (EXHAUSTED, "ran out of iterations"),
)


@dataclass(frozen=True)
class DLSOptions:
    """Settings of :func:`solve_dls`, validated on construction.

    Attributes:
        position_tolerance: success needs ‖p − p_d‖ below this [m].
        rotation_tolerance: success needs the rotation error angle below this [rad].
        max_iterations: iterations per attempt.
        max_restarts: random restarts after the first attempt.
        time_budget: wall-clock limit over all attempts [s]; None for no limit.
        step_limit: largest joint change per iteration [rad or m].
        initial_damping: λ₀ of the damping λ = λ₀‖e‖² at every iteration (e stacking [rad] and
            [m], as the cost ½‖e‖² does), before any growth for rejected trial steps.
        seed: seed of the restart draws (the same seed gives the same result).
    """

    position_tolerance: float = STRICT
    rotation_tolerance: float = STRICT
    max_iterations: int = 100
    max_restarts: int = 50
    time_budget: float | None = None
    step_limit: float = 1.0
    initial_damping: float = 0.1
    seed: int = 0

    @cached_property
    def settings(self) -> Array:
        """(position tolerance, rotation tolerance, step limit, initial damping) for the kernel."""
        return np.array(
            [
                self.position_tolerance,
                self.rotation_tolerance,
                self.step_limit,
                self.initial_damping,
            ]
        )

    def __post_init__(self) -> None:
        """Reject non-positive tolerances, limits and budgets."""
        for name in ("position_tolerance", "rotation_tolerance", "step_limit", "initial_damping"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"DLSOptions.{name} must be a positive number, got {value}")
        if self.max_iterations < 1 or self.max_restarts < 0:
            raise ConfigError("DLSOptions: max_iterations must be ≥ 1 and max_restarts ≥ 0")
        if self.time_budget is not None and not self.time_budget > 0:
            raise ConfigError(f"DLSOptions.time_budget must be positive, got {self.time_budget}")


@lru_cache(maxsize=64)
def _packed(chain: Chain) -> Array:
    """The chain's screw axes, limits and restart box packed for :func:`attempts_kernel`."""
    return pack(chain.S_space, chain.q_lower, chain.q_upper, *chain.sample_box)


_DEFAULT = DLSOptions()
_NO_HISTORY = np.empty((0, 0))
_CHUNK = 8  # attempts per compiled call between checks of the time budget


def solve_dls(
    chain: Chain,
    T_sd: npt.ArrayLike,
    q0: npt.ArrayLike | None = None,
    options: DLSOptions = _DEFAULT,
    record: bool = False,
    target: TargetKind = "pose",
) -> IKResult:
    """Solve for the tool pose ``T_sd`` inside the joint limits.

    Args:
        chain: the kinematic chain.
        T_sd: desired tool pose in the world frame, shape (4, 4).
        q0: initial guess, shape (n,) [rad or m] (projected into the limits); default the middle
            of the limits.
        options: tolerances and budgets.
        record: keep every iterate of every attempt in ``history``.
        target: ``"pose"``, or ``"position"`` to reach T_sd's translation only (the rotation
            error is then NaN).

    Returns:
        An :class:`IKResult`; ``success`` only when both errors are within tolerance (q is always
        inside the limits). On failure q is the best attempt's and the reason says how far its
        pose is from the target.

    Raises:
        ConfigError: T_sd or q0 holds NaN or inf, is the wrong shape, or target is unknown.
    """
    opt = options
    top = _TOP_ROW.get(target)
    if top is None:
        require_target_kind(target)  # raises, naming the kinds
        top = 0
    T_d = np.ascontiguousarray(T_sd, dtype=np.float64)
    P = _packed(chain)
    lo, hi = chain.sample_box
    q = 0.5 * (lo + hi) if q0 is None else np.array(q0, dtype=np.float64)
    if T_d.ndim != 2 or q.ndim != 1:
        _refuse(T_d, q, chain.n)
    deadline = None if opt.time_budget is None else time.perf_counter() + opt.time_budget
    total_attempts = opt.max_restarts + 1
    chunk = total_attempts if deadline is None else _CHUNK
    history: list[Iterate] = []
    endings = np.zeros(ENDINGS, dtype=np.int64)
    iterations, used, status, pos, rot = 0, 0, EXHAUSTED, np.inf, np.inf
    best_q = q
    while used < total_attempts:
        k = min(chunk, total_attempts - used)
        buffer = np.empty(((opt.max_iterations + 1) * k, chain.n)) if record else _NO_HISTORY
        q_chunk = q if used == 0 else np.empty(chain.n)  # later chunks start at random draws
        its, ran, status, p_err, r_err = attempts_kernel(
            P,
            chain.M,
            chain.revolute,
            T_d,
            q_chunk,
            used,
            k,
            opt.seed,
            opt.max_iterations,
            opt.settings,
            top,
            buffer,
            endings,
        )
        if status == BAD_INPUT:  # nothing ran
            _refuse(T_d, q, chain.n)
        iterations += its
        used += ran
        if record:
            history.extend(_iterates(chain, buffer[: its + ran], T_d, top))
        if p_err + r_err < pos + rot:
            best_q, pos, rot = q_chunk, p_err, r_err
        if status == CONVERGED:
            rotation = rot if top == 0 else np.nan
            return IKResult(
                best_q, True, iterations, used - 1, pos, rotation, "converged", tuple(history)
            )
        if deadline is not None and time.perf_counter() > deadline:
            reason = f"time budget of {opt.time_budget} s spent after {used - 1} restarts"
            break
    else:
        reason = f"not converged within {opt.max_restarts} restarts"
    reason += f" ({_endings(endings)})"
    reason += "; " + closest(pos, _rotation(rot, top), "closest pose found")
    return IKResult(
        best_q, False, iterations, used - 1, pos, _rotation(rot, top), reason, tuple(history)
    )


def _refuse(T_d: Array, q: Array, n: int) -> NoReturn:
    """Raise the ConfigError that says what is wrong with T_sd or q0."""
    if T_d.shape != (4, 4) or q.shape != (n,):
        raise ConfigError(
            f"solve_dls: T_sd must be (4, 4) and q0 ({n},), got {T_d.shape} and {q.shape}"
        )
    name = "T_sd" if not np.isfinite(T_d).all() else "q0"
    raise ConfigError(f"solve_dls: {name} holds a non-finite number (NaN or inf)")


def _endings(endings: npt.NDArray[np.int64]) -> str:
    """How the attempts ended, e.g. ``51 attempts: 12 stalled, 39 converged outside the ...``.

    Args:
        endings: attempts by kernel status, shape (ENDINGS,).
    """
    parts = [f"{endings[status]} {words}" for status, words in _ENDED if endings[status]]
    total = int(endings.sum())
    return f"{total} attempt{'s' if total != 1 else ''}: {', '.join(parts)}"


def _rotation(rot: float, top: int) -> float:
    """The rotation error to report: NaN for a position-only target (not a target)."""
    return float("nan") if top == 3 else rot


def _iterates(chain: Chain, qs: Array, T_d: Array, top: int) -> list[Iterate]:
    """Iterates with the body error twist's norms, as the textbook solvers report them.

    For a position-only target (``top`` = 3) ‖ω_b‖ is NaN and ‖v_b‖ the position error.
    """
    out = []
    for q in qs:
        T = fk_kernel(chain.S_space, chain.M, q)
        if top == 3:
            out.append(
                Iterate(q.copy(), float("nan"), float(np.linalg.norm(T_d[:3, 3] - T[:3, 3])))
            )
            continue
        V_b = log_se3(inv_se3(T) @ T_d)
        w, v = float(np.linalg.norm(V_b[:3])), float(np.linalg.norm(V_b[3:]))
        out.append(Iterate(q.copy(), w, v))
    return out
