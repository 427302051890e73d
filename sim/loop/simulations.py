"""The closed loop's simulations seen from the compiled tick: addresses, buffers, noise.

Helpers of :class:`ikservo.sim.loop.closed_loop.ClosedLoop` that know MuJoCo's structs and the
kernel's records (:mod:`ikservo.sim.loop._tick`): the address table of N simulations, the per-step
output buffers, per-simulation payload masses, anti-windup modes and observer gains, and sensor
noise draws.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import address, warning_address
from ikservo.controllers.observer import observer_gain, observer_limit, velocity_crossover
from ikservo.controllers.pid import ANTI_WINDUP_CODES, AntiWindup, ServoTerms
from ikservo.models.errors import ConfigError
from ikservo.models.loader import payload_inertia
from ikservo.sim.loop import _tick as tick
from ikservo.sim.loop._tick import Noise, Trace
from ikservo.sim.loop.records import LoopSpec

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.int64]
NEVER = 2**62  # a tick that never comes: online ticks always step the physics


def plant_of(
    models: Sequence[mujoco.MjModel], datas: Sequence[mujoco.MjData],
    scratch: Sequence[mujoco.MjData], nominal: mujoco.MjModel | None,
    nominal_datas: Sequence[mujoco.MjData],
) -> tick.Plant:  # fmt: skip
    """The kernel's address table of N simulations (the objects must outlive its use)."""

    def column(values: Sequence[int]) -> Index:
        return np.array(values, dtype=np.int64)

    none = [0] * len(datas)
    nom = nominal_datas
    return tick.Plant(
        model=column([m._address for m in models]),
        data=column([x._address for x in datas]),
        qpos=column([address(x.qpos) for x in datas]),
        qvel=column([address(x.qvel) for x in datas]),
        ctrl=column([address(x.ctrl) for x in datas]),
        xfrc=column([address(x.xfrc_applied) for x in datas]),
        warning=column([warning_address(x) for x in datas]),
        body_mass=column([address(m.body_mass) for m in models]),
        body_inertia=column([address(m.body_inertia) for m in models]),
        scratch=column([x._address for x in scratch]),
        nominal_model=column([nominal._address] * len(datas) if nominal else none),
        nominal_data=column([x._address for x in nom] if nom else none),
        nominal_qpos=column([address(x.qpos) for x in nom] if nom else none),
        nominal_qvel=column([address(x.qvel) for x in nom] if nom else none),
        nominal_bias=column([address(x.qfrc_bias) for x in nom] if nom else none),
        nominal_passive=column([address(x.qfrc_passive) for x in nom] if nom else none),
    )


class Buffers(NamedTuple):
    """What a step of ``ticks`` ticks writes, reused from step to step.

    Attributes:
        trace: the true state each tick began with, (N, ticks, n) each.
        terms: the servo's torque and terms per tick, (N, ticks, n) each.
        now: the state after the step, (N, 1, n) each.
        noise: the step's sensor noise, (N, ticks, n) each (ticks 0 without noise).
        q: the state after the step, views of ``now``, (N, n).
        qd: likewise the velocities.
        out: (trace, terms, now): what the kernel writes.
    """

    trace: Trace
    terms: ServoTerms
    now: Trace
    noise: Noise
    q: Array
    qd: Array
    out: tuple[Trace, ServoTerms, Trace]


def outputs(nsim: int, rows: int, n: int) -> tuple[Trace, ServoTerms]:
    """A trace and servo terms of ``rows`` ticks for every simulation, (N, rows, n) each."""
    q, qd, tau, p, i, d, ff, sat = (np.empty((nsim, rows, n)) for _ in range(8))
    observer = np.zeros((nsim, rows, n))  # written only by a tick with an observer
    return Trace(q, qd), ServoTerms(tau, p, i, d, ff, sat, observer)


def buffers(nsim: int, ticks: int, n: int, noisy: bool) -> Buffers:
    """Fresh :class:`Buffers` for steps of ``ticks`` ticks."""
    trace, terms = outputs(nsim, ticks, n)
    now = Trace(np.empty((nsim, 1, n)), np.empty((nsim, 1, n)))
    rows = ticks if noisy else 0
    noise = Noise(np.zeros((nsim, rows, n)), np.zeros((nsim, rows, n)))
    return Buffers(trace, terms, now, noise, now.q[:, 0], now.qd[:, 0], (trace, terms, now))


