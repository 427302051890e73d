"""What IK along a trajectory is asked to do, and what it returns: modes, options, setpoints.

The declarations :mod:`.trajectory` (a planned run) and :mod:`.online` (N targets per control
tick) share: the IK modes (:data:`MODES`), the failure reasons of a tick (:data:`REASONS`), the
options (:class:`TrackOptions`, with the task each arm tracks: :func:`default_task`) and the
setpoints with their rates and errors (:class:`Tracking`). Both solvers import them from here,
so neither imports the other's module for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.numerical.dls import DLSOptions
from ikservo.ik.result import TASKS as TASKS
from ikservo.ik.result import TaskKind as TaskKind
from ikservo.ik.tracking import _tick_ik as kernel
from ikservo.ik.tracking._task_kernel import Task
from ikservo.ik.velocity import VelocityIKOptions
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
MODES = ("analytic", "nr", "dls", "velocity")
REASONS = {
    kernel.OK: "",
    kernel.NO_SOLUTION: "no IK solution inside the joint limits",
    kernel.NOT_CONVERGED: "the iterative IK did not converge",
    kernel.OUTSIDE_LIMITS: "the IK solution has no representative inside the joint limits",
    kernel.TOO_FAR: "the setpoint misses the pose by more than the IK tolerance",
}


@dataclass(frozen=True)
class TrackOptions:
    """How IK follows a trajectory, validated on construction.

    Attributes:
        gain: the velocity mode's closed-loop gain K on the pose error [1/s].
        position_tolerance: a setpoint whose tool point misses the target by more is a failure [m].
        rotation_tolerance: likewise for the orientation [rad] (for the position + approach task,
            the approach angle; not checked for the position task).
        position_only: track the tool point only (the older switch: True is ``task="position"``,
            False ``task="pose"``); None leaves the task to ``task``.
        velocity: the damped pseudoinverse's settings (its gain is ``gain`` above).
        dls: the damped-least-squares solver's settings (mode ``dls``).
        nr_tolerance: Newton-Raphson's ε_ω [rad] and ε_v [m] (mode ``nr``).
        nr_iterations: Newton-Raphson's iteration limit per tick.
        task: one of :data:`TASKS` (module docstring); None: the arm's default
            (:func:`default_task`), or what ``position_only`` says.
        approach: the approach angle held by the ``position+approach`` task [rad]; None: each
            target pose's own.
    """

    gain: float = 20.0
    position_tolerance: float = 1e-3
    rotation_tolerance: float = 1e-2
    position_only: bool | None = None
    velocity: VelocityIKOptions = field(default_factory=VelocityIKOptions)
    dls: DLSOptions = field(default_factory=lambda: DLSOptions(max_restarts=5))
    nr_tolerance: float = 1e-10
    nr_iterations: int = 50
    task: str | None = None
    approach: float | None = None

    def __post_init__(self) -> None:
        """Reject negative or non-finite settings, an unknown task, or two that disagree."""
        for name in ("gain", "position_tolerance", "rotation_tolerance", "nr_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"TrackOptions.{name} must be a finite number >= 0, got {value}")
        if self.nr_iterations < 1:
            raise ConfigError(f"TrackOptions.nr_iterations must be >= 1, got {self.nr_iterations}")
        if self.task is not None and self.task not in TASKS:
            raise ConfigError(f"TrackOptions.task {self.task!r}: allowed {', '.join(TASKS)}")
        both = self.task is not None and self.position_only is not None
        if both and self.position_only != (self.task == "position"):
            raise ConfigError(
                f"TrackOptions: position_only={self.position_only} contradicts "
                f"task={self.task!r}; give one of them"
            )
        if self.approach is not None and not math.isfinite(self.approach):
            raise ConfigError(
                f"TrackOptions.approach must be a finite angle [rad], got {self.approach}"
            )

    def task_of(self, chain: Chain) -> TaskKind:
        """The task this chain tracks: ``task``, else ``position_only``, else the arm's default.

        Raises:
            ConfigError: ``position+approach`` for an arm that is not a 4-DOF yaw + pitch arm, or
                ``approach`` given for another task.
        """
        if self.task is not None:
            task = next(t for t in TASKS if t == self.task)
        elif self.position_only is not None:
            task = "position" if self.position_only else "pose"
        else:
            task = default_task(chain)
        if task == "position+approach":
            Arm4DofIK.from_chain(chain)  # raises, saying what the family needs
        elif self.approach is not None:
            raise ConfigError(f"approach: only for the position+approach task (this one: {task})")
        return task

    def only_position(self, chain: Chain) -> bool:
        """Whether the task is the tool point alone for this chain."""
        return self.task_of(chain) == "position"

    def settings(self, chain: Chain, closed_loop: bool) -> Array:
        """The kernels' settings (see :mod:`._tick_ik`), for the open or the closed loop."""
        v, task = self.velocity, self.task_of(chain)
        return np.array(
            [
                self.gain if closed_loop else 0.0,
                v.threshold,
                v.max_damping,
                self.position_tolerance,
                np.inf if task == "position" else self.rotation_tolerance,
                0.0 if task == "pose" else 3.0,
            ]
        )

    def task_record(self, chain: Chain) -> Task:
        """The kernels' task record (:class:`ikservo.ik.tracking._task_kernel.Task`)."""
        if self.task_of(chain) != "position+approach":
            zero = np.zeros(3)
            return Task(False, zero, zero, zero, np.nan)
        g = Arm4DofIK.from_chain(chain).geometry
        phi = np.nan if self.approach is None else float(self.approach)
        return Task(True, g.w1.copy(), g.c1.copy(), g.x0.copy(), phi)


