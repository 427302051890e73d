"""Scenario files: every shipped one is valid, and bad input names the file, the key and what is
allowed."""

from __future__ import annotations

from pathlib import Path

import pytest

from models.errors import IkservoError
from sim.plan import make_plan
from sim.scenario import load_scenario, shipped, to_tables
from sim.schema import dump_toml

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


def _write(tmp_path: Path, text: str) -> str:
    path = tmp_path / "s.toml"
    path.write_text(text)
    return str(path)


def test_shipped_scenarios_are_valid_and_round_trip(tmp_path: Path) -> None:
    names = shipped()
    assert set(names) >= SHIPPED
    for name in names:
        s = load_scenario(name)
        again = load_scenario(_write(tmp_path, dump_toml(to_tables(s))))
        assert to_tables(again) == to_tables(s)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("trajectory.raduis=0.1", "trajectory.raduis: unknown key (did you mean 'radius'?)"),
        ("trajectory.radius=-0.1", "trajectory.radius: must be a number > 0, got -0.1"),
        ('trajectory.radius="big"', "trajectory.radius: must be a number"),
        ('trajectory.timing="quartic"', "'quartic' is not allowed (did you mean 'quintic'?)"),
        ('model.name="puma561"', "model.name: unknown model 'puma561'"),
        ('ik.mode="jacobian"', "ik.mode: 'jacobian' is not allowed"),
        ("rates.servo_dt=0.0015", "rates.servo_dt: 0.0015 s is not a whole multiple of 0.001 s"),
        ("trajectory.center=[3.0, 0.0, 0.5]", "trajectory: the start pose is out of reach"),
        ("seed=-1", "seed: must be an integer >= 0"),
        ("servo.gains={kp=[1, 2], ki=[0, 0], kd=[0, 0]}", "servo.gains.kp: expected 6 values"),
        ("initial.q=[0, 0]", "initial.q: the model has 6 joints, got 2"),
    ],
)
def test_bad_input_names_file_key_and_allowed(tmp_path: Path, override: str, message: str) -> None:
    path = _write(tmp_path, BASE)
    with pytest.raises(IkservoError) as err:
        make_plan(load_scenario(path, [override]))
    text = str(err.value)
    assert text.startswith(path), text
    assert message in text, text
    assert "\n" not in text


def test_a_path_that_leaves_the_workspace_says_where_and_when(tmp_path: Path) -> None:
    line = BASE.replace(
        'type = "circle"', 'type = "line"\nstart = [0.6, -0.15, 0.5]\nend = [1.6, -0.15, 0.5]'
    )
    path = _write(tmp_path, line.replace("center = [0.6, -0.15, 0.5]\n", ""))
    with pytest.raises(
        IkservoError, match=r"trajectory: the path leaves the workspace at t = 1\.\d+ s"
    ):
        make_plan(load_scenario(path))


def test_syntax_error_and_bad_disturbance(tmp_path: Path) -> None:
    with pytest.raises(IkservoError, match="not valid TOML"):
        load_scenario(_write(tmp_path, BASE + "\n[trajectory\n"))
    bad = BASE + '\n[[disturbance]]\ntype = "wrench"\ntime = 1.0\n'
    with pytest.raises(IkservoError, match=r"disturbance\[0\]\.duration: a wrench pulse needs"):
        load_scenario(_write(tmp_path, bad))


def test_overrides_apply_and_unknown_scenario_suggests() -> None:
    s = load_scenario("circle", ["trajectory.radius=0.05", 'ik.mode="dls"', 'name="c2"'])
    assert s.trajectory.radius == 0.05 and s.ik_mode == "dls" and s.name == "c2"
    with pytest.raises(IkservoError, match="did you mean 'circle'"):
        load_scenario("circel")
