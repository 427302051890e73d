"""What a :class:`ikservo.sim.loop.closed_loop.ClosedLoop` is made of, and what it returns.

:class:`LoopSpec` is everything but the state (models, servo, disturbances, bounds);
:class:`LoopState` is what a step returns and :class:`PlannedRun` what the fast path returns;
:class:`PreparedStep` is what a step of some number of ticks calls; :func:`copy_setpoints`
takes a step's setpoints into the loop's own.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.controllers.gains import PIDGains
from ikservo.controllers.observer import ObserverConfig
from ikservo.controllers.pid import ServoConfig, ServoTerms
from ikservo.ik.chain import Chain
from ikservo.models.errors import ConfigError
from ikservo.sim.loop import _tick as tick
from ikservo.sim.loop._tick import Events, Noise, Setpoints, Trace
from ikservo.sim.loop._tick_call import Table

Array = npt.NDArray[np.float64]
NO_EVENTS = Events(
    np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 6))
)


@dataclass(frozen=True, eq=False)
class LoopSpec:
    """What the loop is made of: everything but its state.

    Attributes:
        plant: the simulated model (it may carry what the controller does not know).
        nominal: the controller's model, for the bias at the measured state and the disturbance
            observer; None: neither.
        chain: the arm's chain.
        actuators: the actuator of each chain joint, shape (n,).
        gains: the default gains (``reset`` may give others per simulation).
        servo: the servo's period, limits and options.
        substeps: physics steps per servo tick.
        max_joint_speed: a simulation past this speed has diverged [rad/s].
        events: disturbances by servo tick (wrench on/off, payload mass).
        noise: (position std [rad], velocity std [rad/s]) of each sensor-noise source.
        own_models: give each simulation its own model copy even without payload events (for a
            payload that differs per simulation: ``reset(..., payload_kg=...)``).
        observer: the servo's disturbance observer (it needs ``nominal``).
        measured_bias: with ``nominal``, add its bias at the measured state to the feedforward.
    """

    plant: mujoco.MjModel
    nominal: mujoco.MjModel | None
    chain: Chain
    actuators: npt.NDArray[np.int64]
    gains: PIDGains
    servo: ServoConfig
    substeps: int
    max_joint_speed: float
    events: Events = NO_EVENTS
    noise: tuple[tuple[float, float], ...] = field(default=())
    own_models: bool = False
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    measured_bias: bool = True

    def __post_init__(self) -> None:
        """An observer needs the controller's model."""
        if self.observer.on and self.nominal is None:
            raise ConfigError("a disturbance observer needs the controller's nominal model")

    @property
    def changes_model(self) -> bool:
        """Whether each simulation gets its own model copy (payload events, or own_models)."""
        return self.own_models or bool(np.any(self.events.kind == tick.PAYLOAD))


class LoopState(NamedTuple):
    """The N simulations after a :meth:`ClosedLoop.step` of m ticks.

    Attributes:
        q: joint positions after the step, shape (N, n) [rad].
        qd: joint velocities after the step, shape (N, n) [rad/s].
        servo: the torque and its terms at each tick of the step, each (N, m, n) (the last
            tick: ``servo.tau[:, -1]``).
        measured: the true joint state each tick began with, (N, m, n) each [rad, rad/s].
        alive: False for a simulation that has diverged, shape (N,).
        tick: servo ticks run since the reset.
    """

    q: Array
    qd: Array
    servo: ServoTerms
    measured: Trace
    alive: npt.NDArray[np.bool_]
    tick: int


class PreparedStep(NamedTuple):
    """What :meth:`ClosedLoop.step` passes for one number of ticks, looked up once.

    Attributes:
        table: the kernel's table (its arrays kept alive with it).
        noise: the buffers of the step's sensor noise (None: no noise).
        state: the :class:`LoopState`'s fields but the tick (this step's buffers).
    """

    table: Table
    noise: Noise | None
    state: tuple[Any, ...]


class PlannedRun(NamedTuple):
    """What :meth:`ClosedLoop.run` measured: the trace and the servo terms, each (N, K, n)."""

    trace: Trace
    servo: ServoTerms


def copy_setpoints(into: Setpoints, given: Setpoints) -> None:
    """Copy a step's setpoints into the loop's own (each (N, n); given: (N, n) or (n,) each).

    ``np.copyto`` refuses what cannot be cast to real numbers safely. (The compiled step copies
    C-ordered float64 arrays (N, n) itself: see :func:`ikservo.sim.loop._tick_call.step`.)

    Raises:
        ConfigError: not three arrays, or one of another shape or not real.
    """
    try:
        for mine, theirs in zip(into, given, strict=True):
            np.copyto(mine, theirs)
    except (ValueError, TypeError):
        nsim, n = into.q.shape
        raise ConfigError(
            f"step: setpoints are (q, qd, tau_ff), each ({nsim}, {n}) or ({n},) real; "
            f"got {_shapes(given)}"
        ) from None


def _shapes(given: object) -> str:
    """What a refused step was given, in a few words."""
    try:
        return f"shapes {[np.shape(x) for x in given]}"  # type: ignore[attr-defined]
    except Exception:  # not a sequence of array-likes
        return f"a value of type {type(given).__name__}"
