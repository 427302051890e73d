"""The scenario schema: every key declared once, with its default, unit and range.

A scenario file (``scenarios/*.toml``, TOML, data only) has the tables below; the declarations
in this module are the reference for each key's default, unit [SI, angles a user types in deg]
and range, and :func:`load_scenario` reads, checks and (:func:`to_tables`) writes back from them.

- top level: ``name`` (a safe name; default the file's stem), ``description``, ``seed``,
  ``duration`` (default: approach + path + hold), ``max_joint_speed`` (past it a simulation has
  diverged);
- ``[model]``: ``name`` (a shipped model or an MJCF ``.xml`` path), ``payload_kg``,
  ``tool_length``, ``tool_mass_kg``;
- ``[initial]``: ``keyframe`` (default ``"home"``) or ``q`` (hinges in deg, slides in m);
- ``[trajectory]``: ``type`` (line, circle, figure_eight, waypoints), ``timing``, ``duration``,
  ``approach_time``, ``hold_time``; ``orientation_rpy`` and ``rotate`` (axis·angle over the path)
  except for waypoints; circle and figure_eight: ``center``, ``radius``, ``normal``, ``laps``;
  line: ``start``, ``end``; waypoints: ``points`` ([x, y, z, roll, pitch, yaw] rows);
- ``[ik]``: ``mode``, ``gain`` (the velocity mode's closed loop), ``task`` (``pose``,
  ``position`` or ``position+approach``; default: the arm's,
  :func:`ikservo.ik.tracking.trajectory.default_task`), ``approach`` (the approach angle held by the
  ``position+approach`` task [deg]; default: the trajectory orientation's, i.e. its tool z axis
  below the horizontal);
- ``[rates]``: ``physics_dt``, ``servo_dt``, ``ik_dt``, each a whole multiple of the one before;
- ``[servo]``: ``anti_windup``, ``derivative``, ``filter_tau``, ``slew_rate``, ``integral_limit``,
  ``velocity_reference``; ``[servo.gains]`` kp/ki/kd (what ``ikservo gains design`` writes) or
  ``[servo.design]`` bandwidth/damping (the default design when neither is given);
  ``[servo.feedforward]`` ``bias``/``inverse_dynamics``;
- ``[[disturbance]]``: ``type = "payload"`` (``time``, ``mass_kg``), ``"wrench"`` (``time``,
  ``duration``, ``force``, ``torque``, on the tool's body), ``"sensor_noise"`` (``position_std``,
  ``velocity_std``, seeded).

A key that does not apply to the chosen ``type`` is accepted only at its default.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from ikservo.controllers.feedforward import BIAS_MODES
from ikservo.controllers.pid import AntiWindup, Derivative
from ikservo.ik.result import TASKS
from ikservo.models.errors import (
    ConfigError,
    UnknownNameError,
    checked_path,
    path_problem,
    shown_path,
)
from ikservo.models.loader import available, check_mjcf
from ikservo.sim.planning.trajectory import TIMINGS
from ikservo.sim.scenario.edits import Edits, read_toml
from ikservo.sim.scenario.schema import (
    FieldError,
    Record,
    ScenarioError,
    key,
    read_record,
    to_tables,
)

__all__ = ["Scenario", "load_scenario", "read_gains_table", "shipped", "to_tables"]

TRAJECTORIES = ("line", "circle", "figure_eight", "waypoints")
IK_MODES = ("analytic", "nr", "dls", "velocity")
DISTURBANCES = ("payload", "wrench", "sensor_noise")
NAME = r"[A-Za-z0-9][A-Za-z0-9_.-]*"  # a name becomes a folder: no separators, no leading dot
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
class ServoSpec(Record):
    """``[servo]``: gains (or a design request) and options."""

    gains: dict[str, Any] | None = key(None, table=GainsSpec)
    design: dict[str, float] | None = key(None, table=DesignSpec, either="gains", fallback={})
    anti_windup: str = key("clamp", choices=tuple(m.value for m in AntiWindup))
    derivative: str = key("measurement", choices=tuple(m.value for m in Derivative))
    filter_tau: float = key(0.0, unit="s", ge=0.0)
    slew_rate: float | None = key(None, unit="rad/s", gt=0.0)
    integral_limit: list[float] | None = key(None, unit="N·m", ge=0.0)
    velocity_reference: bool = key(True)
    bias: str = key("desired", path="feedforward.bias", choices=BIAS_MODES)
    inverse_dynamics: bool = key(True, path="feedforward.inverse_dynamics")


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


@dataclass(frozen=True)
class Scenario(Record):
    """A whole scenario; read one with :func:`load_scenario`.

    Attributes besides the keys: ``source``, the file it was read from; ``origins``, the
    command-line arguments that set keys (see :meth:`origin`).
    """

    name: str = key(pattern=NAME, max_chars=64)
    model: ModelSpec = key()
    trajectory: TrajectorySpec = key()
    source: str = field(default="scenario")
    description: str = key("", max_chars=500)
    seed: int = key(0, ge=0, le=2**63 - 1)
    duration: float | None = key(None, unit="s", gt=0.0)
    max_joint_speed: float = key(50.0, unit="rad/s", gt=0.0)
    initial_keyframe: str | None = key(
        None, path="initial.keyframe", either="initial_q", fallback="home"
    )
    initial_q: list[float] | None = key(None, path="initial.q", unit="deg, m for slides")
    ik_mode: str = key("analytic", path="ik.mode", choices=IK_MODES)
    ik_gain: float = key(20.0, path="ik.gain", unit="1/s", ge=0.0)
    ik_task: str | None = key(None, path="ik.task", choices=TASKS)
    ik_approach: float | None = key(None, path="ik.approach", unit="deg", ge=-180.0, le=180.0)
    physics_dt: float | None = key(None, path="rates.physics_dt", unit="s", gt=0.0)
    servo_dt: float | None = key(None, path="rates.servo_dt", unit="s", gt=0.0)
    ik_dt: float | None = key(None, path="rates.ik_dt", unit="s", gt=0.0)
    servo: ServoSpec = key(ServoSpec)
    disturbances: tuple[Disturbance, ...] = key((), path="disturbance")
    origins: tuple[tuple[str, str], ...] = field(default=(), compare=False, repr=False)

    @property
    def total_time(self) -> float:
        """Simulated time [s]: ``duration`` or approach + path + hold."""
        tr = self.trajectory
        return self.duration or tr.approach_time + tr.duration + tr.hold_time

    def origin(self, key: str) -> str:
        """Where ``key`` (a dotted path, e.g. ``"rates.servo_dt"``) came from, for messages.

        Returns:
            The ``--set``/``--unset``/``--gains`` argument that set it, else the source file.
        """
        edits = Edits(Scenario, self.source)
        edits.origins = dict(self.origins)
        return edits.origin(key)

    def check(self) -> None:
        """The path starts, and the rates and disturbances fit, inside the run."""
        total = self.total_time
        if self.trajectory.approach_time >= total:
            raise FieldError(
                "trajectory.approach_time",
                f"{self.trajectory.approach_time:g} s leaves no time for the path (the run: "
                f"{total:g} s)",
            )
        if self.ik_approach is not None and self.ik_task not in (None, "position+approach"):
            raise FieldError(
                "ik.approach", f'only for ik.task = "position+approach" (not "{self.ik_task}")'
            )
        for name in ("physics_dt", "servo_dt", "ik_dt"):
            dt = getattr(self, name)
            if dt is not None and dt > total:
                raise FieldError(f"rates.{name}", f"{dt:g} s is longer than the run ({total:g} s)")
        for i, d in enumerate(self.disturbances):
            if d.time > total:
                raise FieldError(
                    f"disturbance[{i}].time", f"{d.time:g} s is after the run's end ({total:g} s)"
                )


def shipped() -> dict[str, Path]:
    """Return the shipped scenarios by name (the ``scenarios`` package's TOML files)."""
    spec = importlib.util.find_spec("ikservo.scenarios")
    folders = (
        [Path(p) for p in (spec.submodule_search_locations or []) if Path(p).is_dir()]
        if spec
        else []
    )
    return {p.stem: p for folder in folders for p in sorted(folder.glob("*.toml"))}


def resolve_path(name_or_path: str) -> Path:
    """Return a scenario file: an existing path, or the name of a shipped scenario.

    Raises:
        ConfigError: a path that cannot be one, or that is not a file.
        UnknownNameError: neither a file nor a shipped scenario (with a did-you-mean).
    """
    path = checked_path(name_or_path, "scenario")
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"{shown_path(path)}: no such scenario file")
        return path
    scenarios = shipped()
    if name_or_path not in scenarios:
        raise UnknownNameError("scenario", name_or_path, scenarios)
    return scenarios[name_or_path]


