"""A planned scenario run: the plan's setpoints through the closed loop, for N simulations.

The plan holds a setpoint per servo tick (IK at the IK rate, held to first order in between) and
the desired-state feedforward; :func:`run` replays them through a
:class:`ikservo.sim.loop.closed_loop.ClosedLoop` in its fast path and returns what it measured as
:class:`RunData`. Disturbances happen at their times (:func:`events_of`). A simulation that
diverges (NaN, a MuJoCo reset, a joint faster than the scenario's bound) stops with its reason
while the others go on. Simulation i uses seed ``scenario.seed + i``, so a batch gives each
simulation exactly what it would give alone.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.controllers.pid import ServoTerms
from ikservo.models.errors import ConfigError
from ikservo.models.loader import payload_inertia
from ikservo.sim.loop import _tick as tick
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.records import LoopSpec
from ikservo.sim.planning.plan import Plan

Array = npt.NDArray[np.float64]
Progress = Callable[[float], None]


class GainTrace(NamedTuple):
    """The gains in force per simulation and tick, each (N, K, n).

    Attributes:
        kp: proportional gains [N·m/rad].
        ki: integral gains [N·m/(rad·s)].
        kd: derivative gains [N·m·s/rad].
    """

    kp: Array
    ki: Array
    kd: Array


@dataclass(frozen=True)
class RunData:
    """What the loop measured, per servo tick, for N simulations.

    Attributes:
        plan: the plan that was run (its ``timeline`` gives the tick times and windows).
        q: measured (true) joint positions, shape (N, K, n) [rad].
        qd: joint velocities, shape (N, K, n) [rad/s].
        q_des: position setpoints the servo got, shape (K, n) [rad].
        qd_des: the D term's reference rates, shape (K, n) [rad/s] (zero without the velocity
            reference).
        servo: the torque and its terms per simulation and tick, each (N, K, n).
        gains: kp, ki, kd per simulation and tick, each (N, K, n).
        diverged: the tick at which each simulation stopped, −1 when it ran to the end, (N,).
        reasons: why each diverged simulation stopped ("" otherwise).
        wall_seconds: wall time of the loop (planning excluded) [s].
        seeds: each simulation's noise seed, (N,); None: the scenario's seed + its index.
    """

    plan: Plan
    q: Array
    qd: Array
    q_des: Array
    qd_des: Array
    servo: ServoTerms
    gains: GainTrace
    diverged: npt.NDArray[np.int64]
    reasons: tuple[str, ...]
    wall_seconds: float
    seeds: npt.NDArray[np.int64] | None = None

    @property
    def t(self) -> Array:
        """Servo tick times [s], shape (K,) (the plan's timeline)."""
        return self.plan.timeline.t_servo


def events_of(plan: Plan) -> tick.Events:
    """The scenario's disturbances as events by servo tick: payload masses, wrench on and off."""
    model, dt = plan.loaded.model, plan.timeline.rates.servo_dt
    tool = int(model.site_bodyid[plan.chain.site_id])
    rows: list[tuple[int, int, int, list[float]]] = []
    for d in plan.scenario.disturbances:
        if d.type == "payload":
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "payload")
            inertia = payload_inertia(d.mass_kg)
            rows.append((round(d.time / dt), tick.PAYLOAD, body, [d.mass_kg, inertia, 0, 0, 0, 0]))
        elif d.type == "wrench":
            wrench = [*d.force, *d.torque]
            rows.append((round(d.time / dt), tick.WRENCH, tool, wrench))
            rows.append((round((d.time + d.duration) / dt), tick.WRENCH, tool, [0.0] * 6))
    rows.sort(key=lambda r: r[0])  # stable: events of one tick keep the scenario's order
    return tick.Events(
        np.array([r[0] for r in rows], dtype=np.int64),
        np.array([r[1] for r in rows], dtype=np.int64),
        np.array([r[2] for r in rows], dtype=np.int64),
        np.array([r[3] for r in rows], dtype=np.float64).reshape(-1, 6),
    )


def loop_spec(plan: Plan) -> LoopSpec:
    """The closed loop a plan runs on."""
    s = plan.scenario
    noise = tuple(
        (d.position_std, d.velocity_std) for d in s.disturbances if d.type == "sensor_noise"
    )
    observer = plan.observer
    return LoopSpec(
        plant=plan.loaded.model,
        nominal=plan.nominal if s.servo.bias == "measured" or observer.on else None,
        chain=plan.chain,
        actuators=np.asarray(plan.actuators, dtype=np.int64),
        gains=plan.gains,
        servo=plan.servo,
        substeps=plan.timeline.rates.substeps,
        max_joint_speed=s.max_joint_speed,
        events=events_of(plan),
        noise=noise,
        observer=observer,
        measured_bias=s.servo.bias == "measured",
    )


def run(
    plan: Plan,
    nsim: int = 1,
    progress: Progress | None = None,
    gains: tuple[Array, Array, Array] | None = None,
    *,
    filter_tau: npt.ArrayLike | None = None,
    anti_windup: Sequence[str] | None = None,
    seeds: npt.ArrayLike | None = None,
    loop: ClosedLoop | None = None,
    observer_bandwidth: npt.ArrayLike | None = None,
) -> RunData:
    """Run the plan for ``nsim`` simulations (seeds ``seed`` … ``seed + nsim − 1``).

    Args:
        plan: from :func:`ikservo.sim.planning.plan.make_plan`.
        nsim: simulations in the batch.
        progress: called with the fraction done, about every 0.3 s of work.
        gains: per-simulation (kp, ki, kd), each (nsim, n), for a gain sweep; default the plan's.
        filter_tau: per-simulation derivative filter [s], (nsim,); default the plan's.
        anti_windup: per-simulation anti-windup mode names, nsim; default the plan's.
        seeds: per-simulation noise seeds, (nsim,); default as above.
        loop: a closed loop of ``loop_spec(plan)`` and nsim simulations to reuse (it is reset).
        observer_bandwidth: per-simulation observer bandwidth [Hz], (nsim,) (0: off); default
            the loop's (it needs a loop with an observer).
    """
    loop = loop or ClosedLoop(loop_spec(plan), nsim)
    if loop.nsim != nsim:
        raise ConfigError(f"run: the loop has {loop.nsim} simulations, not {nsim}")
    noise = plan.scenario.seed + np.arange(nsim) if seeds is None else np.asarray(seeds, np.int64)
    loop.reset(
        plan.q0, noise, gains,
        filter_tau=filter_tau, anti_windup=anti_windup, observer_bandwidth=observer_bandwidth,
    )  # fmt: skip
    start = time.perf_counter()
    along = plan.nominal_track if loop.spec.observer.on else None  # the observer's fast path
    measured = loop.run(plan.setpoints, progress, along)
    wall = time.perf_counter() - start
    diverged = loop.status.diverged.copy()
    trace, terms = measured.trace, measured.servo
    for i in np.flatnonzero(diverged >= 0):  # after divergence the buffers hold no data
        for x in (*trace, *terms):
            x[i, diverged[i] :] = np.nan
    shape = trace.q.shape
    gain_trace = GainTrace(*(np.broadcast_to(g[:, None], shape) for g in loop.servo.gains))
    return RunData(
        plan, trace.q, trace.qd, plan.setpoints.q, plan.setpoints.qd, terms, gain_trace,
        diverged, tuple(loop.reason(i) for i in range(nsim)), wall, noise,
    )  # fmt: skip
