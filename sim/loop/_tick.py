"""The compiled tick: what one servo tick of one simulation does, step by step.

A tick of simulation b: apply the disturbance events that are due, measure (the true state into
the trace, the noisy one into the servo), run the nominal model at the measured state when asked
(for its bias, or for the disturbance observer, :mod:`ikservo.controllers.observer`), update the
observer (:mod:`ikservo.sim.loop._tick_observer`), run the servo joint by joint and write the
torques, step the physics ``substeps`` times, and check the new state (MuJoCo's warning
counters, which rise when it resets a simulation that blew up, and the joint speeds).
:func:`run_one` runs a call's ticks of one simulation; simulations are independent, so a
simulation gives the same bits alone or in a batch, on any thread
(:mod:`ikservo.sim.loop._tick_call` runs them).

The records below are what a call reads and writes (:class:`Call`); the event kinds and the
divergence codes are the kernel's. :class:`ikservo.sim.loop.closed_loop.ClosedLoop` fills and reads
them. MuJoCo's structs and arrays are reached by address (:mod:`ikservo.controllers._mujoco_c`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers import _servo_kernel as servo
from ikservo.controllers._mujoco_c import WARNINGS, MjFunctions, call, floats, ints
from ikservo.controllers._servo_kernel import JointInput, ServoParams, ServoState
from ikservo.controllers.pid import ServoTerms
from ikservo.ik._jit import jit_inline
from ikservo.sim.loop._tick_observer import Nominal, observe
from ikservo.sim.loop._tick_observer import ObserverParams as ObserverParams  # a Call's records
from ikservo.sim.loop._tick_observer import ObserverState as ObserverState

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


class Sim(NamedTuple):
    """Simulation b as a tick uses it: its MuJoCo structs (addresses), array views, servo modes.

    Read once per call: the modes, held in registers, let the compiler drop the servo's branches
    that do not apply.
    """

    model: int
    data: int
    qpos: Array
    qvel: Array
    ctrl: Array
    warning: int
    nominal_qpos: Array  # (0,) without the nominal model, as the next three
    nominal_qvel: Array
    bias: Array
    passive: Array
    anti_windup: int
    on_error: bool
    add_bias: bool  # the nominal model's bias at the measured state into the feedforward
    observed: bool  # the disturbance observer runs


@jit_inline
def sim_of(c: Call, b: int) -> Sim:
    """Simulation b's structs, array views and servo modes."""
    p, d = c.plant, c.dims
    nq, nv = (d.nq, d.nv) if d.nominal > 0 else (0, 0)
    return Sim(
        p.model[b], p.data[b], floats(p.qpos[b], d.nq), floats(p.qvel[b], d.nv),
        floats(p.ctrl[b], d.nu), p.warning[b], floats(p.nominal_qpos[b], nq),
        floats(p.nominal_qvel[b], nv), floats(p.nominal_bias[b], nv),
        floats(p.nominal_passive[b], nv), c.modes.anti_windup[b], c.modes.on_error[b] > 0,
        d.bias > 0, d.observer > 0,
    )  # fmt: skip


@jit_inline
def apply_events(c: Call, b: int, k: int) -> None:
    """Apply simulation b's events due at or before tick k."""
    ev, p, st, nbody = c.events, c.plant, c.status, c.dims.nbody
    while st.cursor[b] < ev.tick.shape[0] and ev.tick[st.cursor[b]] <= k:
        e = st.cursor[b]
        body = ev.body[e]
        if ev.kind[e] == WRENCH:
            xfrc = floats(p.xfrc[b], 6 * nbody)
            for i in range(6):
                xfrc[6 * body + i] = ev.value[e, i]
        else:
            mass, inertia = floats(p.body_mass[b], nbody), floats(p.body_inertia[b], 3 * nbody)
            mass[body] = ev.value[e, 0]
            for i in range(3):
                inertia[3 * body + i] = ev.value[e, 1]
            call(c.fn.set_const, p.model[b], p.scratch[b])
        st.cursor[b] = e + 1


@jit_inline
def measure(c: Call, sim: Sim, b: int, row: int, x: Measured) -> None:
    """The true joint state into the trace's row, and with the noise into ``x``."""
    w, noise, trace = c.wiring, c.noise, c.trace
    noisy = noise.q.shape[1] > 0
    for j in range(w.qpos_adr.shape[0]):
        q, qd = sim.qpos[w.qpos_adr[j]], sim.qvel[w.dof_adr[j]]
        trace.q[b, row, j], trace.qd[b, row, j] = q, qd
        if noisy:
            q += noise.q[b, row, j]
            qd += noise.qd[b, row, j]
        x.q[j], x.qd[j] = q, qd


