"""The compiled closed loop: servo ticks of N simulations, each simulation in its own thread.

One tick of simulation b: apply the disturbance events that are due, measure (the true state into
the trace, the noisy one into the servo), compute the bias on the nominal model at the measured
state when asked, run the servo joint by joint, write the torques, and step the physics
``substeps`` times; then check the new state (MuJoCo's warning counters, which rise when it resets
a simulation that blew up, and the joint speeds). Simulations are independent, so each runs its
ticks in its own thread with no synchronisation (the kernels release the GIL; numba's ``prange``
cannot take the MuJoCo function pointers), and a simulation gives the same bits alone or in a
batch.

This is the one file that knows how the loop is packed for numba: the records below, the event
kinds and the divergence codes. :class:`ikservo.sim.loop.closed_loop.ClosedLoop` fills and reads
them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers import _servo_kernel as servo
from ikservo.controllers._mujoco_c import WARNINGS, MjFunctions, call, floats, ints
from ikservo.controllers._servo_kernel import ServoParams, ServoState
from ikservo.controllers.pid import ServoTerms
from ikservo.ik._jit import jit, jit_inline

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


class Dims(NamedTuple):
    """Sizes of the model and of the loop."""

    nq: int
    nv: int
    nu: int
    nbody: int
    substeps: int
    nominal: int  # 1: add the bias at the measured state, from the nominal model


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


class Noise(NamedTuple):
    """Sensor noise added to the measurement, each (N, R, n) [rad, rad/s] (R = 0: none)."""

    q: Array
    qd: Array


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


class Trace(NamedTuple):
    """The true joint state at each tick, each (N, R, n) [rad, rad/s]."""

    q: Array
    qd: Array


class Loop(NamedTuple):
    """Everything about the N simulations that a call of the kernel reads (not the setpoints)."""

    fn: MjFunctions
    plant: Plant
    dims: Dims
    wiring: Wiring
    events: Events
    params: ServoParams
    state: ServoState
    status: Status
    modes: Index  # (N, 2): each simulation's anti-windup code and derivative on error (0/1)
    bound: float  # joint speed past which a simulation has diverged [rad/s]


@jit
def _warning_count(addr: int) -> int:
    counters = ints(addr, 2 * WARNINGS - 1)
    total = 0
    for i in range(WARNINGS):
        total += counters[2 * i]
    return total


@jit
def _first_warning(addr: int) -> int:
    """The index of the first warning that has been raised (−1: none), in MuJoCo's order."""
    counters = ints(addr, 2 * WARNINGS - 1)
    for i in range(WARNINGS):
        if counters[2 * i] > 0:
            return i
    return -1


@jit
def _apply_events(loop: Loop, b: int, k: int) -> None:
    """Apply simulation b's events due at or before tick k."""
    ev, p, st = loop.events, loop.plant, loop.status
    while st.cursor[b] < ev.tick.shape[0] and ev.tick[st.cursor[b]] <= k:
        e = st.cursor[b]
        body = ev.body[e]
        if ev.kind[e] == WRENCH:
            xfrc = floats(p.xfrc[b], 6 * loop.dims.nbody)
            for c in range(6):
                xfrc[6 * body + c] = ev.value[e, c]
        else:
            mass = floats(p.body_mass[b], loop.dims.nbody)
            inertia = floats(p.body_inertia[b], 3 * loop.dims.nbody)
            mass[body] = ev.value[e, 0]
            for c in range(3):
                inertia[3 * body + c] = ev.value[e, 1]
            call(loop.fn.set_const, p.model[b], p.scratch[b])
        st.cursor[b] = e + 1


class Span(NamedTuple):
    """Which ticks a kernel call runs, and how it reads its setpoints.

    Attributes:
        k0: the first tick.
        k1: one past the last tick.
        last: no physics step after this tick (a planned run ends on a measurement).
        per_sim: setpoint row b for simulation b (online); else the tick's row (planned).
        hold: online, the first-order hold's time step [s] (0: hold the setpoint as given).
        offset: trace, terms and noise rows are tick − offset.
    """

    k0: int
    k1: int
    last: int
    per_sim: bool
    hold: float
    offset: int


