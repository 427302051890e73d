"""The scenario schema: frozen records validated on construction from a TOML file.

A scenario file (see ``scenarios/*.toml`` and the README) has these tables; every key is optional
unless marked, and units are SI with angles in degrees where a user types them:

- top level: ``name``, ``description``, ``seed`` (≥ 0), ``duration`` [s] (default: approach + path
  + hold), ``max_joint_speed`` [rad/s] (a simulation past it has diverged);
- ``[model]``: ``name`` (required), ``payload_kg``, ``tool_length`` [m], ``tool_mass_kg``;
- ``[initial]``: ``keyframe`` (default ``"home"``) or ``q`` [deg];
- ``[trajectory]``: ``type`` (required: line, circle, figure_eight, waypoints), ``timing``
  (cubic, quintic, trapezoidal), ``duration`` [s], ``approach_time`` / ``hold_time`` [s],
  ``orientation_rpy`` [deg] (default: the tool's at the start), ``rotate`` [deg] (axis·angle over
  the path); circle / figure_eight: ``center`` [m], ``radius`` [m], ``normal``, ``laps``; line:
  ``start``, ``end`` [m]; waypoints: ``points`` ([x, y, z, roll, pitch, yaw] rows, m and deg);
- ``[ik]``: ``mode`` (analytic, nr, dls, velocity), ``gain`` [1/s] (velocity mode's closed loop);
- ``[rates]``: ``physics_dt``, ``servo_dt``, ``ik_dt`` [s], each a whole multiple of the one before;
- ``[servo]``: ``anti_windup``, ``derivative``, ``filter_tau`` [s], ``slew_rate`` [rad/s],
  ``integral_limit`` [N·m], ``velocity_reference`` (feed the IK joint rates to the D term);
  ``[servo.gains]`` kp/ki/kd (what ``ikservo gains design`` writes) or ``[servo.design]``
  ``bandwidth`` [Hz] / ``damping``; ``[servo.feedforward]`` ``bias`` / ``inverse_dynamics``;
- ``[[disturbance]]``: ``type = "payload"`` (``time``, ``mass_kg``), ``"wrench"`` (``time``,
  ``duration``, ``force`` [N], ``torque`` [N·m], on the tool's body), ``"sensor_noise"``
  (``position_std`` [rad], ``velocity_std`` [rad/s], seeded).
"""

from __future__ import annotations

import importlib.util
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controllers.feedforward import BIAS_MODES
from controllers.pid import AntiWindup, Derivative
from models.errors import UnknownNameError
from models.loader import available
from sim.schema import REQUIRED, ScenarioError, Table, apply_override
from sim.trajectory import TIMINGS

TRAJECTORIES = ("line", "circle", "figure_eight", "waypoints")
IK_MODES = ("analytic", "nr", "dls", "velocity")
DISTURBANCES = ("payload", "wrench", "sensor_noise")


@dataclass(frozen=True)
class ModelSpec:
    """``[model]``: which model and what it carries."""

    name: str
    payload_kg: float = 0.0
    tool_length: float = 0.0
    tool_mass_kg: float = 0.0


@dataclass(frozen=True)
class TrajectorySpec:
    """``[trajectory]``: the path and its timing (see the module docstring)."""

    type: str
    timing: str = "quintic"
    duration: float = 4.0
    approach_time: float = 1.0
    hold_time: float = 0.5
    orientation_rpy: list[float] | None = None
    rotate: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    center: list[float] | None = None
    radius: float = 0.1
    normal: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    laps: float = 1.0
    start: list[float] | None = None
    end: list[float] | None = None
    points: list[list[float]] | None = None


@dataclass(frozen=True)
class ServoSpec:
    """``[servo]``: gains (or a design request) and options."""

    gains: dict[str, list[float]] | None = None
    design: dict[str, float] | None = None
    anti_windup: str = "clamp"
    derivative: str = "measurement"
    filter_tau: float = 0.0
    slew_rate: float | None = None
    integral_limit: list[float] | None = None
    velocity_reference: bool = True
    bias: str = "desired"
    inverse_dynamics: bool = True


@dataclass(frozen=True)
class Disturbance:
    """One ``[[disturbance]]``."""

    type: str
    time: float = 0.0
    mass_kg: float = 0.0
    duration: float = 0.0
    force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    torque: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    position_std: float = 0.0
    velocity_std: float = 0.0


@dataclass(frozen=True)
class Scenario:
    """A whole scenario; build it with :func:`load_scenario`."""

    name: str
    source: str
    model: ModelSpec
    trajectory: TrajectorySpec
    description: str = ""
    seed: int = 0
    duration: float | None = None
    max_joint_speed: float = 50.0
    initial_keyframe: str | None = "home"
    initial_q: list[float] | None = None
    ik_mode: str = "analytic"
    ik_gain: float = 20.0
    physics_dt: float | None = None
    servo_dt: float | None = None
    ik_dt: float | None = None
    servo: ServoSpec = field(default_factory=ServoSpec)
    disturbances: tuple[Disturbance, ...] = ()

    @property
    def total_time(self) -> float:
        """Simulated time [s]: ``duration`` or approach + path + hold."""
        tr = self.trajectory
        return self.duration or tr.approach_time + tr.duration + tr.hold_time