def set_payload(
    models: Sequence[mujoco.MjModel], shared: mujoco.MjModel, rows: Index, masses: Array
) -> None:
    """Give these simulations' ``payload`` body its mass [kg] (call mj_setConst after).

    Raises:
        ConfigError: no per-simulation models, no payload body, or a mass not finite and > 0.
    """
    if not models:
        raise ConfigError("reset: payload_kg per simulation needs LoopSpec(own_models=True)")
    body = mujoco.mj_name2id(shared, mujoco.mjtObj.mjOBJ_BODY, "payload")
    if body < 0:
        raise ConfigError("reset: payload_kg needs a model loaded with a payload body")
    if not (np.all(np.isfinite(masses)) and np.all(masses > 0)):
        raise ConfigError(f"reset: payload_kg must be finite and > 0, got {masses.tolist()}")
    for i, mass in zip(rows, masses, strict=True):
        models[i].body_mass[body] = mass
        models[i].body_inertia[body] = payload_inertia(float(mass))


SHARED_DRAW_ROWS = 64  # ticks; the states' comparison costs a few µs per simulation


def draw_noise(
    rngs: Sequence[np.random.Generator], sources: Sequence[tuple[float, float]], out: Noise
) -> Noise:
    """Fill ``out`` (N, rows, n each) with the next ticks of every simulation's sensor noise.

    Simulation i draws from ``rngs[i]``: per source, the positions [rad], then the velocities
    [rad/s], ``rows`` ticks each. A generator in the state of one drawn before (a sweep's
    simulations on one noise seed) gets that one's numbers copied and its state after the draw,
    when the draw is long enough to pay for comparing the states (:data:`SHARED_DRAW_ROWS`).
    """
    q, qd = out
    q[:], qd[:] = 0.0, 0.0
    rows, n = q.shape[1], q.shape[2]
    drawn: dict[str, int] = {}  # a generator's state before the draw -> the simulation that drew
    share = rows >= SHARED_DRAW_ROWS
    for i, rng in enumerate(rngs):
        first = drawn.setdefault(repr(rng.bit_generator.state), i) if share else i
        if first != i:  # common random numbers: the same state draws the same numbers
            q[i], qd[i] = q[first], qd[first]
            rng.bit_generator.state = rngs[first].bit_generator.state
            continue
        for position_std, velocity_std in sources:
            q[i] += rng.normal(0.0, position_std, (rows, n))
            qd[i] += rng.normal(0.0, velocity_std, (rows, n))
    return out


def set_anti_windup(codes: Index, default: int, modes: Sequence[AntiWindup | str] | None) -> None:
    """Each simulation's anti-windup mode code, (N,), which the compiled tick reads per simulation.

    Args:
        codes: the loop's codes, written in place.
        default: the servo configuration's code, for every simulation when ``modes`` is None.
        modes: N mode names, or None.
    """
    codes[:] = default
    if modes is None:
        return
    if len(modes) != codes.size:
        raise ConfigError(f"reset: give {codes.size} anti-windup modes, got {len(modes)}")
    try:
        codes[:] = [ANTI_WINDUP_CODES[AntiWindup(m)] for m in modes]
    except ValueError:
        allowed = ", ".join(m.value for m in AntiWindup)
        raise ConfigError(f"reset: anti_windup {list(modes)}: allowed {allowed}") from None


def set_observer(
    params: tick.ObserverParams, spec: LoopSpec, bandwidth: npt.ArrayLike | None
) -> None:
    """Each simulation's observer gain, bound per joint and velocity estimate's crossover.

    The gain from the bandwidth [Hz] ((N,) or one); the crossover the spec's, or from its sensor
    noise (:func:`~ikservo.controllers.observer.velocity_crossover`).

    Args:
        params: the loop's observer parameters, written in place.
        spec: the loop's spec (its observer and servo configuration).
        bandwidth: [Hz] per simulation or one for all (0: off); None: the spec's.
    """
    hz = spec.observer.bandwidth if bandwidth is None else bandwidth
    gain = observer_gain(np.asarray(hz, dtype=np.float64), spec.servo.dt, off=True)
    if gain.size not in (1, params.gain.size):
        raise ConfigError(f"reset: give {params.gain.size} observer bandwidths, got {gain.size}")
    params.gain[:] = gain
    params.limit[:] = observer_limit(spec.observer, spec.servo.torque_limit)
    crossover = velocity_crossover(spec.observer, spec.noise, spec.servo.dt)
    params.blend[:] = 2 * math.pi * crossover * spec.servo.dt


def dof_qpos(model: mujoco.MjModel) -> Index:
    """Each dof's qpos address, (nv,); −1 for the dofs of ball and free joints."""
    one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    out = np.full(model.nv, -1, np.int64)
    for j in range(model.njnt):
        if int(model.jnt_type[j]) in one_dof:
            out[model.jnt_dofadr[j]] = model.jnt_qposadr[j]
    return out
