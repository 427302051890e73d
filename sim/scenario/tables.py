"""A scenario file's sub-tables: ``[model]``, ``[trajectory]``, ``[servo]`` and ``[[disturbance]]``.

Each is a :class:`~ikservo.sim.scenario.schema.Record` whose keys are declared once, with their
defaults, units and ranges (``[servo]`` holds ``[servo.gains]`` or ``[servo.design]``);
:class:`~ikservo.sim.scenario.scenario.Scenario`, whose module describes every key, holds them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ikservo.controllers.feedforward import BIAS_MODES
from ikservo.controllers.observer import KINDS, ObserverConfig
from ikservo.controllers.pid import AntiWindup, Derivative, servo_default
from ikservo.models.errors import ConfigError, UnknownNameError, path_problem, shown_path
from ikservo.models.loader import available, check_mjcf
from ikservo.sim.planning.trajectory import TIMINGS
from ikservo.sim.scenario.schema import FieldError, Record, key

TRAJECTORIES = ("line", "circle", "figure_eight", "waypoints")
DISTURBANCES = ("payload", "wrench", "sensor_noise")
_CURVES = ("circle", "figure_eight")
_ORIENTED = ("line", "circle", "figure_eight")  # waypoints carry their own orientations


def _model_problem(name: str) -> str | None:
    if name in available():
        return None
    if name.endswith(".xml"):
        problem = path_problem(name)
        if problem is None and not Path(name).is_file():
            problem = "no such file"
        if problem is not None:
            return f"{shown_path(name)}: {problem}"
        try:
            check_mjcf(Path(name))
        except ConfigError as exc:
            return str(exc)
        return None
    return f"{UnknownNameError('model', name, available())}, or an MJCF file (.xml)"


def _nonzero(v: list[float]) -> str | None:
    return None if any(v) else "must not be the zero vector"


@dataclass(frozen=True)
class ModelSpec(Record):
    """``[model]``: which model and what it carries."""

    name: str = key(check=_model_problem, max_chars=4096)
    payload_kg: float = key(0.0, unit="kg", ge=0.0)
    tool_length: float = key(0.0, unit="m", ge=0.0)
    tool_mass_kg: float = key(0.0, unit="kg", ge=0.0)


@dataclass(frozen=True)
class TrajectorySpec(Record):
    """``[trajectory]``: the path and its timing (see the module docstring)."""

    type: str = key(choices=TRAJECTORIES)
    timing: str = key("quintic", choices=TIMINGS)
    duration: float = key(4.0, unit="s", gt=0.0)
    approach_time: float = key(1.0, unit="s", gt=0.0)
    hold_time: float = key(0.5, unit="s", ge=0.0)
    orientation_rpy: list[float] | None = key(None, unit="deg", length=3, kinds=_ORIENTED)
    rotate: list[float] = key([0.0, 0.0, 0.0], unit="deg", length=3, kinds=_ORIENTED)
    center: list[float] | None = key(None, unit="m", length=3, kinds=_CURVES, required_for=_CURVES)
    radius: float = key(0.1, unit="m", gt=0.0, kinds=_CURVES)
    normal: list[float] = key([0.0, 0.0, 1.0], length=3, kinds=_CURVES, check=_nonzero)
    laps: float = key(1.0, gt=0.0, kinds=_CURVES)
    start: list[float] | None = key(
        None, unit="m", length=3, kinds=("line",), required_for=("line",)
    )
    end: list[float] | None = key(None, unit="m", length=3, kinds=("line",), required_for=("line",))
    points: list[list[float]] | None = key(
        None,
        unit="m, deg",
        length=6,
        min_items=2,
        kinds=("waypoints",),
        required_for=("waypoints",),
    )


@dataclass(frozen=True)
class GainsSpec(Record):
    """``[servo.gains]``: per-joint parallel-form gains (one number for every joint, or a list)."""

    kp: float | list[float] = key(unit="N·m/rad", ge=0.0)
    ki: float | list[float] = key(unit="N·m/(rad·s)", ge=0.0)
    kd: float | list[float] = key(unit="N·m·s/rad", ge=0.0)


@dataclass(frozen=True)
class DesignSpec(Record):
    """``[servo.design]``: pole placement per joint at the initial configuration."""

    bandwidth: float = key(5.0, unit="Hz", gt=0.0)
    damping: float = key(0.8, gt=0.0)


@dataclass(frozen=True)
class ObserverSpec(Record):
    """``[servo.observer]``: the disturbance observer (:mod:`ikservo.controllers.observer`)."""

    type: str = key(ObserverConfig.kind, choices=KINDS)
    bandwidth: float = key(ObserverConfig.bandwidth, unit="Hz", gt=0.0)
    limit: float | list[float] | None = key(None, unit="N·m", ge=0.0)
    velocity_crossover: float | None = key(None, unit="Hz", ge=0.0)

    def config(self, n: int) -> ObserverConfig:
        """The observer of an arm of n joints (a single limit applies to every joint)."""
        limit = self.limit
        if isinstance(limit, float):
            limit = [limit] * n
        elif limit is not None and len(limit) != n:
            raise FieldError("limit", f"give one value or {n} (one per joint), got {len(limit)}")
        return ObserverConfig(
            self.type,
            self.bandwidth,
            None if limit is None else tuple(limit),
            self.velocity_crossover,
        )


@dataclass(frozen=True)
class ServoSpec(Record):
    """``[servo]``: gains (or a design request) and options, defaulting as the servo does.

    The options' defaults are :class:`ikservo.controllers.pid.ServoConfig`'s own
    (:func:`~ikservo.controllers.pid.servo_default`): back-calculation anti-windup, derivative on
    measurement, no filter.
    """

    gains: dict[str, Any] | None = key(None, table=GainsSpec)
    design: dict[str, float] | None = key(None, table=DesignSpec, either="gains", fallback={})
    anti_windup: str = key(
        AntiWindup(servo_default("anti_windup")).value, choices=tuple(m.value for m in AntiWindup)
    )
    derivative: str = key(
        Derivative(servo_default("derivative")).value, choices=tuple(m.value for m in Derivative)
    )
    filter_tau: float = key(servo_default("filter_tau"), unit="s", ge=0.0)
    slew_rate: float | None = key(None, unit="rad/s", gt=0.0)
    integral_limit: list[float] | None = key(None, unit="N·m", ge=0.0)
    velocity_reference: bool = key(True)
    bias: str = key("desired", path="feedforward.bias", choices=BIAS_MODES)
    inverse_dynamics: bool = key(True, path="feedforward.inverse_dynamics")
    observer: ObserverSpec = key(ObserverSpec)


@dataclass(frozen=True)
class Disturbance(Record):
    """One ``[[disturbance]]``."""

    type: str = key(choices=DISTURBANCES)
    time: float = key(0.0, unit="s", ge=0.0, kinds=("payload", "wrench"))
    mass_kg: float = key(0.0, unit="kg", ge=0.0, kinds=("payload",))
    duration: float = key(0.0, unit="s", ge=0.0, kinds=("wrench",))
    force: list[float] = key([0.0, 0.0, 0.0], unit="N", length=3, kinds=("wrench",))
    torque: list[float] = key([0.0, 0.0, 0.0], unit="N·m", length=3, kinds=("wrench",))
    position_std: float = key(0.0, unit="rad", ge=0.0, kinds=("sensor_noise",))
    velocity_std: float = key(0.0, unit="rad/s", ge=0.0, kinds=("sensor_noise",))

    def check(self) -> None:
        """A wrench is a pulse of some duration."""
        if self.type == "wrench" and self.duration <= 0:
            raise FieldError("duration", "a wrench pulse needs a duration > 0 [s]")