def default_task(chain: Chain) -> TaskKind:
    """The task an arm tracks unless told.

    The pose with six joints or more; position and approach angle for a 4-DOF yaw + pitch arm
    (:mod:`ikservo.ik.closed_form.arm4dof`); else the tool point.
    """
    if chain.n >= 6:
        return "pose"
    try:
        Arm4DofIK.from_chain(chain)
    except ConfigError:
        return "position"
    return "position+approach"


@dataclass(frozen=True)
class Tracking:
    """Setpoints for K ticks (or N targets).

    Attributes:
        q: joint setpoints, shape (K, n) [rad].
        qd: setpoint rates, shape (K, n) [rad/s].
        qdd: setpoint accelerations, shape (K, n) [rad/s²].
        success: the setpoint meets the pose within the tolerance, shape (K,).
        reason: why a tick failed, a code of :data:`REASONS` (0: it did not), shape (K,).
        iterations: solver iterations (0 for closed forms and the velocity mode), shape (K,).
        position_error: ‖p(q_k) − p_k‖ [m], shape (K,).
        rotation_error: rotation error angle [rad] (the approach angle's error |φ_d − φ| for the
            position + approach task), shape (K,).
        damping: λ of the damped pseudoinverse, shape (K,).
        manipulability: √det(J Jᵀ), shape (K,).
    """

    q: Array
    qd: Array
    qdd: Array
    success: npt.NDArray[np.bool_]
    reason: npt.NDArray[np.int64]
    iterations: npt.NDArray[np.int64]
    position_error: Array
    rotation_error: Array
    damping: Array
    manipulability: Array

    def why(self, k: int) -> str:
        """Tick k's failure in words ("" when it succeeded)."""
        return REASONS[int(self.reason[k])]

    @classmethod
    def from_outputs(cls, out: Array, info: Array, iterations: npt.NDArray[np.int64]) -> Tracking:
        """Wrap the kernels' outputs: out (3, K, n) = (q, q̇, q̈), info (K, 6)."""
        return cls(
            out[0], out[1], out[2], info[:, kernel.I_REASON] == kernel.OK,
            info[:, kernel.I_REASON].astype(np.int64), iterations, info[:, kernel.I_POSITION],
            info[:, kernel.I_ROTATION], info[:, kernel.I_DAMPING], info[:, kernel.I_MANIP],
        )  # fmt: skip


def check_mode(mode: str) -> None:
    """Raise ConfigError for an unknown IK mode."""
    if mode not in MODES:
        raise ConfigError(f"IK mode {mode!r}: allowed {', '.join(MODES)}")