@jit_inline
def run_one(
    loop: Loop, b: int, span: Span, sp: Setpoints, noise: Noise, trace: Trace,
    terms: ServoTerms, now: Trace,
) -> None:  # fmt: skip
    """Run the span's ticks of simulation b; ``now`` (N, 1, n) gets the state after them.

    Each tick: the events due, the measurement (true state into the trace, noisy into the servo),
    the bias at the measured state on the nominal model when asked, the servo per joint, the
    torques, and the physics substeps with the divergence checks. Every array is taken out of
    the records once, before the loop: taking one out of a record inside it costs numba a
    reference count each time, which cost more than the servo.
    """
    pl, d, w, st, fn = loop.plant, loop.dims, loop.wiring, loop.status, loop.fn
    qpos_adr, dof_adr, actuator = w.qpos_adr, w.dof_adr, w.actuator
    kp, ki_dt, kd, tau_max, i_max, dt_tt, slew_dt, alpha, inv_dt = loop.params
    integral, d_filtered, setpoint = loop.state
    tq, tqd = trace
    tau_o, p_o, i_o, d_o, ff_o, sat_o = terms
    noise_q, noise_qd = noise
    sp_q, sp_qd, sp_ff = sp
    model, data, warning = pl.model[b], pl.data[b], pl.warning[b]
    qpos, qvel, ctrl = floats(pl.qpos[b], d.nq), floats(pl.qvel[b], d.nv), floats(pl.ctrl[b], d.nu)
    nominal = d.nominal > 0
    nominal_model, nominal_data = pl.nominal_model[b], pl.nominal_data[b]
    nominal_qpos = floats(pl.nominal_qpos[b], d.nq if nominal else 0)
    nominal_qvel = floats(pl.nominal_qvel[b], d.nv if nominal else 0)
    bias = floats(pl.nominal_bias[b], d.nv if nominal else 0)
    aw, on_error = loop.modes[b, 0], loop.modes[b, 1] > 0
    n, noisy, events = qpos_adr.shape[0], noise_q.shape[1] > 0, loop.events.tick
    xq, xqd = np.empty(n), np.empty(n)
    for k in range(span.k0, span.k1):
        if st.diverged[b] >= 0:
            break
        row = k - span.offset
        if st.cursor[b] < events.shape[0] and events[st.cursor[b]] <= k:
            _apply_events(loop, b, k)
        for j in range(n):  # measure
            q, qd = qpos[qpos_adr[j]], qvel[dof_adr[j]]
            tq[b, row, j], tqd[b, row, j] = q, qd
            if noisy:
                q += noise_q[b, row, j]
                qd += noise_qd[b, row, j]
            xq[j], xqd[j] = q, qd
        if nominal:  # the bias at the measured state, on the controller's model
            for j in range(n):
                nominal_qpos[qpos_adr[j]], nominal_qvel[dof_adr[j]] = xq[j], xqd[j]
            call(fn.fwd_position, nominal_model, nominal_data)
            call(fn.fwd_velocity, nominal_model, nominal_data)
        s = b if span.per_sim else k
        hold = span.hold * (k - span.k0)  # online: the first-order hold's time [s]
        for j in range(n):  # the servo
            ff = sp_ff[s, j] + bias[dof_adr[j]] if nominal else sp_ff[s, j]
            q_des = sp_q[s, j] + sp_qd[s, j] * hold if hold > 0.0 else sp_q[s, j]
            out = servo.law(
                kp[b, j], ki_dt[b, j], kd[b, j], tau_max[b, j], i_max[b, j], dt_tt[b, j],
                slew_dt[b, j], alpha[b, j], inv_dt[b, j], integral[b, j], d_filtered[b, j],
                setpoint[b, j], q_des, xq[j], xqd[j], sp_qd[s, j], ff, aw, on_error,
            )  # fmt: skip
            integral[b, j], d_filtered[b, j], setpoint[b, j] = out[6], out[3], out[7]
            ctrl[actuator[j]] = out[0]
            tau_o[b, row, j], p_o[b, row, j], i_o[b, row, j] = out[0], out[1], out[2]
            d_o[b, row, j], ff_o[b, row, j], sat_o[b, row, j] = out[3], out[4], out[5]
        if k >= span.last:
            continue
        for _ in range(d.substeps):  # the physics, then its checks
            call(fn.step, model, data)
        count = _warning_count(warning)
        if count > st.warnings[b]:
            st.diverged[b], st.code[b] = k + 1, MUJOCO_WARNING
            st.detail[b], st.warnings[b] = _first_warning(warning), count
            continue
        for v in range(d.nv):
            speed = abs(qvel[v])
            if not speed <= loop.bound:  # NaN too
                st.diverged[b], st.code[b], st.detail[b] = k + 1, TOO_FAST, speed
                break
    st.alive[b] = 1 if st.diverged[b] < 0 else 0
    if now.q.shape[0] > 0:
        for j in range(n):
            now.q[b, 0, j], now.qd[b, 0, j] = qpos[qpos_adr[j]], qvel[dof_adr[j]]


@jit_inline
def run_block(
    loop: Loop, b0: int, b1: int, span: Span, sp: Setpoints, noise: Noise, trace: Trace,
    terms: ServoTerms, now: Trace,
) -> None:  # fmt: skip
    """:func:`run_one` for simulations b0..b1−1 (threads run disjoint blocks: no GIL held)."""
    for b in range(b0, b1):
        run_one(loop, b, span, sp, noise, trace, terms, now)
