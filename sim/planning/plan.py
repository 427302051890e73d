"""From a scenario to a plan: models, rates, path, setpoints, feedforward and gains.

:func:`make_plan` is a few named steps: the models (plant and the controller's nominal model),
the rates and the timeline (:mod:`ikservo.sim.planning.timeline`), the initial configuration, the
path and the IK setpoints along it (:mod:`ikservo.sim.planning.setpoints`), the servo and its gains,
the desired-state feedforward (inverse dynamics of the nominal model: it depends on the setpoints
only) and the feasibility check. Everything a scenario can get wrong is found here, before anything
is written.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.controllers.feedforward import Feedforward, FeedforwardConfig, combine
from ikservo.controllers.gains import PIDGains, joint_actuators, torque_limits
from ikservo.controllers.nominal_track import NominalTrack, nominal_track
from ikservo.controllers.observer import ObserverConfig, observer_gain, velocity_crossover
from ikservo.controllers.pid import ServoConfig
from ikservo.controllers.placement import joint_plants, place_all
from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk
from ikservo.ik.tracking.trajectory import TaskKind, Tracking, TrackOptions
from ikservo.models.errors import ConfigError, IkservoError
from ikservo.models.loader import PAYLOAD_PLACEHOLDER_KG, LoadedModel, keyframe_qpos, load
from ikservo.sim.loop._tick import Setpoints
from ikservo.sim.planning.setpoints import (
    check_feasible,
    desired_path,
    follow_path,
    path_of,
    servo_setpoints,
)
from ikservo.sim.planning.timeline import Rates, Timeline, build_timeline, nest_rates
from ikservo.sim.planning.trajectory import Path
from ikservo.sim.scenario.scenario import Scenario
from ikservo.sim.scenario.schema import FieldError
from ikservo.sim.scenario.typed_q import q_from_typed

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Plan:
    """Everything the loop needs, computed before the first step.

    Attributes:
        scenario: the validated scenario.
        loaded: the plant model (it may carry a payload the controller does not know about).
        nominal: the controller's model (the scenario's model without disturbances).
        chain: the arm's chain.
        timeline: the rates, tick times and phase windows.
        q0: initial configuration, shape (n,) [rad].
        tracking: setpoints at the IK ticks (q, q̇, q̈ and IK diagnostics).
        path: the geometric path.
        tau_ff: desired-state feedforward at the IK ticks, shape (K_ik, n) [N·m].
        setpoints: what the servo gets at each servo tick, each (K, n): the IK setpoints held to
            first order between IK ticks, their rates (zero without the velocity reference) and
            the feedforward.
        gains: the servo gains.
        servo: the servo configuration.
        observer: the servo's disturbance observer (checked against the servo period).
        actuators: actuator id of each chain joint.
        task: what the IK tracks of each target pose: ``pose``, ``position`` or
            ``position+approach`` (:data:`ikservo.ik.tracking.trajectory.TASKS`).
    """

    scenario: Scenario
    loaded: LoadedModel
    nominal: mujoco.MjModel
    chain: Chain
    timeline: Timeline
    q0: Array
    tracking: Tracking
    path: Path
    tau_ff: Array
    setpoints: Setpoints
    gains: PIDGains
    servo: ServoConfig
    observer: ObserverConfig
    actuators: list[int]
    task: TaskKind

    @functools.cached_property
    def nominal_track(self) -> NominalTrack:
        """The nominal model linearised at every tick's desired state, computed on first use.

        The disturbance observer's fast path (:mod:`ikservo.controllers.nominal_track`): at the
        setpoints' positions and the IK's rates (with or without the velocity reference).
        """
        qd = self.tracking.qd[self.timeline.ik_index]
        c = self.chain
        return nominal_track(self.nominal, c.qpos_adr, c.dof_adr, self.setpoints.q, qd)


def rates_of(s: Scenario, model: mujoco.MjModel) -> Rates:
    """Check that the periods nest (dm_control's control_timestep rule) and return them."""
    physics = s.physics_dt or float(model.opt.timestep)
    servo = s.servo_dt or physics
    try:
        return nest_rates(physics, servo, s.ik_dt or servo)
    except FieldError as exc:  # a rate and the one it must be a multiple of: the table's origin
        raise s.error(exc.key, exc.message, origin_of="rates") from None


def _initial(s: Scenario, model: mujoco.MjModel, chain: Chain) -> Array:
    if s.initial_q is not None:
        if len(s.initial_q) != chain.n:
            got = len(s.initial_q)
            raise s.error("initial.q", f"the model has {chain.n} joints, got {got}")
        return q_from_typed(s.initial_q, chain.revolute)
    try:
        q: Array = keyframe_qpos(model, s.initial_keyframe or "home")[chain.qpos_adr]
    except IkservoError as exc:
        raise s.error("initial.keyframe", exc) from None
    return q


def _models(s: Scenario) -> tuple[LoadedModel, LoadedModel]:
    """Return (plant, nominal): the same model unless a payload is dropped on the plant.

    Then the plant carries a placeholder payload body that the nominal model does not have.
    """
    payload_step = any(d.type == "payload" for d in s.disturbances) and s.model.payload_kg == 0
    m = s.model
    try:
        nominal = load(m.name, payload_kg=m.payload_kg, tool_length=m.tool_length,
                       tool_mass_kg=m.tool_mass_kg)  # fmt: skip
        if not payload_step:
            return nominal, nominal  # the loop copies the plant before changing it
        plant = load(m.name, payload_kg=PAYLOAD_PLACEHOLDER_KG, tool_length=m.tool_length,
                     tool_mass_kg=m.tool_mass_kg)  # fmt: skip
    except IkservoError as exc:
        raise s.error("model", exc) from None
    return plant, nominal


def _servo(
    s: Scenario, plant: mujoco.MjModel, nominal: mujoco.MjModel, chain: Chain, q0: Array,
    dt: float,
) -> tuple[ServoConfig, PIDGains, list[int]]:  # fmt: skip
    """The servo's configuration, its gains and the actuator of each joint."""
    actuators = joint_actuators(plant, chain.joint_ids)
    sv = s.servo
    try:
        config = ServoConfig(
            dt=dt, torque_limit=torque_limits(plant, actuators), anti_windup=sv.anti_windup,
            integral_limit=sv.integral_limit, derivative=sv.derivative,
            filter_tau=sv.filter_tau,
            slew_rate=None if sv.slew_rate is None else np.full(chain.n, sv.slew_rate),
        )  # fmt: skip
    except ConfigError as exc:
        raise s.error("servo", exc) from None
    return config, _gains(s, nominal, chain, q0, dt), actuators


def _observer(s: Scenario, chain: Chain, dt: float) -> ObserverConfig:
    """``[servo.observer]`` for this arm, its bandwidth checked against the servo period."""
    try:
        observer = s.servo.observer.config(chain.n)
    except FieldError as exc:
        raise s.error(f"servo.observer.{exc.key}", exc.message) from None
    if not observer.on:
        return observer
    for key, check in (
        ("bandwidth", lambda: observer_gain(observer.bandwidth, dt)),
        ("velocity_crossover", lambda: velocity_crossover(observer, (), dt)),
    ):
        try:
            check()
        except ConfigError as exc:
            raise s.error(f"servo.observer.{key}", exc) from None
    return observer


def make_plan(s: Scenario) -> Plan:
    """Build the models, check the rates, and compute every setpoint.

    Raises:
        ScenarioError: bad rates, an initial configuration of the wrong size, an IK mode the arm
            has no solver for.
        PathError: a path the arm cannot follow (where, when and why).
    """
    plant, nominal = _models(s)
    chain = Chain.from_model(plant.model)
    rates = rates_of(s, plant.model)
    plant.model.opt.timestep = nominal.model.opt.timestep = rates.physics_dt
    tr = s.trajectory
    timeline = build_timeline(rates, s.total_time, tr.approach_time, tr.duration)
    q0 = _initial(s, plant.model, chain)
    path = path_of(s, fk(chain, q0)[:3, :3])
    samples = desired_path(path, timeline)
    options = _track_options(s, chain)
    tracking = follow_path(s, chain, samples, timeline, q0, options)
    servo, gains, actuators = _servo(s, plant.model, nominal.model, chain, q0, rates.servo_dt)
    config = FeedforwardConfig(s.servo.bias, s.servo.inverse_dynamics)
    feedforward = Feedforward(nominal.model, chain.qpos_adr, chain.dof_adr, config)
    tau_inverse, tau_bias = feedforward.inverse_dynamics(tracking.q, tracking.qd, tracking.qdd)
    check_feasible(s, chain, timeline, tracking, samples, tau_inverse, servo.torque_limit)
    tau_ff = combine(config, tau_inverse, tau_bias)
    return Plan(
        scenario=s, loaded=plant, nominal=nominal.model, chain=chain, timeline=timeline, q0=q0,
        tracking=tracking, path=path, tau_ff=tau_ff,
        setpoints=servo_setpoints(timeline, tracking, tau_ff, s.servo.velocity_reference),
        gains=gains, servo=servo, observer=_observer(s, chain, rates.servo_dt),
        actuators=actuators, task=options.task_of(chain),
    )  # fmt: skip


def _track_options(s: Scenario, chain: Chain) -> TrackOptions:
    """The IK's gain and task (``ik.task``, ``ik.approach`` [deg]), checked against the arm."""
    try:
        TrackOptions(task=s.ik_task).task_of(chain)
    except ConfigError as exc:
        raise s.error("ik.task", exc) from None
    approach = None if s.ik_approach is None else math.radians(s.ik_approach)
    options = TrackOptions(gain=s.ik_gain, task=s.ik_task, approach=approach)
    try:
        options.task_of(chain)
    except ConfigError as exc:
        raise s.error("ik.approach", exc) from None
    return options


def _gains(s: Scenario, model: mujoco.MjModel, chain: Chain, q0: Array, dt: float) -> PIDGains:
    sv = s.servo
    if sv.gains is not None:
        return PIDGains.from_mapping(sv.gains, chain.n, where=s.where("servo.gains"))
    if sv.design is None:  # the schema gives a design whenever no gains are given
        raise s.error("servo", "give [servo.gains] or [servo.design]")
    try:
        return place_all(
            joint_plants(model, chain, q0, dt), sv.design["bandwidth"], sv.design["damping"]
        )
    except ConfigError as exc:
        raise s.error("servo.design", exc) from None
