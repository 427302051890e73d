"""The scenario's ``[ik] task`` and ``approach`` (checked against the arm), and slides in m."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.sim.cli.main import main
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import load_scenario, to_tables
from ikservo.sim.scenario.schema import ScenarioError


@pytest.mark.parametrize(
    ("name", "edits", "message"),
    [
        ("circle", ['ik.task="orientation"'], "allowed: pose, position, position+approach"),
        ("arm4dof_line", ["ik.approach=200"], "ik.approach: must be a finite number >= -180"),
        ("arm4dof_line", ['ik.task="pose"'], 'ik.approach: only for ik.task = "position+approach"'),
    ],
)
def test_bad_keys_name_the_key(name: str, edits: list[str], message: str) -> None:
    with pytest.raises(ScenarioError, match=re.escape(message)):
        load_scenario(name, edits)


@pytest.mark.parametrize(
    ("edits", "message"),
    [
        (['ik.task="position+approach"'], "ik.task: 4-DOF (yaw + 3 pitch) closed-form IK needs"),
        (["ik.approach=10"], "ik.approach: approach: only for the position+approach task"),
    ],
)
def test_a_task_the_arm_cannot_track_is_refused_before_the_run(
    edits: list[str], message: str
) -> None:
    s = load_scenario("circle", edits)
    with pytest.raises(ScenarioError, match=re.escape(message)):
        make_plan(s)


def test_the_keys_round_trip_and_the_default_is_not_written() -> None:
    tables = to_tables(load_scenario("arm4dof_line"))
    assert tables["ik"]["task"] == "position+approach" and tables["ik"]["approach"] == 90.0
    assert "task" not in to_tables(load_scenario("circle"))["ik"]  # the arm's default


@pytest.mark.parametrize("mode", ["analytic", "nr", "dls", "velocity"])
def test_the_held_approach_angle_is_planned_in_every_mode(mode: str) -> None:
    plan = make_plan(load_scenario("arm4dof_line", [f'ik.mode="{mode}"']))
    arm = Arm4DofIK.from_chain(plan.chain)
    on = plan.timeline.ik_mask(plan.timeline.tracking)
    phi = np.array([arm.approach(q) for q in plan.tracking.q[on]])
    np.testing.assert_allclose(phi, np.pi / 2, atol=1e-3 if mode == "velocity" else 1e-9)
    assert plan.tracking.success.all()


def test_the_trajectory_orientation_sets_the_approach_angle_by_default() -> None:
    plan = make_plan(load_scenario("arm4dof_circle"))
    arm = Arm4DofIK.from_chain(plan.chain)
    on = plan.timeline.ik_mask(plan.timeline.tracking)
    np.testing.assert_allclose([arm.approach(q) for q in plan.tracking.q[on]], 0.0, atol=1e-9)


def test_list_shows_the_models_after_the_scenarios(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    scenarios, models = text.split("\nmodels (ikservo list --models):\n")
    assert scenarios.startswith("arm4dof_circle ") and "stanford_line" in scenarios
    assert "stanford   6 joints (RRPRRR), closed form: Stanford-type" in models
    assert main(["list", "--json"]) == 0  # the scenarios, as before
    assert all(
        set(r) == {"name", "model", "description"} for r in json.loads(capsys.readouterr().out)
    )
    assert main(["list", "--models", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["arm4dof"]["task"] == "position+approach" and rows["stanford"]["kinds"] == "RRPRRR"
    assert rows["puma560"]["closed_form"] == "PUMA-type 6R"


def test_an_initial_slide_position_is_typed_in_metres() -> None:
    s = load_scenario("stanford_line", ["initial.q=[0.0, 90.0, 0.8, 0.0, 45.0, 0.0]"])
    q0 = make_plan(s).q0
    np.testing.assert_allclose(q0, [0.0, np.pi / 2, 0.8, 0.0, np.pi / 4, 0.0])
