"""A space that searches the disturbance observer's bandwidth: every candidate runs its own, the
stability check includes it, and the best gains file says which observer the servo had."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ikservo import sim
from ikservo.controllers.gains import PIDGains
from ikservo.controllers.placement import JointPlant, place_gains
from ikservo.models.errors import ConfigError
from ikservo.sim.tuning.evaluate import Evaluator
from ikservo.sim.tuning.space import Candidate


def test_a_study_searches_the_observer_and_writes_the_best_one(tmp_path: Path) -> None:
    space = tmp_path / "space.toml"
    space.write_text("observer_hz = [0.0, 30.0]\n")
    out = tmp_path / "out"
    result = sim.tune(
        ["payload_step"], 4, batch=4, space=space, out=out, seed=0,
        overrides=["duration=2.0"], say=lambda s: None,
    )  # fmt: skip
    assert result.progress.told == 4
    rows = json.loads((out / "summary.json").read_text())["candidates"]
    hz = rows["tuned"]["observer_hz"]
    assert 0.0 <= hz <= 30.0 and "observer_hz" not in rows["pole_placement"]
    written = tomllib.loads((out / "best_gains.toml").read_text())["servo"]["observer"]
    assert written == ({"type": "momentum", "bandwidth": hz} if hz > 0 else {"type": "none"})
    run = sim.run_scenario("payload_step", ["duration=2.0"], gains=out / "best_gains.toml")
    observer = run.data.plan.observer  # the tuned observer reached the run
    assert (observer.on, observer.bandwidth if observer.on else 0.0) == (hz > 0, hz)


def test_each_candidate_runs_its_own_observer_and_zero_is_none() -> None:
    from ikservo.sim.loop.planned import run
    from ikservo.sim.planning.plan import make_plan
    from ikservo.sim.scenario.scenario import load_scenario

    plan = make_plan(load_scenario("payload_step", ["duration=2.0"]))
    plant = JointPlant("j", 1.0, 0.1, plan.timeline.rates.servo_dt)
    gains = plan.gains
    evaluator = Evaluator([plan], [], [plant] * plan.chain.n)
    c = [Candidate(gains, 0.0, "back_calculation", hz) for hz in (0.0, 20.0)]
    data = evaluator._run(0, plan, c)
    alone = run(plan)  # no observer in the scenario
    assert np.array_equal(data.q[0], alone.q[0]) and not np.any(data.servo.observer[0])
    assert np.abs(data.servo.observer[1]).max() > 1.0  # N·m: it took up the payload


def test_the_stability_check_includes_the_observer() -> None:
    plant = JointPlant("j", 4.4, 9.5, 1e-3)
    kp, ki, kd = place_gains(plant, 5.0, 0.8)
    g = PIDGains(np.array([kp]), np.array([ki]), np.array([kd]))
    evaluator = Evaluator([], [], [plant])
    assert evaluator.unstable(Candidate(g, 0.0, "back_calculation", 20.0)) == ""
    hot = PIDGains(np.array([kp * 40]), np.array([ki]), np.array([kd * 40]))
    assert "predicted unstable" in evaluator.unstable(Candidate(hot, 0.0, "none", 20.0))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("observer_hz = [0.0, 200.0]", r"observer_hz: 200 Hz is too fast"),
        ("observer_hz = [-1.0, 20.0]", r"observer_hz: \[-1, 20\]"),
        ('observer_hz = "fast"', r"observer_hz: 'fast'"),
    ],
)
def test_a_bad_observer_range_names_the_file_and_key(
    tmp_path: Path, text: str, message: str
) -> None:
    from ikservo.sim.tuning.space_file import load_space

    space = tmp_path / "space.toml"
    space.write_text(text + "\n")
    plant = JointPlant("j1", 1.0, 0.1, 1e-3)
    with pytest.raises(ConfigError, match=message) as caught:
        load_space(space, [plant])
    assert "space.toml" in str(caught.value) and "\n" not in str(caught.value)