@jit_inline
def nominal_at(c: Call, sim: Sim, b: int, x: Measured) -> None:
    """The nominal model at the measured state: its inertia, bias and passive forces."""
    w, p = c.wiring, c.plant
    for j in range(w.qpos_adr.shape[0]):
        sim.nominal_qpos[w.qpos_adr[j]], sim.nominal_qvel[w.dof_adr[j]] = x.q[j], x.qd[j]
    model, data = p.nominal_model[b], p.nominal_data[b]
    call(c.fn.kinematics, model, data)  # mj_fwdPosition's parts the bias and M(q) need
    call(c.fn.com_pos, model, data)
    call(c.fn.make_m, model, data)
    call(c.fn.fwd_velocity, model, data)


@jit_inline
def run_servo(c: Call, sim: Sim, b: int, k: int, k0: int, row: int, x: Measured) -> None:
    """The servo per joint: its torques into MuJoCo's controls and its terms into the row."""
    w, sp, out, span = c.wiring, c.setpoints, c.terms, c.span
    s = b if span.per_sim > 0 else k
    hold = span.hold * (k - k0)  # online: the first-order hold's time [s]
    for j in range(w.qpos_adr.shape[0]):
        v = w.dof_adr[j]
        ff = sp.tau_ff[s, j] + sim.bias[v] if sim.add_bias else sp.tau_ff[s, j]
        total = ff  # the law's feedforward: with the observer's compensation τ̂ = −r_k, bounded
        if sim.observed:
            bound = c.observer_params.limit[b, j]
            total = ff + min(max(-c.observer.residual[b, v], -bound), bound)
        q_des = sp.q[s, j] + sp.qd[s, j] * hold if hold > 0.0 else sp.q[s, j]
        given = JointInput(q_des, x.q[j], x.qd[j], sp.qd[s, j], total)
        t = servo.law(c.params, c.state, b, j, given, sim.anti_windup, sim.on_error)
        sim.ctrl[w.actuator[j]] = t.tau
        out.tau[b, row, j], out.p[b, row, j], out.i[b, row, j] = t.tau, t.p, t.i
        out.d[b, row, j], out.ff[b, row, j], out.saturated[b, row, j] = t.d, ff, t.saturated
        if sim.observed:  # (without, the observer term stays the zeros it was made with)
            c.observer.torque[b, v] = t.tau
            out.observer[b, row, j] = total - ff


@jit_inline
def step_physics(c: Call, sim: Sim) -> None:
    """MuJoCo's ``substeps`` steps of the tick."""
    for _ in range(c.dims.substeps):
        call(c.fn.step, sim.model, sim.data)


@jit_inline
def check(c: Call, sim: Sim, b: int, k: int) -> None:
    """Mark simulation b diverged at tick k + 1 if MuJoCo warned or a joint is too fast."""
    st = c.status
    counters = ints(sim.warning, 2 * WARNINGS - 1)  # mjData.warning[i].number, every 2 ints
    count, first = 0, -1
    for i in range(WARNINGS):
        count += counters[2 * i]
        if first < 0 and counters[2 * i] > 0:
            first = i
    if count > st.warnings[b]:
        st.diverged[b], st.code[b], st.detail[b] = k + 1, MUJOCO_WARNING, first
        st.warnings[b] = count
        return
    for v in range(c.dims.nv):
        speed = abs(sim.qvel[v])
        if not speed <= c.span.bound:  # NaN too
            st.diverged[b], st.code[b], st.detail[b] = k + 1, TOO_FAST, speed
            return


@jit_inline
def run_one(c: Call, b: int, k0: int) -> None:
    """Run the call's ticks of simulation b from tick k0; ``c.now`` gets the state after them."""
    span, st, w = c.span, c.status, c.wiring
    sim = sim_of(c, b)
    n = w.qpos_adr.shape[0]
    x = Measured(c.measured.q[b], c.measured.qd[b])
    offset = k0 if span.per_sim > 0 else 0  # trace, terms and noise rows are k − offset
    for k in range(k0, min(k0 + span.ticks, span.end)):
        if st.diverged[b] >= 0:
            break
        row = k - offset
        if st.cursor[b] < c.events.tick.shape[0] and c.events.tick[st.cursor[b]] <= k:
            apply_events(c, b, k)
        measure(c, sim, b, row, x)
        if c.dims.nominal > 0:
            nominal_at(c, sim, b, x)
        if sim.observed:
            nominal = Nominal(
                c.fn.mul_m, c.plant.nominal_model[b], c.plant.nominal_data[b],
                sim.nominal_qvel, sim.bias, sim.passive,
            )  # fmt: skip
            observe(c.observer, c.observer_params, b, nominal)
        run_servo(c, sim, b, k, k0, row, x)
        if k >= span.last:
            continue
        step_physics(c, sim)
        check(c, sim, b, k)
    st.alive[b] = 1 if st.diverged[b] < 0 else 0
    if c.now.q.shape[0] > 0:
        for j in range(n):
            c.now.q[b, 0, j], c.now.qd[b, 0, j] = sim.qpos[w.qpos_adr[j]], sim.qvel[w.dof_adr[j]]
