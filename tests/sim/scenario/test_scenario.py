"""Scenario files: every shipped one is valid, each key is declared once and read, checked and
written back from there, and bad input names its origin (the file or the argument), the key and
what is allowed."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import pytest

from ikservo.models.errors import IkservoError
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.edits import Edits
from ikservo.sim.scenario.gains_file import read_gains_file
from ikservo.sim.scenario.scenario import (
    DesignSpec,
    Disturbance,
    ModelSpec,
    Scenario,
    TrajectorySpec,
    load_scenario,
    shipped,
    to_tables,
)
from ikservo.sim.scenario.schema import FieldError, declared
from ikservo.sim.scenario.schema_paths import keys_of
from ikservo.sim.scenario.toml_writer import dump_toml

BASE = """
name = "t"
[model]
name = "puma560"
[trajectory]
type = "circle"
center = [0.6, -0.15, 0.5]
radius = 0.1
normal = [1.0, 0.0, 0.0]
duration = 2.0
"""
SHIPPED = {
    "circle",
    "figure_eight",
    "wrist_singularity",
    "payload_step",
    "disturbance_pulse",
    "planar_2r",
}
GAINS = (
    '[model]\nname = "puma560"\n'
    "[servo.gains]\nkp = [9, 9, 9, 9, 9, 9]\nki = 0\nkd = [1, 1, 1, 1, 1, 1]\n"
)


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _edited(tmp_path: Path, assignment: str) -> str:
    """BASE with one assignment written into the file itself."""
    data = tomllib.loads(BASE)
    Edits(Scenario, "BASE").apply_set(data, assignment)
    return _write(tmp_path, dump_toml(data))


def test_shipped_scenarios_are_valid_and_round_trip(tmp_path: Path) -> None:
    names = shipped()
    assert set(names) >= SHIPPED
    for name in names:
        s = load_scenario(name)
        again = load_scenario(_write(tmp_path, dump_toml(to_tables(s))))
        assert to_tables(again) == to_tables(s)
        assert dataclasses.replace(again, source=s.source) == s


def test_every_default_is_written_back_and_read_again(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, BASE))
    tables = to_tables(s)
    assert tables["ik"] == {"mode": "analytic", "gain": 20.0}
    assert tables["servo"]["design"] == {"bandwidth": 5.0, "damping": 0.8}  # the default design
    assert tables["initial"] == {"keyframe": "home"}
    assert "start" not in tables["trajectory"]  # a circle has no start: not written
    for d in declared(TrajectorySpec):  # each written default is the declared one
        if d.path in tables["trajectory"] and d.path not in tomllib.loads(BASE)["trajectory"]:
            assert tables["trajectory"][d.path] == d.default


@pytest.mark.parametrize(
    ("assignment", "message"),
    [
        ("trajectory.raduis=0.1", "trajectory.raduis: unknown key (did you mean 'radius'?)"),
        ("trajectory.radius=-0.1", "trajectory.radius: must be a finite number > 0 [m], got -0.1"),
        ("trajectory.radius=nan", "trajectory.radius: must be a finite number > 0 [m], got nan"),
        ('trajectory.radius="big"', "trajectory.radius: must be a number [m]"),
        ('trajectory.timing="quartic"', "trajectory.timing: 'quartic' is not allowed (did you"),
        ('model.name="puma561"', "model.name: unknown model 'puma561'"),
        ('ik.mode="jacobian"', "ik.mode: 'jacobian' is not allowed"),
        ("seed=-1", "seed: must be an integer >= 0"),
        ("trajectory.start=[0, 0, 0]", "trajectory.start: not a key of a circle"),
        ('name="../../x"', "name: '../../x' is not a safe name"),
        ("servo.design.bandwidth=0", "servo.design.bandwidth: must be a finite number > 0 [Hz]"),
        ("disturbance=[{type='wrench', time=1.0}]", "disturbance[0].duration: a wrench pulse"),
        ("rates.ik_dt=10.0", "rates.ik_dt: 10 s is longer than the run (3.5 s)"),
    ],
)
def test_a_bad_key_names_its_origin_the_key_and_what_is_allowed(
    tmp_path: Path, assignment: str, message: str
) -> None:
    path = _edited(tmp_path, assignment)
    with pytest.raises(IkservoError) as in_file:
        load_scenario(path)
    assert str(in_file.value).startswith(f"{path}: {message}"), in_file.value
    with pytest.raises(IkservoError) as from_set:
        load_scenario(_write(tmp_path, BASE), [assignment])
    assert str(from_set.value).startswith(f"--set {assignment}: {message}"), from_set.value
    assert "\n" not in str(from_set.value)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("rates.servo_dt=0.0015", "rates.servo_dt: 0.0015 s is not a whole multiple of 0.001 s"),
        ("trajectory.center=[3.0, 0.0, 0.5]", "trajectory: the start pose is out of reach"),
        ("servo.gains={kp=[1, 2], ki=[0, 0], kd=[0, 0]}", "servo.gains.kp: expected 6 values"),
        ("initial.q=[0, 0]", "initial.q: the model has 6 joints, got 2"),
    ],
)
def test_planning_errors_name_the_file_key_and_allowed(
    tmp_path: Path, override: str, message: str
) -> None:
    """Written in the file, the error names the file; given by --set, it names the --set."""
    with pytest.raises(IkservoError) as in_file:
        make_plan(load_scenario(_edited(tmp_path, override)))
    text = str(in_file.value)
    assert text.startswith(str(tmp_path)) and message in text and "\n" not in text, text
    with pytest.raises(IkservoError) as from_set:
        make_plan(load_scenario(_write(tmp_path, BASE), [override]))
    text = str(from_set.value)
    assert text.startswith(f"--set {override}: ") and message in text, text
    assert text.count("--set") == 1 and "\n" not in text, text


def test_the_origin_of_a_key_is_the_argument_that_set_it(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, BASE), ["rates.servo_dt=0.002"], unset=["ik"])
    assert s.origin("rates.servo_dt") == "--set rates.servo_dt=0.002"
    assert s.origin("ik.mode") == "--unset ik"
    assert s.origin("trajectory.radius") == s.source


def test_a_path_that_leaves_the_workspace_says_where_and_when(tmp_path: Path) -> None:
    line = BASE.replace(
        'type = "circle"', 'type = "line"\nstart = [0.6, -0.15, 0.5]\nend = [1.6, -0.15, 0.5]'
    )
    line = line.replace("center = [0.6, -0.15, 0.5]\n", "").replace(
        "normal = [1.0, 0.0, 0.0]\n", ""
    )
    with pytest.raises(
        IkservoError, match=r"trajectory: the path leaves the workspace at t = 1\.\d+ s"
    ):
        make_plan(load_scenario(_write(tmp_path, line)))


def test_syntax_errors_and_files_that_are_not_utf8_text(tmp_path: Path) -> None:
    with pytest.raises(IkservoError, match="not valid TOML"):
        load_scenario(_write(tmp_path, BASE + "\n[trajectory\n"))
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b"# caf\xe9\n" + BASE.encode())
    with pytest.raises(IkservoError, match=r"latin.toml: not UTF-8 text \(byte 0xe9 at line 1"):
        load_scenario(str(latin))
    binary = tmp_path / "binary.toml"
    binary.write_bytes(bytes(range(256)))
    with pytest.raises(IkservoError, match=r"binary\.toml: not UTF-8 text"):
        load_scenario(str(binary))
    for bad in ("x\0y.toml", "x" * 300 + ".toml"):
        with pytest.raises(IkservoError, match=r"NUL|too long"):
            load_scenario(bad)


def test_overrides_apply_and_unknown_scenario_suggests() -> None:
    s = load_scenario("circle", ["trajectory.radius=0.05", 'ik.mode="dls"', 'name="c2"'])
    assert s.trajectory.radius == 0.05 and s.ik_mode == "dls" and s.name == "c2"
    with pytest.raises(IkservoError, match="did you mean 'circle'"):
        load_scenario("circel")


def test_set_false_and_unset_remove_a_table() -> None:
    base = load_scenario("disturbance_pulse")
    assert base.servo.filter_tau == 0.002 and len(base.disturbances) == 2
    s = load_scenario("disturbance_pulse", ["disturbance=false"], unset=["servo.filter_tau"])
    assert s.disturbances == () and s.servo.filter_tau == 0.0
    one = load_scenario("disturbance_pulse", ["disturbance[1].velocity_std=0.5"])
    assert one.disturbances[1].velocity_std == 0.5
    dropped = load_scenario("disturbance_pulse", unset=["disturbance[0]"])
    assert [d.type for d in dropped.disturbances] == ["sensor_noise"]
    with pytest.raises(IkservoError, match=r"--unset servo\.desing: unknown key \(did you mean"):
        load_scenario("circle", unset=["servo.desing"])
    with pytest.raises(IkservoError, match=r"--set disturbance\[5\]\.time=1: .*no table \[5\]"):
        load_scenario("disturbance_pulse", ["disturbance[5].time=1"])


def test_setting_gains_replaces_the_files_design_and_type_drops_the_others_keys() -> None:
    s = load_scenario("circle", ["servo.gains={kp=1.0, ki=0.0, kd=0.1}"])
    assert s.servo.design is None and s.servo.gains == {"kp": 1.0, "ki": 0.0, "kd": 0.1}
    with pytest.raises(IkservoError, match="give either gains or design"):
        load_scenario("circle", ["servo.gains={kp=1, ki=0, kd=0}", "servo.design.damping=1"])
    line = ["trajectory.type='line'", "trajectory.start=[0.6, -0.15, 0.5]"]
    s = load_scenario("circle", [*line, "trajectory.end=[0.6, -0.1, 0.5]"])
    assert s.trajectory.center is None and s.trajectory.normal == [0.0, 0.0, 1.0]
    with pytest.raises(IkservoError, match=r"trajectory\.end: required for a line"):
        load_scenario("circle", line)


def test_a_gains_file_replaces_the_gain_source_and_is_recorded(tmp_path: Path) -> None:
    gains = _write(tmp_path, GAINS, "gains.toml")
    s = load_scenario("circle", gains_file=gains)
    assert s.servo.design is None and s.servo.gains == read_gains_file(gains).servo.gains
    assert to_tables(s)["servo"]["gains"]["kp"] == [9.0] * 6
    resolved = _write(tmp_path, dump_toml(to_tables(s)), "resolved.toml")
    assert load_scenario(resolved).servo == s.servo
    assert s.origin("servo.gains.kp") == f"--gains {gains}"
    for text, message in (
        ("servo = 5\n", "servo: must be a table"),
        ("name = 'x'\n", "name: unknown key"),
        ("[model]\nname = 'puma560'\n", "servo.gains: missing"),
        ("[servo.gains]\nkp = 1\nki = 0\nkd = 0\n", "model.name: missing"),
        ("[model]\nname='puma560'\n[servo.gains]\nkp = [-1]\nki = 0\nkd = 0\n", "servo.gains.kp"),
        ("[model]\nname = 'puma560'\n[servo.gains]\nkp = 1\nki = 0\n", "servo.gains.kd: missing"),
    ):
        bad = _write(tmp_path, text, "bad.toml")
        with pytest.raises(IkservoError) as err:
            load_scenario("circle", gains_file=bad)
        assert str(err.value).startswith(f"{bad}: {message}"), err.value


def test_records_built_in_code_are_checked_too() -> None:
    with pytest.raises(FieldError, match="center: required for a circle"):
        TrajectorySpec(type="circle")
    with pytest.raises(FieldError, match="payload_kg: must be a finite number >= 0"):
        ModelSpec(name="puma560", payload_kg=-1.0)
    assert Disturbance(type="payload", time=1, mass_kg=2).time == 1.0  # ints become floats
    assert DesignSpec().bandwidth == 5.0


def test_keys_that_do_not_apply_are_accepted_at_their_default(tmp_path: Path) -> None:
    old = BASE.replace('type = "circle"', 'type = "line"\nstart = [0.6, -0.15, 0.5]')
    old = old.replace("center = [0.6, -0.15, 0.5]", "end = [0.6, -0.1, 0.5]")
    old = old.replace("normal = [1.0, 0.0, 0.0]", "normal = [0.0, 0.0, 1.0]")  # as 0.1 wrote
    assert load_scenario(_write(tmp_path, old)).trajectory.radius == 0.1
    with pytest.raises(IkservoError, match=r"trajectory\.radius: not a key of a line"):
        load_scenario(_write(tmp_path, old.replace("radius = 0.1", "radius = 0.2")))


@pytest.mark.parametrize("name", ["../../x", "/tmp/x", "a/b", ".hidden", "", "x" * 65, "a\0b"])
def test_a_name_is_a_safe_name(tmp_path: Path, name: str) -> None:
    with pytest.raises(IkservoError, match=r"^--set .*: name: "):
        load_scenario(_write(tmp_path, BASE), [f"name={name!r}".replace("\\x00", "\\u0000")])


def test_every_declared_key_is_listed_once() -> None:
    paths = [p for p, _, _ in keys_of(Scenario)]
    assert len(paths) == len(set(paths))
    assert {"trajectory.radius", "servo.feedforward.bias", "disturbance[0].time"} <= set(paths)
    assert {"servo.gains.kp", "servo.design.bandwidth", "rates.physics_dt"} <= set(paths)


def _resolved(s: Scenario) -> dict[str, Any]:
    return tomllib.loads(dump_toml(to_tables(s)))


def test_the_resolved_scenario_is_what_was_run(tmp_path: Path) -> None:
    s = load_scenario("payload_step", ["duration=2.0", "servo.anti_windup='conditional'"])
    again = load_scenario(_write(tmp_path, dump_toml(to_tables(s))))
    assert _resolved(again) == _resolved(s) and again.total_time == 2.0
