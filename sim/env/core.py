"""N reach tasks on one closed loop: actions → setpoints → :meth:`ClosedLoop.step` → outcomes.

The single env is a core of one simulation, the vector env a core of N: the same code, so a
vector env equals N single envs step for step. Each step of ``control_dt`` runs
``ticks = control_dt / servo_dt`` servo ticks of the same compiled loop as a scenario run
(PID servo, feedforward, sensor noise, divergence checks), on the arm ``model`` (the PUMA 560 by
default) with pole-placed gains.

Per action mode, a step's setpoint goes from the previous one q_prev to the new one q_new as a
ramp, the loop's first-order hold: q_des(t) = q_prev + (q_new − q_prev)·t/control_dt, whose
rate is the servo's D reference; the feedforward is the inverse dynamics of the controller's model
at the ramp's midpoint (mj_inverse, q̈ = 0: gravity, Coriolis, joint damping).

- ``ee_delta``: the commanded tool pose moves by the action (clipped to a box around the goal
  region); online IK turns it into q_new. A pose the IK cannot reach holds the previous setpoint
  (and the commanded pose), and is counted.
- ``joint_delta``: q_new = q_prev + action·max_joint_step, clipped to the joint limits.
- ``torque``: the servo's gains are zero and τ_ff is the action times the torque limits; the loop
  adds the controller model's bias b(q, q̇) at the measured state (``gravity_compensation``).
  One loop for all three modes: the same saturation, noise and divergence checks.

Each simulation draws from its own generator (the env's ``np_random``): start noise, goal,
payload, the loop's noise seed at a reset; observation noise at each observation
(:mod:`ikservo.sim.env.observation`). A reset may be given its goals and start configurations
(``reset(options=...)``, checked by :mod:`ikservo.sim.env.options` before anything changes).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers.feedforward import Feedforward, FeedforwardConfig
from ikservo.controllers.gains import PIDGains, joint_actuators, torque_limits
from ikservo.controllers.observer import ObserverConfig
from ikservo.controllers.pid import ServoConfig
from ikservo.controllers.placement import joint_plants, place_all
from ikservo.ik.chain import Chain
from ikservo.ik.kinematics_many import fk_many
from ikservo.ik.lie import exp_so3
from ikservo.ik.tracking.online import OnlineIK
from ikservo.models.errors import ConfigError
from ikservo.models.loader import PAYLOAD_PLACEHOLDER_KG, keyframe_qpos, load
from ikservo.sim.env import ENV_ID
from ikservo.sim.env.config import ReachConfig
from ikservo.sim.env.goals import GoalSampler
from ikservo.sim.env.pose import quaternions
from ikservo.sim.loop._tick import Setpoints
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.records import LoopSpec
from ikservo.sim.planning.timeline import nest_rates
from ikservo.sim.scenario.schema import FieldError, default_of

Array = npt.NDArray[np.float64]
Mask = npt.NDArray[np.bool_]
MODEL = default_of(ReachConfig, "model")
COMMAND_MARGIN = 0.05  # [m] the commanded tool point may leave the goal region by this much


class Outcome(NamedTuple):
    """What a step did to each simulation, each (N,).

    Attributes:
        saturation: share of the step's torque samples (ticks × joints) at their limit.
        tracking_error: ‖p(q_setpoint) − p_ee‖ at the step's end [m] (0 in ``torque`` mode).
        ik_failed: the IK could not reach the commanded pose: the setpoint was held.
        clipped: the action was clipped (outside [−1, 1], the command box or the joint limits).
        control_cost: ‖action‖² of the clipped action.
        alive: False once the simulation has diverged (its reason: ``loop.reason(i)``).
    """

    saturation: Array
    tracking_error: Array
    ik_failed: Mask
    clipped: Mask
    control_cost: Array
    alive: Mask


def servo_ticks(control_dt: float, servo_dt: float) -> int:
    """Servo ticks per env step (the rates' divisibility rule, as scenario runs check it).

    Raises:
        ConfigError: control_dt is not a whole number of servo ticks.
    """
    try:
        return nest_rates(servo_dt, servo_dt, control_dt).servo_per_ik
    except FieldError:
        raise ConfigError(
            f"{ENV_ID}: control_dt: {control_dt:g} s is not a whole number of servo ticks of "
            f"{servo_dt:g} s; allowed: k * {servo_dt:g} s, k >= 1"
        ) from None


class ReachCore:
    """N reach simulations: their loop, IK, feedforward, goals and commands.

    Args:
        config: the env's checked keyword arguments.
        nsim: number of simulations N.
    """

    def __init__(self, config: ReachConfig, nsim: int) -> None:
        """Build the models, the servo and the loop; every simulation starts at home."""
        c = self.config = config
        nominal = load(c.model)
        plant = load(c.model, payload_kg=PAYLOAD_PLACEHOLDER_KG) if c.has_payload else nominal
        chain = self.chain = Chain.from_model(plant.model)
        n, dt = chain.n, float(plant.model.opt.timestep)
        self.q_home = keyframe_qpos(plant.model, "home")[chain.qpos_adr]
        self.ticks = servo_ticks(c.control_dt, dt)
        self.mode, self.nsim = c.action_mode, nsim
        actuators = joint_actuators(plant.model, chain.joint_ids)
        self.torque_limit = torque_limits(plant.model, actuators)
        torque = self.mode == "torque"
        if torque:
            gains = PIDGains(np.zeros(n), np.zeros(n), np.zeros(n))
        else:
            plants = joint_plants(nominal.model, chain, self.q_home, dt)
            gains = place_all(plants, c.servo_bandwidth_hz, c.servo_damping)
        bias, observed = torque and c.gravity_compensation, c.observer_bandwidth_hz > 0
        observer = ObserverConfig("momentum", c.observer_bandwidth_hz) if observed else None
        self.spec = LoopSpec(
            plant=plant.model, nominal=nominal.model if bias or observed else None,
            observer=observer or ObserverConfig(), measured_bias=bias,
            chain=chain, actuators=np.asarray(actuators, dtype=np.int64), gains=gains,
            servo=ServoConfig(dt=dt, torque_limit=self.torque_limit), substeps=1,
            max_joint_speed=c.max_joint_speed, own_models=c.has_payload,
            noise=((c.sensor_noise[0], c.sensor_noise[1]),) if c.has_noise else (),
        )  # fmt: skip
        self.plant, self.nominal = plant, nominal.model
        self.loop = ClosedLoop(self.spec, nsim)
        self.loop.reset(self.q_home)  # episodes then reset their own rows (only=...)
        self.ff = Feedforward(nominal.model, chain.qpos_adr, chain.dof_adr,
                              FeedforwardConfig("desired", inverse_dynamics=True))  # fmt: skip
        self.ik = (
            OnlineIK(chain, c.ik_mode, nsim, c.control_dt) if self.mode == "ee_delta" else None
        )
        self.region = tuple(np.array(x, dtype=np.float64) for x in c.region)
        low, high = self.region
        rotation = c.goal_rotation if c.pose else None
        self.goals = GoalSampler(chain, low, high, self.q_home, rotation)
        self.goal_size = self.goals.size  # 3 (position) or 7 (position + quaternion)
        p_home = fk_many(chain, self.q_home)[:3, 3]
        margin = COMMAND_MARGIN + c.reset_noise_scale  # [rad] of noise moves the tool < 1 m/rad
        self.home_box = (np.minimum(low, p_home) - margin, np.maximum(high, p_home) + margin)
        self.box = tuple(np.tile(b, (nsim, 1)) for b in self.home_box)  # per simulation
        self.action_size = {"ee_delta": 6 if c.rotates else 3}.get(self.mode, n)
        self.q, self.qd = np.tile(self.q_home, (nsim, 1)), np.zeros((nsim, n))
        self.q_sp, self.last_action = self.q.copy(), np.zeros((nsim, self.action_size))
        self.T_cmd = np.tile(fk_many(chain, self.q_home), (nsim, 1, 1))
        self.goal, self.payload = np.zeros((nsim, self.goal_size)), np.zeros(nsim)
        self.ee = self.T_cmd[:, :3, 3].copy()
        self.ee_quat = quaternions(self.T_cmd[:, :3, :3]) if c.pose else np.zeros((nsim, 0))
        self.achieved = np.zeros((nsim, self.goal_size))  # the last observation's achieved goal
        self.alive = np.ones(nsim, dtype=bool)
        self.ik_failures, self.clipped_actions = np.zeros(nsim, np.int64), np.zeros(nsim, np.int64)

    def reset(
        self, rows: npt.NDArray[np.int64], rngs: list[np.random.Generator],
        goals: Array | None = None, starts: Array | None = None,
    ) -> None:  # fmt: skip
        """Start new episodes in simulations ``rows``, each drawing from its generator.

        Args:
            rows: the simulations to reset, shape (R,).
            rngs: their generators, R of them.
            goals: their goals (R, goal_size) [m, quaternion], checked
                (:mod:`ikservo.sim.env.options`); None: drawn.
            starts: their start configurations (R, n) [rad], checked; None: home (plus
                ``reset_noise_scale``).

        Raises:
            ConfigError: no goal is reachable from a start (nothing is changed, the generators
                have drawn).
        """
        c, ch = self.config, self.chain
        q0 = np.tile(self.q_home, (rows.size, 1)) if starts is None else starts.copy()
        goal, payload = np.zeros((rows.size, self.goal_size)), np.zeros(rows.size)
        seeds = np.zeros(rows.size, dtype=np.int64)
        for r, rng in enumerate(rngs):
            if c.reset_noise_scale > 0 and starts is None:
                noise = rng.uniform(-c.reset_noise_scale, c.reset_noise_scale, ch.n)
                q0[r] = np.clip(q0[r] + noise, ch.q_lower, ch.q_upper)
            goal[r] = self.goals.sample(rng, q0[r]) if goals is None else goals[r]
            if c.has_payload:
                mass = rng.uniform(c.payload_kg[0], c.payload_kg[1])
                payload[r] = max(mass, PAYLOAD_PLACEHOLDER_KG)
            seeds[r] = rng.integers(2**63 - 1)
        self.goal[rows], self.payload[rows] = goal, payload
        self.loop.reset(q0, seeds, payload_kg=payload if c.has_payload else None, only=rows)
        if self.ik is not None:
            start = self.ik.state.copy()
            start[rows] = q0
            self.ik.reset(start)
        self.q[rows], self.qd[rows], self.q_sp[rows] = q0, 0.0, q0
        self.T_cmd[rows] = fk_many(ch, q0)
        self.ee[rows] = self.T_cmd[rows, :3, 3]
        if c.pose:
            self.ee_quat[rows] = quaternions(self.T_cmd[rows, :3, :3])
        low, high = self.home_box
        if starts is not None:  # the command box also holds the start's tool point
            low = np.minimum(low, self.ee[rows] - COMMAND_MARGIN)
            high = np.maximum(high, self.ee[rows] + COMMAND_MARGIN)
        self.box[0][rows], self.box[1][rows] = low, high
        self.last_action[rows], self.alive[rows] = 0.0, True
        self.ik_failures[rows], self.clipped_actions[rows] = 0, 0

    def step(self, action: Array) -> Outcome:
        """Run one control step of every simulation with actions (N, action_size).

        The actions are finite float64 (the envs check them: :mod:`ikservo.sim.env.inputs`);
        values outside [−1, 1] are clipped and counted.
        """
        clipped = np.any(np.abs(action) > 1.0, axis=1)
        a = np.minimum(np.maximum(action, -1.0), 1.0)
        failed, zero = np.zeros(self.nsim, dtype=bool), np.zeros_like(self.q)
        if self.mode == "torque":
            sp = Setpoints(self.q, zero, a * self.torque_limit)
            q_new = self.q
        else:
            if self.mode == "ee_delta":
                q_new, failed, box = self._ee_targets(a)
            else:
                q_new, box = self._joint_targets(a)
            clipped |= box
            rate = (q_new - self.q_sp) / self.config.control_dt
            mid = self.q_sp + 0.5 * (q_new - self.q_sp)
            sp = Setpoints(self.q_sp, rate, self.ff.setpoint_part(mid, rate, zero))
        state = self.loop.step(sp, self.ticks)
        self.setpoints, self.state = sp, state  # the step's ramps and ticks (buffers: copy them)
        alive = state.alive & self.alive
        if alive.all():
            self.q[:], self.qd[:] = state.q, state.qd
        else:  # a diverged simulation freezes where it was
            self.q[alive], self.qd[alive], self.qd[~alive] = state.q[alive], state.qd[alive], 0.0
        self.q_sp, self.alive, self.last_action = q_new.copy(), alive, a
        tracking = np.zeros(self.nsim)
        if self.mode == "torque":  # no setpoint to track
            frames = fk_many(self.chain, self.q)
            self.ee = frames[:, :3, 3]
        else:
            frames = fk_many(self.chain, np.concatenate([self.q, self.q_sp]))  # one call
            self.ee, p_sp = frames[: self.nsim, :3, 3], frames[self.nsim :, :3, 3]
            tracking = np.sqrt(((p_sp - self.ee) ** 2).sum(axis=1))
        if self.config.pose:
            self.ee_quat = quaternions(frames[: self.nsim, :3, :3])
        self.ik_failures += failed
        self.clipped_actions += clipped
        saturation = state.servo.saturated.mean(axis=(1, 2))
        return Outcome(saturation, tracking, failed, clipped, np.sum(a * a, axis=1), alive)

    def _ee_targets(self, a: Array) -> tuple[Array, Mask, Mask]:
        """The IK's setpoints for the moved tool poses; (q_new, IK failed, clipped to the box)."""
        c, dt = self.config, self.config.control_dt
        T = self.T_cmd.copy()
        p = T[:, :3, 3] + a[:, :3] * c.max_ee_step
        T[:, :3, 3] = np.minimum(np.maximum(p, self.box[0]), self.box[1])
        clipped = (T[:, :3, 3] != p).any(axis=1)
        V = np.zeros((self.nsim, 6))
        V[:, 3:] = (T[:, :3, 3] - self.T_cmd[:, :3, 3]) / dt
        if c.rotates:
            w = a[:, 3:] * c.max_rotation_step  # a world-frame rotation of the tool [rad]
            for i in range(self.nsim):
                T[i, :3, :3] = exp_so3(w[i]) @ T[i, :3, :3]
            V[:, :3] = w / dt
        assert self.ik is not None
        tracked = self.ik.solve(T, V)
        ok = tracked.success
        self.T_cmd[ok] = T[ok]
        return tracked.q.copy(), ~ok, clipped

    def _joint_targets(self, a: Array) -> tuple[Array, Mask]:
        """The moved joint setpoints, inside the joint limits; (q_new, clipped to the limits)."""
        ch = self.chain
        q = self.q_sp + a * self.config.max_joint_step
        q_new = np.minimum(np.maximum(q, ch.q_lower), ch.q_upper)
        return q_new, (q_new != q).any(axis=1)
