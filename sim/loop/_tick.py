"""The compiled tick: what one servo tick of one simulation does, step by step.

A tick of simulation b: apply the disturbance events that are due, measure (the true state into
the trace, the noisy one into the servo), run the nominal model at the measured state when asked
(for its bias, or for the disturbance observer, :mod:`ikservo.controllers.observer`, unless a
planned run gives it the model linearised along the plan), update the observer
(:mod:`ikservo.sim.loop._tick_observer`), run the servo joint by joint and write the
torques, step the physics ``substeps`` times, and check the new state (MuJoCo's warning
counters, which rise when it resets a simulation that blew up, and the joint speeds).
:func:`run_one` runs a call's ticks of one simulation; simulations are independent, so a
simulation gives the same bits alone or in a batch, on any thread
(:mod:`ikservo.sim.loop._tick_call` runs them).

What a call reads and writes (:class:`Call`), the event kinds and the divergence codes are
declared in :mod:`ikservo.sim.loop._tick_records` (and named here too);
:class:`ikservo.sim.loop.closed_loop.ClosedLoop` fills and reads them. MuJoCo's structs and arrays
are reached by address (:mod:`ikservo.controllers._mujoco_c`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers import _servo_kernel as servo
from ikservo.controllers._mujoco_c import WARNINGS, call, floats, ints
from ikservo.controllers._servo_kernel import JointInput
from ikservo.ik._jit import jit_inline
from ikservo.sim.loop._tick_observer import Nominal, observe, observe_along
from ikservo.sim.loop._tick_observer import ObserverParams as ObserverParams
from ikservo.sim.loop._tick_observer import ObserverState as ObserverState
from ikservo.sim.loop._tick_records import MUJOCO_WARNING as MUJOCO_WARNING
from ikservo.sim.loop._tick_records import PAYLOAD as PAYLOAD
from ikservo.sim.loop._tick_records import RUNNING as RUNNING
from ikservo.sim.loop._tick_records import TOO_FAST as TOO_FAST
from ikservo.sim.loop._tick_records import WRENCH as WRENCH
from ikservo.sim.loop._tick_records import Call as Call
from ikservo.sim.loop._tick_records import Dims as Dims
from ikservo.sim.loop._tick_records import Events as Events
from ikservo.sim.loop._tick_records import Index as Index
from ikservo.sim.loop._tick_records import Measured as Measured
from ikservo.sim.loop._tick_records import Modes as Modes
from ikservo.sim.loop._tick_records import Noise as Noise
from ikservo.sim.loop._tick_records import Plant as Plant
from ikservo.sim.loop._tick_records import Setpoints as Setpoints
from ikservo.sim.loop._tick_records import Span as Span
from ikservo.sim.loop._tick_records import Status as Status
from ikservo.sim.loop._tick_records import Trace as Trace
from ikservo.sim.loop._tick_records import Wiring as Wiring

Array = npt.NDArray[np.float64]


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
def nominal_state(c: Call, sim: Sim, x: Measured) -> None:
    """The measured state into the nominal model's data (its other joints keep theirs)."""
    w = c.wiring
    for j in range(w.qpos_adr.shape[0]):
        sim.nominal_qpos[w.qpos_adr[j]], sim.nominal_qvel[w.dof_adr[j]] = x.q[j], x.qd[j]


@jit_inline
def nominal_at(c: Call, sim: Sim, b: int, x: Measured) -> None:
    """The nominal model at the measured state: its inertia, bias and passive forces."""
    p = c.plant
    nominal_state(c, sim, x)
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
    tracked = sim.observed and c.track.drift.shape[0] > 0  # a planned run's nominal track
    for k in range(k0, min(k0 + span.ticks, span.end)):
        if st.diverged[b] >= 0:
            break
        row = k - offset
        if st.cursor[b] < c.events.tick.shape[0] and c.events.tick[st.cursor[b]] <= k:
            apply_events(c, b, k)
        measure(c, sim, b, row, x)
        if c.dims.nominal > 0:
            if tracked and not sim.add_bias:  # the observer's model comes from the track
                nominal_state(c, sim, x)
            else:
                nominal_at(c, sim, b, x)
        if tracked:
            observe_along(
                c.observer, c.observer_params, b, c.track, k, sim.nominal_qpos,
                sim.nominal_qvel, x.q, x.qd,
            )  # fmt: skip
        elif sim.observed:
            nominal = Nominal(
                c.fn.mul_m, c.plant.nominal_model[b], c.plant.nominal_data[b],
                sim.nominal_qpos, sim.nominal_qvel, sim.bias, sim.passive,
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
