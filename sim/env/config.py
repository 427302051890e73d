"""The reach env's keyword arguments: one declaration each (default, unit, range), checked once.

:class:`ReachConfig` is a :class:`ikservo.sim.scenario.schema.Record`, so each keyword argument is
declared once with its default, unit and bounds, and checked generically; those it shares with a
scenario (the IK mode, the servo's design, the divergence speed) default to the scenario's
declarations. :func:`read_config` turns the keyword arguments of ``gymnasium.make`` into one,
refusing unknown names with a did-you-mean.
Every mistake is a ``ValueError`` (:class:`ikservo.models.errors.ConfigError`) naming the argument
and what it allows, e.g. ``ikservo/PumaReach-v0: action_mode: 'jnt' is not allowed; allowed:
ee_delta, ...``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ikservo.models.errors import ConfigError
from ikservo.sim.env import ENV_ID
from ikservo.sim.env.arms import ARMS, TASKS, refusal
from ikservo.sim.scenario.scenario import IK_MODES as IK_MODES  # the env's are a scenario's
from ikservo.sim.scenario.scenario import Scenario
from ikservo.sim.scenario.schema import FieldError, Record, default_of, key, read_record
from ikservo.sim.scenario.tables import DesignSpec

ACTION_MODES = ("ee_delta", "joint_delta", "torque")
REWARD_TYPES = ("sparse", "dense")
RENDER_MODES = ("human", "rgb_array", "depth_array")
ACHIEVED_GOALS = ("true", "measured")


@dataclass(frozen=True)
class ReachConfig(Record):
    """The keyword arguments of ``ikservo/PumaReach-v0`` (all optional).

    The registered ids set some of them (:data:`ikservo.sim.env.REGISTERED`); these defaults are
    ``ikservo/PumaReach-v0``'s.

    Attributes:
        model: the arm (:data:`ikservo.sim.env.arms.ARMS`): ``puma560``, ``stanford`` or
            ``arm4dof`` (position goals only: it sets the tool's position and approach angle).
        task: ``position`` (goals are tool points, (3,) [m]) or ``pose`` (position and
            orientation, (7,): [m] and a unit quaternion (w, x, y, z); the ``ee_delta`` action
            then rotates the tool too, 6 numbers).
        action_mode: ``ee_delta`` (tool position deltas, with ``orientation`` also rotation
            deltas, through online IK and the PID servo), ``joint_delta`` (joint setpoint deltas
            through the servo) or ``torque`` (joint torques, the servo's gains at zero).
        reward_type: ``sparse`` (0 at the goal, −1 elsewhere) or ``dense`` (−distance).
        distance_threshold: a goal is reached within this distance [m].
        angle_threshold: ``pose``: and within this rotation angle of its orientation [rad].
        goal_rotation: ``pose``: a goal's orientation is the start's turned by at most this
            angle about a uniformly drawn axis [rad].
        achieved_goal: what ``achieved_goal`` (and so the reward, ``distance`` and
            ``is_success``) is: ``true``, the tool's actual pose (noise-free), or ``measured``,
            the pose from the noisy joint readings, as in the observation (the same thing when
            ``sensor_noise`` is zero).
        control_dt: time per env step [s], a whole number of servo ticks (1 ms).
        goal_region: the box goals are drawn from, [[x, y, z] low, [x, y, z] high] [m]; a goal
            is kept only where the IK reaches it within the joint limits. None: the arm's
            (:data:`ikservo.sim.env.arms.ARMS`).
        payload_kg: [low, high] of the payload mass drawn per episode [kg]; the controller's
            model does not know it (the integral term takes it up). [0, 0]: no payload.
        sensor_noise: [position std [rad], velocity std [rad/s]] of the joint sensors, seen by
            the servo at every tick and by the agent in its observation.
        orientation: ``ee_delta`` only: the action also rotates the tool (6 numbers); the pose
            task implies it.
        max_ee_step: ``ee_delta``: the tool point's largest move per step [m].
        max_rotation_step: ``ee_delta`` with ``orientation``: largest rotation per step [rad].
        max_joint_step: ``joint_delta``: the largest setpoint change per step [rad].
        reset_noise_scale: the start is the home pose plus uniform noise of this size [rad].
        ik_mode: the online IK (``analytic``: the arm's closed form, nearest branch), by
            default a scenario's (``ik.mode``).
        gravity_compensation: ``torque``: the loop adds the bias b(q, q̇) of the controller's
            model at the measured state (as torque-controlled arms do); False: raw torques.
        servo_bandwidth_hz: the pole-placed servo's bandwidth [Hz], by default a scenario's
            (``[servo.design]``).
        servo_damping: the pole-placed servo's damping ratio, by default a scenario's.
        observer_bandwidth_hz: the servo's momentum disturbance observer on the controller's model
            (:mod:`ikservo.controllers.observer`; it takes up the unknown payload) [Hz]; 0: none.
        max_joint_speed: a simulation faster than this has diverged: the episode ends [rad/s]
            (default: a scenario's).
        reward_dist_weight: ``dense``: the weight of the distance [1/m].
        reward_angle_weight: ``dense``, ``pose``: the weight of the rotation angle [1/rad].
        reward_control_weight: the weight of ‖action‖² subtracted from either reward.
        width: rendered image width [px].
        height: rendered image height [px].
        record_dir: write each episode to ``<record_dir>/episode_<k>.rrd`` (Rerun); "": off.
    """

    model: str = key("puma560", max_chars=64)  # checked in check(): arms.refusal
    task: str = key("position", choices=TASKS)
    action_mode: str = key("ee_delta", choices=ACTION_MODES)
    reward_type: str = key("sparse", choices=REWARD_TYPES)
    distance_threshold: float = key(0.01, unit="m", gt=0.0)
    angle_threshold: float = key(0.1, unit="rad", gt=0.0, le=3.2)
    goal_rotation: float = key(0.5, unit="rad", ge=0.0, le=3.2)
    achieved_goal: str = key("true", choices=ACHIEVED_GOALS)
    control_dt: float = key(0.04, unit="s", gt=0.0, le=1.0)
    goal_region: list[list[float]] | None = key(None, unit="m", length=3, min_items=2)
    payload_kg: list[float] = key([0.0, 0.0], unit="kg", length=2, ge=0.0, le=20.0)
    sensor_noise: list[float] = key([0.0, 0.0], length=2, ge=0.0, le=1.0)
    orientation: bool = key(False)
    max_ee_step: float = key(0.02, unit="m", gt=0.0, le=0.2)
    max_rotation_step: float = key(0.1, unit="rad", gt=0.0, le=1.0)
    max_joint_step: float = key(0.05, unit="rad", gt=0.0, le=1.0)
    reset_noise_scale: float = key(0.0, unit="rad", ge=0.0, le=0.5)
    ik_mode: str = key(default_of(Scenario, "ik_mode"), choices=IK_MODES)
    gravity_compensation: bool = key(True)
    servo_bandwidth_hz: float = key(default_of(DesignSpec, "bandwidth"), unit="Hz", gt=0.0, le=50.0)
    servo_damping: float = key(default_of(DesignSpec, "damping"), gt=0.0, le=5.0)
    observer_bandwidth_hz: float = key(0.0, unit="Hz", ge=0.0, le=50.0)
    max_joint_speed: float = key(default_of(Scenario, "max_joint_speed"), unit="rad/s", gt=0.0)
    reward_dist_weight: float = key(1.0, unit="1/m", ge=0.0)
    reward_angle_weight: float = key(0.5, unit="1/rad", ge=0.0)
    reward_control_weight: float = key(0.0, ge=0.0)
    width: int = key(480, ge=16, le=1280)
    height: int = key(480, ge=16, le=720)
    record_dir: str = key("", max_chars=4096)

    def check(self) -> None:
        """The cross-argument rules."""
        why = refusal(self.model, self.task)
        if why is not None:
            raise FieldError(*why)
        region = self.region
        if len(region) != 2 or not all(lo < hi for lo, hi in zip(*region, strict=True)):
            raise FieldError("goal_region", "must be [[x, y, z] low, [x, y, z] high], low < high")
        low, high = self.payload_kg
        if low > high:
            raise FieldError("payload_kg", f"must be [low, high] with low <= high, got {low, high}")
        if self.orientation and self.action_mode != "ee_delta":
            raise FieldError("orientation", "only for action_mode 'ee_delta'")
        if self.orientation and not ARMS[self.model].rotates:
            raise FieldError(
                "orientation", f"model {self.model!r} cannot rotate its tool freely; allowed: False"
            )

    @property
    def region(self) -> list[list[float]]:
        """The goal region [[x, y, z] low, [x, y, z] high] [m]: ``goal_region`` or the arm's."""
        return self.goal_region if self.goal_region is not None else ARMS[self.model].goal_region

    @property
    def pose(self) -> bool:
        """Whether goals have an orientation (``task="pose"``)."""
        return self.task == "pose"

    @property
    def rotates(self) -> bool:
        """Whether the ``ee_delta`` action rotates the tool (``orientation``, or the pose task)."""
        return self.action_mode == "ee_delta" and (self.orientation or self.pose)

    @property
    def has_payload(self) -> bool:
        """Whether episodes carry a payload."""
        return self.payload_kg[1] > 0.0

    @property
    def has_noise(self) -> bool:
        """Whether the joint sensors are noisy."""
        return any(s > 0.0 for s in self.sensor_noise)


def read_config(kwargs: Mapping[str, Any]) -> ReachConfig:
    """Check the env's keyword arguments and build its configuration.

    Raises:
        ConfigError: (a ValueError) naming the argument and what it allows.
    """
    try:
        return read_record(ReachConfig, dict(kwargs))
    except FieldError as exc:
        message = str(exc).replace("unknown key", "unknown keyword argument")
        raise ConfigError(f"{ENV_ID}: {message}") from None


def check_render_mode(render_mode: str | None) -> None:
    """Refuse a render mode the env does not have.

    Raises:
        ConfigError: naming ``render_mode`` and the modes allowed.
    """
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ConfigError(
            f"{ENV_ID}: render_mode: {render_mode!r} is not allowed; "
            f"allowed: None, {', '.join(RENDER_MODES)}"
        )
