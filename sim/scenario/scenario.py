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
  ``[servo.feedforward]`` ``bias``/``inverse_dynamics``; ``[servo.observer]`` ``type`` (``none``
  or ``momentum``), ``bandwidth`` [Hz], ``limit`` [N·m], ``velocity_crossover`` [Hz]
  (:mod:`ikservo.controllers.observer`);
- ``[[disturbance]]``: ``type = "payload"`` (``time``, ``mass_kg``), ``"wrench"`` (``time``,
  ``duration``, ``force``, ``torque``, on the tool's body), ``"sensor_noise"`` (``position_std``,
  ``velocity_std``, seeded).

A key that does not apply to the chosen ``type`` is accepted only at its default. The sub-tables'
records are declared in :mod:`ikservo.sim.scenario.tables`.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ikservo.ik.result import TASKS
from ikservo.ik.tracking.trajectory import MODES, TrackOptions
from ikservo.models.errors import (
    SAFE_NAME,
    SAFE_NAME_CHARS,
    UnknownNameError,
    checked_path,
    name_problem,
    shown_path,
)
from ikservo.sim.scenario.edits import Edits, read_toml
from ikservo.sim.scenario.gains_file import read_gains_file
from ikservo.sim.scenario.schema import (
    FieldError,
    Record,
    ScenarioError,
    error_at,
    key,
    prefix,
    read_record,
    to_tables,
)
from ikservo.sim.scenario.tables import (
    DesignSpec,
    Disturbance,
    GainsSpec,
    ModelSpec,
    ServoSpec,
    TrajectorySpec,
)

__all__ = [
    "DesignSpec",
    "Disturbance",
    "GainsSpec",
    "ModelSpec",
    "Scenario",
    "ServoSpec",
    "TrajectorySpec",
    "load_scenario",
    "shipped",
    "to_tables",
]

# The keys that make the run's length (Scenario.total_time), named by the checks against it
TOTAL_TIME_KEYS = (
    "duration",
    "trajectory.approach_time",
    "trajectory.duration",
    "trajectory.hold_time",
)
IK_MODES = MODES  # the online IK's modes (ikservo.ik.tracking.trajectory)
NAME = SAFE_NAME  # a name becomes a folder: no separators, no leading dot (models.errors)


@dataclass(frozen=True)
class Scenario(Record):
    """A whole scenario; read one with :func:`load_scenario`.

    Attributes besides the keys: ``source``, the file it was read from; ``origins``, the
    command-line arguments that set keys (see :meth:`origin`).
    """

    name: str = key(check=name_problem, max_chars=SAFE_NAME_CHARS)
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
    ik_gain: float = key(TrackOptions.gain, path="ik.gain", unit="1/s", ge=0.0)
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

    def where(self, key: str) -> str:
        """How a message about ``key`` starts: ``origin: key`` (:meth:`origin`)."""
        return prefix(self.origin(key), key)

    def error(self, key: str, message: object, *, origin_of: str | None = None) -> ScenarioError:
        """The error ``origin: key: message``: one line naming where, which key and what is allowed.

        Args:
            key: the key's dotted path.
            message: what is wrong and what is allowed.
            origin_of: the key whose origin is named (default ``key``), e.g. the ``rates`` table
                for a rate that does not nest with the others.
        """
        return error_at(self.origin(origin_of or key), key, message)

    def check(self) -> None:
        """The path starts, and the rates and disturbances fit, inside the run."""
        total = self.total_time
        if self.trajectory.approach_time >= total:
            raise FieldError(
                "trajectory.approach_time",
                f"{self.trajectory.approach_time:g} s leaves no time for the path (the run: "
                f"{total:g} s)",
                TOTAL_TIME_KEYS,
            )
        if self.ik_approach is not None and self.ik_task not in (None, "position+approach"):
            raise FieldError(
                "ik.approach", f'only for ik.task = "position+approach" (not "{self.ik_task}")'
            )
        for name in ("physics_dt", "servo_dt", "ik_dt"):
            dt = getattr(self, name)
            if dt is not None and dt > total:
                raise FieldError(
                    f"rates.{name}",
                    f"{dt:g} s is longer than the run ({total:g} s)",
                    TOTAL_TIME_KEYS,
                )
        for i, d in enumerate(self.disturbances):
            if d.time > total:
                raise FieldError(
                    f"disturbance[{i}].time",
                    f"{d.time:g} s is after the run's end ({total:g} s)",
                    TOTAL_TIME_KEYS,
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
        gains_file: a gains file (:mod:`ikservo.sim.scenario.gains_file`) made for the
            scenario's model: its ``[servo.gains]`` replaces the scenario's gain source
            (``[servo.gains]`` or ``[servo.design]``) and each other ``[servo]`` key it sets
            replaces the scenario's, so the resolved scenario records them; ``--set`` comes
            after it.

    Raises:
        ScenarioError: ``origin: key: what is allowed``, the origin being the file or the
            argument (``--set ...``, ``--unset ...``, ``--gains ...``) that gave the value.
        UnknownNameError: an unknown shipped scenario (with a did-you-mean).
    """
    path = resolve_path(name_or_path)
    source = shown_path(path)
    data = read_toml(path)
    edits = Edits(Scenario, source)
    gains = None if gains_file is None else read_gains_file(gains_file)
    if gains is not None:
        for key_path, value in gains.edits().items():
            edits.replace(data, key_path, value, f"--gains {shown_path(gains_file or '')}")
    for assignment in overrides:
        edits.apply_set(data, assignment)
    for name in unset:
        edits.apply_unset(data, name)
    data.setdefault("name", path.stem)
    try:
        s = read_record(Scenario, data, source=source, origins=tuple(sorted(edits.origins.items())))
    except FieldError as exc:  # a check across keys names the argument that set one of them
        edited = [o for k in (exc.key, *exc.related) if (o := edits.origin(k)) != source]
        raise error_at(edited[0] if edited else source, exc.key, exc.message) from None
    if gains is not None:
        gains.check_model(shown_path(gains_file or ""), s.model.name, s.where("model.name"))
    return s
