"""IK for N targets at once, one call per control tick: the online half of :mod:`.trajectory`.

:class:`OnlineIK` keeps each simulation's previous setpoint (the warm start, and the branch the
closed form stays nearest to; in the velocity mode, the integrator's state) and solves all N
targets of a tick in one call: the compiled closed form where the arm has one, warm-started DLS or
Newton-Raphson otherwise, or the velocity mode; setpoint rates from inverse velocity kinematics.
:class:`TickIK` is the per-tick machinery both paths share.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.closed_form.dispatch import ClosedForm, closed_form_family, closed_form_solver
from ikservo.ik.closed_form.puma import PumaIK
from ikservo.ik.closed_form.stanford import StanfordIK
from ikservo.ik.numerical.dls import solve_dls
from ikservo.ik.numerical.newton import newton_body, newton_position
from ikservo.ik.result import TargetKind, pose_errors, wrap_into_limits
from ikservo.ik.tracking import _task_kernel
from ikservo.ik.tracking import _tick_ik as kernel
from ikservo.ik.tracking.options import MODES, TaskKind, Tracking, TrackOptions, check_mode
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]


class TickIK:
    """Solves rows of targets: sequential ticks (planned) or independent targets (online).

    Args:
        chain: the kinematic chain.
        mode: one of :data:`ikservo.ik.tracking.options.MODES`.
        options: gains, tolerances and solver settings.
        dt: time between ticks [s] (the velocity mode integrates over it).

    Raises:
        ConfigError: an unknown mode, ``analytic`` for a chain with no closed form, or a task the
            arm cannot track (:meth:`ikservo.ik.tracking.options.TrackOptions.task_of`).
    """

    def __init__(self, chain: Chain, mode: str, options: TrackOptions, dt: float) -> None:
        """Pick the solver: a compiled closed form per family where there is one."""
        check_mode(mode)
        if not (np.isfinite(dt) and dt > 0):
            raise ConfigError(f"IK period must be a positive number of seconds, got {dt}")
        self.chain, self.mode, self.options, self.dt = chain, mode, options, dt
        self.task: TaskKind = options.task_of(chain)
        self.settings = options.settings(chain, closed_loop=mode == "velocity")
        self.task_record = options.task_record(chain)
        self.target: TargetKind = "pose" if self.task == "pose" else "position"
        self.puma: PumaIK | None = None
        self.stanford: StanfordIK | None = None
        self.arm4dof: Arm4DofIK | None = None
        self.closed: ClosedForm | None = None
        if mode == "analytic":
            family = closed_form_family(chain)
            if self.task == "position+approach" and isinstance(family, Arm4DofIK):
                self.arm4dof = family
            elif self.task == "pose" and isinstance(family, PumaIK):
                self.puma = family
            elif self.task == "pose" and isinstance(family, StanfordIK):
                self.stanford = family
            else:
                self.closed = closed_form_solver(chain, self.target)
                if self.closed is None:
                    raise ConfigError("IK mode 'analytic': this model has no closed form (use dls)")

    def solve(
        self, T: Array, V: Array, A: Array, start: Array, sequential: bool,
        after: Array | None = None,
    ) -> Tracking:  # fmt: skip
        """Solve R rows of targets T (R, 4, 4), twists V and accelerations A (R, 6).

        Args:
            T: desired poses, shape (R, 4, 4).
            V: desired twists (ω, ṗ), shape (R, 6).
            A: desired accelerations (ω̇, p̈), shape (R, 6).
            start: the previous setpoint of each row (R, n), or of the first row (1, n) when
                ``sequential``.
            sequential: each row is warm-started from the row before (a trajectory).
            after: velocity mode, independent rows: receives each row's next start (R, n).
        """
        T, V, A = (np.ascontiguousarray(x, dtype=np.float64) for x in (T, V, A))
        start = np.ascontiguousarray(start, dtype=np.float64)
        for name, x in (("poses", T), ("twists", V), ("accelerations", A), ("start", start)):
            if not np.all(np.isfinite(x)):
                raise ConfigError(f"IK targets: the {name} must be finite")
        R, n = T.shape[0], self.chain.n
        out, info = np.zeros((3, R, n)), np.zeros((R, 5))
        iterations = np.zeros(R, dtype=np.int64)
        S, M, task, settings = self.chain.S_space, self.chain.M, self.task_record, self.settings
        rows = (T, V, A, start, sequential)
        if self.puma is not None:
            kernel.puma_kernel(*rows, self.puma.geometry, S, M, settings, task, out, info)
        elif self.stanford is not None:
            kernel.stanford_kernel(*rows, self.stanford.geometry, settings, task, out, info)
        elif self.arm4dof is not None:
            kernel.arm4dof_kernel(*rows, self.arm4dof.geometry, settings, task, out, info)
        elif self.mode == "velocity":
            nxt = np.zeros((0, n)) if after is None else after
            kernel.velocity_kernel(*rows, S, M, settings, task, self.dt, out, info, nxt)
        else:
            prev = start[0]
            for r in range(R):
                prev = prev if sequential else start[r]
                q, reason, iterations[r] = self._solve_one(T[r], prev)
                lam, manip, pos, rot = kernel.rates(
                    S, M, q, T[r], V[r], A[r], settings, task, out[1, r], out[2, r]
                )
                out[0, r] = q
                info[r] = (kernel.judge(reason, pos, rot, self.settings), pos, rot, lam, manip)
                prev = q
        return Tracking.from_outputs(out, info, iterations)

    def _solve_one(self, T: Array, prev: Array) -> tuple[Array, int, int]:
        """(q, reason, iterations) of the Python-level solvers; q is prev when they fail."""
        chain, opt = self.chain, self.options
        if self.closed is not None:
            result = self.closed(T, prev)
            if not result.solutions:
                return prev, kernel.NO_SOLUTION, 0
            best = min(result.solutions, key=lambda s: float(np.sum((s.q - prev) ** 2)))
            return best.q, kernel.OK, 0
        if self.task == "position+approach":
            return self._solve_approach(T, prev)
        if self.mode == "nr":
            tol, its = opt.nr_tolerance, opt.nr_iterations
            if self.target == "position":
                r = newton_position(chain, T[:3, 3], prev, tol, its)
            else:
                r = newton_body(chain, T, prev, tol, tol, its)
            q = wrap_into_limits(r.q, chain.q_lower, chain.q_upper, chain.revolute, prev)
            if q is None:
                return prev, kernel.OUTSIDE_LIMITS, r.iterations
            if not r.success and not self._close_enough(q, T):
                return prev, kernel.NOT_CONVERGED, r.iterations
            return q, kernel.OK, r.iterations
        d = solve_dls(chain, T, prev, opt.dls, target=self.target)  # inside the limits
        if not d.success and not self._close_enough(d.q, T):
            return prev, kernel.NOT_CONVERGED, d.iterations
        return d.q, kernel.OK, d.iterations

    def _solve_approach(self, T: Array, prev: Array) -> tuple[Array, int, int]:
        """Modes nr and dls on the position + approach task: Jt†e iterated from prev."""
        chain, opt = self.chain, self.options
        if self.mode == "nr":
            tol = opt.nr_tolerance
            how = _task_kernel.Iteration(tol, tol, opt.nr_iterations, 0.0, 0.0, np.inf, False)
        else:
            d, v = opt.dls, opt.velocity
            how = _task_kernel.Iteration(
                d.position_tolerance, d.rotation_tolerance, d.max_iterations, v.threshold,
                v.max_damping, d.step_limit, True,
            )  # fmt: skip
        q = prev.copy()
        lower, upper = chain.q_lower, chain.q_upper
        ok, its, pos, rot = _task_kernel.solve(chain.S_space, chain.M, T, self.task_record, q,
                                               lower, upper, how)  # fmt: skip
        wrapped = wrap_into_limits(q, lower, upper, chain.revolute, prev)
        if wrapped is None:
            return prev, kernel.OUTSIDE_LIMITS, its
        if not ok and not (pos <= self.settings[3] and rot <= self.settings[4]):
            return prev, kernel.NOT_CONVERGED, its
        return wrapped, kernel.OK, its

    def _close_enough(self, q: Array, T: Array) -> bool:
        """Whether an unconverged iterate meets the pose within the tracking tolerance."""
        pos, rot = pose_errors(self.chain, q, T)
        return bool(pos <= self.settings[3] and rot <= self.settings[4])


class OnlineIK:
    """Online IK for N simulations: one call per control tick, each from its previous setpoint.

    Args:
        chain: the kinematic chain.
        mode: one of :data:`ikservo.ik.tracking.options.MODES`.
        nsim: number of simulations N.
        dt: the control period [s].
        options: gains, tolerances and solver settings.
    """

    def __init__(
        self, chain: Chain, mode: str, nsim: int, dt: float, options: TrackOptions | None = None
    ) -> None:
        """Build the solver; call :meth:`reset` before :meth:`solve`."""
        self.ik = TickIK(chain, mode, options or TrackOptions(), dt)
        self.nsim = nsim
        self.state = np.zeros((nsim, chain.n))

    def reset(self, q0: npt.ArrayLike) -> None:
        """Start every simulation from q0, shape (n,) or (N, n) [rad]."""
        q = np.broadcast_to(np.asarray(q0, dtype=np.float64), self.state.shape)
        if not np.all(np.isfinite(q)):
            raise ConfigError("OnlineIK.reset: q0 must be finite")
        self.state[:] = q

    def solve(self, T: Array, V: Array | None = None, A: Array | None = None) -> Tracking:
        """Solve this tick's N targets; each failed target holds its previous setpoint.

        Args:
            T: desired poses, shape (N, 4, 4).
            V: desired twists (ω, ṗ), shape (N, 6) [rad/s, m/s]; default at rest.
            A: desired accelerations, shape (N, 6); default zero.

        Returns:
            N rows of setpoints with their success flags and reasons (:meth:`Tracking.why`).
        """
        zero = np.zeros((self.nsim, 6))
        velocity = self.ik.mode == "velocity"
        after = np.empty_like(self.state) if velocity else None
        out = self.ik.solve(
            T, zero if V is None else V, zero if A is None else A, self.state, False, after
        )
        self.state[:] = after if after is not None else out.q
        return out


__all__ = ["MODES", "OnlineIK", "TickIK"]