def shipped() -> dict[str, Path]:
    """Return the shipped scenarios by name (the ``scenarios`` package's TOML files)."""
    spec = importlib.util.find_spec("scenarios")
    folders = (
        [Path(p) for p in (spec.submodule_search_locations or []) if Path(p).is_dir()]
        if spec
        else []
    )
    return {p.stem: p for folder in folders for p in sorted(folder.glob("*.toml"))}


def resolve_path(name_or_path: str) -> Path:
    """Return a scenario file: an existing path, or the name of a shipped scenario."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"{name_or_path}: no such scenario file")
        return path
    scenarios = shipped()
    if name_or_path not in scenarios:
        raise UnknownNameError("scenario", name_or_path, scenarios)
    return scenarios[name_or_path]


def read_raw(path: Path, overrides: list[str] = []) -> dict[str, Any]:  # noqa: B006
    """Parse the TOML and apply ``--set`` overrides (no validation yet)."""
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    for assignment in overrides:
        apply_override(data, assignment, str(path))
    return data


def load_scenario(name_or_path: str, overrides: list[str] = []) -> Scenario:  # noqa: B006
    """Read, override and validate a scenario.

    Raises:
        ScenarioError: with ``file: key: what is allowed`` for any bad input.
        UnknownNameError: an unknown shipped scenario or model.
    """
    path = resolve_path(name_or_path)
    return parse(read_raw(path, overrides), str(path))


def parse(data: dict[str, Any], source: str) -> Scenario:
    """Validate parsed TOML into a :class:`Scenario`."""
    top = Table(data, "", source)
    m = top.table("model")
    model_name = m.string("name")
    if model_name not in available() and not model_name.endswith(".xml"):
        raise m.error("name", f"unknown model {model_name!r}; available: {', '.join(available())}")
    model = ModelSpec(
        model_name,
        m.number("payload_kg", 0.0, lo=0.0),
        m.number("tool_length", 0.0, lo=0.0),
        m.number("tool_mass_kg", 0.0, lo=0.0),
    )
    m.done()
    init = top.table("initial")
    q0 = init.optional_numbers("q")
    keyframe = init.string("keyframe", "home") if q0 is None else None
    if q0 is not None and "keyframe" in init.data:
        raise init.error("keyframe", "give either keyframe or q, not both")
    init.done()
    tr = _trajectory(top.table("trajectory"))
    ik = top.table("ik")
    rates = top.table("rates")
    scenario = Scenario(
        name=top.string("name", Path(source).stem),
        source=source,
        model=model,
        trajectory=tr,
        description=top.string("description", ""),
        seed=top.integer("seed", 0, lo=0),
        duration=top.optional_number("duration", lo=0.0, lo_open=True),
        max_joint_speed=top.number("max_joint_speed", 50.0, lo=0.0, lo_open=True),
        initial_keyframe=keyframe,
        initial_q=q0,
        ik_mode=ik.string("mode", "analytic", IK_MODES),
        ik_gain=ik.number("gain", 20.0, lo=0.0),
        physics_dt=_rate(rates, "physics_dt"),
        servo_dt=_rate(rates, "servo_dt"),
        ik_dt=_rate(rates, "ik_dt"),
        servo=_servo(top.table("servo")),
        disturbances=tuple(_disturbance(t) for t in top.tables("disturbance")),
    )
    for t in (ik, rates, top):
        t.done()
    return scenario


def _rate(t: Table, name: str) -> float | None:
    return t.optional_number(name, lo=0.0, lo_open=True)


def _trajectory(t: Table) -> TrajectorySpec:
    kind = t.string("type", REQUIRED, TRAJECTORIES)
    spec = TrajectorySpec(
        type=kind,
        timing=t.string("timing", "quintic", TIMINGS),
        duration=t.number("duration", 4.0, lo=0.0, lo_open=True),
        approach_time=t.number("approach_time", 1.0, lo=0.0, lo_open=True),
        hold_time=t.number("hold_time", 0.5, lo=0.0),
        orientation_rpy=t.optional_numbers("orientation_rpy", length=3),
        rotate=t.numbers("rotate", [0.0, 0.0, 0.0], length=3),
        center=t.optional_numbers("center", length=3),
        radius=t.number("radius", 0.1, lo=0.0, lo_open=True),
        normal=t.numbers("normal", [0.0, 0.0, 1.0], length=3),
        laps=t.number("laps", 1.0, lo=0.0, lo_open=True),
        start=t.optional_numbers("start", length=3),
        end=t.optional_numbers("end", length=3),
        points=_points(t),
    )
    if kind in ("circle", "figure_eight") and spec.center is None:
        raise t.error("center", f"required for a {kind} (3 numbers [m])")
    if kind == "line" and (spec.start is None or spec.end is None):
        raise t.error("start" if spec.start is None else "end", "required for a line ([x, y, z] m)")
    if kind == "waypoints" and (spec.points is None or len(spec.points) < 2):
        raise t.error("points", "required: at least 2 rows of [x, y, z, roll, pitch, yaw]")
    t.done()
    return spec


def _points(t: Table) -> list[list[float]] | None:
    value = t.raw("points")
    if value is None:
        return None
    if not isinstance(value, list) or not all(
        isinstance(row, list)
        and len(row) == 6
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in row)
        for row in value
    ):
        raise t.error("points", "must be rows of 6 numbers [x, y, z, roll, pitch, yaw] (m, deg)")
    return [[float(v) for v in row] for row in value]


def _servo(t: Table) -> ServoSpec:
    gains_t, design_t, ff = t.table("gains"), t.table("design"), t.table("feedforward")
    gains = None
    if gains_t.data:
        gains = {k: gains_t.numbers(k, lo=0.0) for k in ("kp", "ki", "kd")}
        gains_t.done()
    design = None
    if design_t.data:
        design = {
            "bandwidth": design_t.number("bandwidth", lo=0.0, lo_open=True),
            "damping": design_t.number("damping", lo=0.0, lo_open=True),
        }
        design_t.done()
    if gains and design:
        raise t.error("design", "give either [servo.gains] or [servo.design], not both")
    spec = ServoSpec(
        gains=gains,
        design=design,
        anti_windup=t.string("anti_windup", "clamp", [m.value for m in AntiWindup]),
        derivative=t.string("derivative", "measurement", [m.value for m in Derivative]),
        filter_tau=t.number("filter_tau", 0.0, lo=0.0),
        slew_rate=t.optional_number("slew_rate", lo=0.0, lo_open=True),
        integral_limit=t.optional_numbers("integral_limit", lo=0.0),
        velocity_reference=t.boolean("velocity_reference", True),
        bias=ff.string("bias", "desired", BIAS_MODES),
        inverse_dynamics=ff.boolean("inverse_dynamics", True),
    )
    ff.done()
    t.done()
    return spec


def _disturbance(t: Table) -> Disturbance:
    kind = t.string("type", REQUIRED, DISTURBANCES)
    d = Disturbance(
        type=kind,
        time=t.number("time", 0.0, lo=0.0),
        mass_kg=t.number("mass_kg", 0.0, lo=0.0),
        duration=t.number("duration", 0.0, lo=0.0),
        force=t.numbers("force", [0.0, 0.0, 0.0], length=3),
        torque=t.numbers("torque", [0.0, 0.0, 0.0], length=3),
        position_std=t.number("position_std", 0.0, lo=0.0),
        velocity_std=t.number("velocity_std", 0.0, lo=0.0),
    )
    if kind == "wrench" and d.duration <= 0:
        raise t.error("duration", "a wrench pulse needs a duration > 0 [s]")
    t.done()
    return d


def to_tables(s: Scenario) -> dict[str, Any]:
    """Return the scenario, defaults filled in, as TOML tables (what ``scenario.toml`` holds)."""
    tr = {k: v for k, v in vars(s.trajectory).items() if v is not None}
    sv = s.servo
    servo: dict[str, Any] = {
        "anti_windup": sv.anti_windup,
        "derivative": sv.derivative,
        "filter_tau": sv.filter_tau,
        "velocity_reference": sv.velocity_reference,
        "feedforward": {"bias": sv.bias, "inverse_dynamics": sv.inverse_dynamics},
    }
    if sv.slew_rate is not None:
        servo["slew_rate"] = sv.slew_rate
    if sv.integral_limit is not None:
        servo["integral_limit"] = sv.integral_limit
    if sv.gains is not None:
        servo["gains"] = sv.gains
    if sv.design is not None:
        servo["design"] = sv.design
    rates = {
        k: v
        for k, v in (("physics_dt", s.physics_dt), ("servo_dt", s.servo_dt), ("ik_dt", s.ik_dt))
        if v
    }
    initial: dict[str, Any] = (
        {"q": s.initial_q} if s.initial_q is not None else {"keyframe": s.initial_keyframe}
    )
    out: dict[str, Any] = {
        "name": s.name,
        "description": s.description,
        "seed": s.seed,
        "duration": s.total_time,
        "max_joint_speed": s.max_joint_speed,
        "model": vars(s.model),
        "initial": initial,
        "trajectory": tr,
        "ik": {"mode": s.ik_mode, "gain": s.ik_gain},
        "rates": rates,
        "servo": servo,
    }
    if s.disturbances:
        out["disturbance"] = [_disturbance_table(d) for d in s.disturbances]
    return out


def _disturbance_table(d: Disturbance) -> dict[str, Any]:
    keys = {
        "payload": ("time", "mass_kg"),
        "wrench": ("time", "duration", "force", "torque"),
        "sensor_noise": ("position_std", "velocity_std"),
    }[d.type]
    return {"type": d.type, **{k: getattr(d, k) for k in keys}}