def read_gains_table(path: str | Path) -> dict[str, Any]:
    """Read the gains of a file, checked as a scenario's are.

    The file's ``[servo.gains]`` (as ``ikservo gains design`` writes it; a scenario file works
    too), or top-level ``kp``/``ki``/``kd``.

    Raises:
        ConfigError: ``file: key: what is allowed`` for an unreadable file or bad gains.
    """
    source = shown_path(path)
    data = read_toml(checked_path(path))
    servo: Any = data.get("servo")
    where, table = "", cast(Any, data)  # top-level kp/ki/kd
    if servo is not None or not {"kp", "ki", "kd"} & data.keys():
        if not isinstance(servo, dict | None):
            raise ScenarioError(f"{source}: servo: must be a table holding [servo.gains]")
        where, table = "servo.gains", (servo or {}).get("gains")
        if not isinstance(table, dict):
            raise ScenarioError(
                f"{source}: servo.gains: missing; a gains file holds a [servo.gains] table with "
                "kp, ki, kd (as `ikservo gains design` writes)"
            )
    try:
        return dataclasses.asdict(read_record(GainsSpec, table, where))
    except FieldError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def load_scenario(
    name_or_path: str,
    overrides: Sequence[str] = (),
    *,
    unset: Sequence[str] = (),
    gains_file: str | Path | None = None,
) -> Scenario:
    """Read a scenario, apply the command line's edits, and check every key.

    Args:
        name_or_path: a scenario file, or the name of a shipped one.
        overrides: ``KEY=VALUE`` assignments (``--set``); ``TABLE=false`` removes a table.
        unset: keys or tables to remove (``--unset``), back to their defaults.
        gains_file: a file whose ``[servo.gains]`` replaces the scenario's gain source
            (``[servo.gains]`` or ``[servo.design]``), so the resolved scenario records them.

    Raises:
        ScenarioError: ``origin: key: what is allowed``, the origin being the file or the
            argument (``--set ...``, ``--unset ...``, ``--gains ...``) that gave the value.
        UnknownNameError: an unknown shipped scenario (with a did-you-mean).
    """
    path = resolve_path(name_or_path)
    source = shown_path(path)
    data = read_toml(path)
    edits = Edits(Scenario, source)
    if gains_file is not None:
        gains = read_gains_table(gains_file)
        edits.replace(data, "servo.gains", gains, f"--gains {shown_path(gains_file)}")
    for assignment in overrides:
        edits.apply_set(data, assignment)
    for name in unset:
        edits.apply_unset(data, name)
    data.setdefault("name", path.stem)
    try:
        return read_record(
            Scenario, data, source=source, origins=tuple(sorted(edits.origins.items()))
        )
    except FieldError as exc:
        raise ScenarioError(f"{edits.origin(exc.key)}: {exc}") from None
