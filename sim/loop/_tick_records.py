"""What a call of the compiled tick reads and writes: its records, the event kinds, the codes.

:class:`Call` holds them all: MuJoCo's functions and structs (by address), the sizes, the ticks it
runs, the servo's parameters and state, the divergence status, the setpoints, the noise and the
buffers it writes. :mod:`ikservo.sim.loop._tick` runs a call's ticks on them;
:mod:`ikservo.sim.loop._tick_call` passes them as one table (its layout is derived from these
declarations); :class:`ikservo.sim.loop.closed_loop.ClosedLoop` fills and reads them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import MjFunctions
from ikservo.controllers._servo_kernel import ServoParams, ServoState
from ikservo.controllers.nominal_track import NominalTrack
from ikservo.controllers.pid import ServoTerms
from ikservo.sim.loop._tick_observer import ObserverParams, ObserverState

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.int64]

WRENCH, PAYLOAD = 0, 1  # event kinds
RUNNING, TOO_FAST, MUJOCO_WARNING = 0, 1, 2  # divergence codes


class Plant(NamedTuple):
    """Addresses of each simulation's MuJoCo structs and arrays, each (N,) int64 (0: absent).

    The nominal model's data serves the measured-state bias; ``scratch`` is a data of the
    simulation's own model that ``mj_setConst`` may overwrite after a payload change.
    """

    model: Index
    data: Index
    qpos: Index
    qvel: Index
    ctrl: Index
    xfrc: Index
    warning: Index
    body_mass: Index
    body_inertia: Index
    scratch: Index
    nominal_model: Index
    nominal_data: Index
    nominal_qpos: Index
    nominal_qvel: Index
    nominal_bias: Index
    nominal_passive: Index


class Dims(NamedTuple):
    """Sizes of the model and of the loop."""

    nq: int
    nv: int
    nu: int
    nbody: int
    substeps: int
    nominal: int  # 1: run the nominal model at the measured state (for bias or observer)
    bias: int  # 1: add the nominal model's bias at the measured state to the feedforward
    observer: int  # 1: run the disturbance observer and add its compensation


class Wiring(NamedTuple):
    """Where the chain's joints live in MuJoCo's arrays, each (n,) int64."""

    qpos_adr: Index
    dof_adr: Index
    actuator: Index


class Events(NamedTuple):
    """Disturbances by servo tick, sorted by tick.

    Attributes:
        tick: when, shape (E,).
        kind: ``WRENCH`` (value: force, torque on the body, world frame [N, N·m]) or ``PAYLOAD``
            (value[0]: the body's new mass [kg], value[1]: its inertia, a solid sphere [kg·m²]).
        body: the body, shape (E,).
        value: shape (E, 6).
    """

    tick: Index
    kind: Index
    body: Index
    value: Array


class Modes(NamedTuple):
    """Each simulation's servo options, (N,) int64 each: anti-windup code, derivative on error."""

    anti_windup: Index
    on_error: Index


class Status(NamedTuple):
    """Where each simulation stands, each (N,).

    Attributes:
        diverged: the tick at which it stopped, −1 while it runs.
        code: ``RUNNING``, ``TOO_FAST`` (detail: the speed [rad/s]) or ``MUJOCO_WARNING``
            (detail: the warning's index).
        detail: see ``code``.
        cursor: the next event to apply.
        warnings: MuJoCo's warning count seen so far.
        alive: 1 while it runs, 0 once it has diverged (uint8: its bool view is ``alive``).
    """

    diverged: Index
    code: Index
    detail: Array
    cursor: Index
    warnings: Index
    alive: npt.NDArray[np.uint8]


class Setpoints(NamedTuple):
    """Servo setpoints, each (R, n): one row per tick (planned) or per simulation (online).

    Attributes:
        q: position setpoints [rad].
        qd: setpoint rates, the D term's reference [rad/s].
        tau_ff: feedforward torques [N·m] (the measured-state bias is added in the loop).
    """

    q: Array
    qd: Array
    tau_ff: Array


class Noise(NamedTuple):
    """Sensor noise added to the measurement, each (N, R, n) [rad, rad/s] (R = 0: none)."""

    q: Array
    qd: Array


class Trace(NamedTuple):
    """The true joint state at each tick, each (N, R, n) [rad, rad/s]."""

    q: Array
    qd: Array


class Span(NamedTuple):
    """Which ticks a call runs from its first tick k0, and how it reads its setpoints.

    Attributes:
        ticks: ticks per call (k1 = min(k0 + ticks, end)).
        end: no tick at or past this one.
        last: no physics step after this tick (a planned run ends on a measurement).
        per_sim: 1: setpoint row b for simulation b, trace rows from k0 (online); 0: the tick's
            rows (planned).
        hold: online, the first-order hold's time step [s] (0: hold the setpoint as given).
        bound: the joint speed past which a simulation has diverged [rad/s].
    """

    ticks: int
    end: int
    last: int
    per_sim: int
    hold: float
    bound: float


class Measured(NamedTuple):
    """The joint state the servo sees at a tick, the noise added, (N, n) each [rad, rad/s].

    A tick's scratch, row b simulation b's: views of the loop's own memory, which numba counts no
    references of (a fresh array per call was counted at each step it was passed to, every tick).
    """

    q: Array
    qd: Array


class Call(NamedTuple):
    """Everything a kernel call reads and writes: the N simulations and the call's buffers.

    Attributes:
        fn: MuJoCo's functions.
        dims: the sizes.
        span: the ticks it runs.
        plant: each simulation's MuJoCo structs.
        wiring: the chain's joints in them.
        events: the disturbances.
        params: the servo's parameters, (N, n) each.
        state: the servo's state, (N, n) each.
        modes: the servo's options per simulation.
        status: the divergence status.
        setpoints: the setpoints (see :class:`Setpoints`).
        noise: the sensor noise, read.
        trace: the true state each tick began with, written.
        terms: the servo's torque and terms per tick, (N, R, n) each, written.
        observer_params: the disturbance observer's parameters.
        observer: its state.
        now: the state after the call, (N, 1, n) each (N = 0: not written).
        measured: the measured state of each simulation's tick, scratch.
        track: the nominal model along a planned run's ticks, for the observer (K = 0: none;
            :mod:`ikservo.controllers.nominal_track`).
    """

    fn: MjFunctions
    dims: Dims
    span: Span
    plant: Plant
    wiring: Wiring
    events: Events
    params: ServoParams
    state: ServoState
    modes: Modes
    status: Status
    setpoints: Setpoints
    noise: Noise
    trace: Trace
    terms: ServoTerms
    observer_params: ObserverParams
    observer: ObserverState
    now: Trace
    measured: Measured
    track: NominalTrack
