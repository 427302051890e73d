"""ikservo tune in one process: space, objective, stability, batching, failures, outputs."""

from __future__ import annotations

import contextlib
import math
import shutil
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pytest
from optuna.storages.journal import JournalFileBackend

from ikservo import sim
from ikservo.controllers.placement import joint_plants, place_gains
from ikservo.models.errors import ConfigError, IkservoError, UnknownNameError
from ikservo.sim.cli.main import main
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.planned import loop_spec
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import load_scenario
from ikservo.sim.tuning.evaluate import Evaluator
from ikservo.sim.tuning.objective import DEFAULT, feedback_torque_rate_rms, parse_objective
from ikservo.sim.tuning.space_file import load_space

SHORT = ["duration=1.5"]


@pytest.fixture(scope="module")
def circle_plan() -> Any:
    return make_plan(load_scenario("circle", SHORT))


@pytest.fixture(scope="module")
def plants(circle_plan: Any) -> Any:
    p = circle_plan
    return joint_plants(p.nominal, p.chain, p.q0, p.timeline.rates.servo_dt)


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A PUMA study: the baselines alone first (--trials 0), then 8 trials continuing it."""
    out = tmp_path_factory.mktemp("tune")
    first = sim.tune(["circle"], 0, out=out, overrides=SHORT, say=lambda s: None)
    assert "best_gains.toml" not in first.paths and "manual_gains.toml" in first.paths
    sim.tune(["circle"], 8, batch=4, out=out, overrides=SHORT, seed=3, say=lambda s: None)
    return out


def test_the_default_space_is_per_joint_placement(plants: Any) -> None:
    space = load_space(None, plants)
    names = set(space.distributions())
    assert {f"j{i}.bandwidth_hz" for i in range(1, 7)} <= names
    assert {"filter_tau_s", "anti_windup"} <= names and len(names) == 14
    params = {f"j{i}.bandwidth_hz": 5.0 for i in range(1, 7)} | {
        f"j{i}.damping": 0.8 for i in range(1, 7)
    }
    cand = space.candidate(params | {"filter_tau_s": 0.001, "anti_windup": "clamp"})
    assert cand.gains.kp[1] == place_gains(plants[1], 5.0, 0.8)[0]
    assert (cand.filter_tau, cand.anti_windup) == (0.001, "clamp")


def test_a_space_file_with_groups_raw_bounds_and_fixed_values(plants: Any, tmp_path: Path) -> None:
    f = tmp_path / "space.toml"
    f.write_text(
        'coordinates = "raw"\nfilter_tau_s = 0.0\nanti_windup = "conditional"\nkd = [1.0, 10.0]\n'
        '[groups.arm]\njoints = ["j1", "j2", "j3"]\nkp = [100.0, 1000.0]\n'
        '[groups.wrist]\njoints = ["j4", "j5", "j6"]\n'
    )
    space = load_space(f, plants)
    d = space.distributions()
    assert set(d) == {f"{g}.{k}" for g in ("arm", "wrist") for k in ("kp", "ki", "kd")}
    assert (d["arm.kp"].low, d["arm.kp"].high, d["arm.kp"].log) == (100.0, 1000.0, True)  # type: ignore[attr-defined]
    assert d["wrist.kd"].high == 10.0  # type: ignore[attr-defined]
    cand = space.candidate({"arm.kp": 200.0, "arm.ki": 5.0, "arm.kd": 2.0, "wrist.kp": 3.0,
                            "wrist.ki": 1.0, "wrist.kd": 1.5})  # fmt: skip
    np.testing.assert_array_equal(cand.gains.kp, [200, 200, 200, 3, 3, 3])
    assert cand.anti_windup == "conditional" and cand.filter_tau == 0.0
    assert len(space.grid()["arm.kp"]) == 3


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('coordinates = "polar"', "coordinates"),
        ("bandwidth_hz = [5.0, 1.0]", "bandwidth_hz"),
        ("bandwidth_hz = [1.0, 80.0]", "Nyquist"),
        ("kp = [1.0, 2.0]", "not a placement coordinate"),
        ('anti_windup = ["clamp", "hold"]', "anti_windup"),
        ('[groups.a]\njoints = ["j1"]', "in no group"),
        ('[groups.a]\njoints = ["j1", "j1x"]', "unknown joint"),
        ("bandwith_hz = [1.0, 2.0]", "unknown key"),
    ],
)
def test_a_bad_space_file_is_one_line_naming_the_key(
    plants: Any, tmp_path: Path, text: str, match: str
) -> None:
    f = tmp_path / "space.toml"
    f.write_text(text + "\n")
    with pytest.raises(IkservoError, match=match) as exc:
        load_space(f, plants)
    assert "\n" not in str(exc.value)


def test_objectives_parse_and_reject() -> None:
    o = parse_objective(DEFAULT)
    assert [t.weight for t in o.terms] == [1000.0, 10.0, 0.01]
    m = {"joints": ["j1", "j2"], "joint_rms_rad": [0.1, 0.3], "disturbances": [{"peak_m": 2.0}]}
    assert parse_objective("joint_rms_rad").value(m, 0.0)[0] == pytest.approx(0.2)
    assert parse_objective("2*joint_rms_rad[j2] + disturbances[0].peak_m").value(m, 0.0)[0] == 2.6
    assert math.isnan(parse_objective("disturbances[1].peak_m").value(m, 0.0)[0])
    with pytest.raises(UnknownNameError, match="did you mean"):
        parse_objective("1000*whole_run.ee_position_rms")
    with pytest.raises(ConfigError):
        parse_objective("x*ee_position_rms_m")


def test_the_effort_is_the_feedback_torque_rate() -> None:
    t = np.linspace(0, 1, 11)
    tau = np.stack([np.stack([t, 2 * t], axis=1)])  # (1, 11, 2)
    rate = feedback_torque_rate_rms(tau + 5.0, np.full_like(tau, 5.0), np.array([1.0, 2.0]), 0.1)
    np.testing.assert_allclose(rate, [1.0])  # both joints change at 1 limit per second


def test_a_batch_with_several_anti_windup_modes_equals_one_loop_per_mode(circle_plan: Any) -> None:
    plan = circle_plan
    modes = ["back_calculation", "clamp", "clamp", "none", "conditional"]
    taus = np.array([0.0, 0.001, 0.0, 0.002, 0.0005])
    n = plan.chain.n
    gains = tuple(np.tile(g, (5, 1)) * np.linspace(0.5, 2, 5)[:, None] for g in
                  (plan.gains.kp, plan.gains.ki, plan.gains.kd))  # fmt: skip
    loop = ClosedLoop(loop_spec(plan), 5)
    loop.reset(plan.q0, np.zeros(5, np.int64), gains, filter_tau=taus, anti_windup=modes)
    together = loop.run(plan.setpoints).servo.tau
    for i, mode in enumerate(modes):
        one = ClosedLoop(loop_spec(plan), 1)
        g = tuple(x[i : i + 1] for x in gains)
        one.reset(plan.q0, np.zeros(1, np.int64), g, filter_tau=taus[i : i + 1], anti_windup=[mode])
        np.testing.assert_array_equal(one.run(plan.setpoints).servo.tau[0], together[i])
    assert together.shape[2] == n


def test_diverging_and_unstable_candidates_fail_with_their_reason(plants: Any) -> None:
    push = ["disturbance[0].force=[0.0,0.0,-100000.0]", "duration=2"]  # 100 kN on the tool
    plan = make_plan(load_scenario("disturbance_pulse", push))
    space = load_space(None, plants)
    soft = {f"j{i}.bandwidth_hz": 1.0 for i in range(1, 7)}  # 1 Hz, ζ = 0.4: it diverges
    ok = space.candidate(soft)
    evaluator = Evaluator([plan], [parse_objective(DEFAULT)], plants)
    from ikservo.sim.tuning.space import Candidate

    wild = Candidate(type(ok.gains)(ok.gains.kp * 1e4, ok.gains.ki, ok.gains.kd * 0), 0.0, "clamp")
    out = evaluator.evaluate([ok, wild]).outcomes
    assert "diverged at t =" in out[0].failure and "joint speed" in out[0].failure
    assert out[1].failure.startswith("predicted unstable: joint")
    assert out[0].values == ()


def test_a_study_writes_its_outputs_and_compares_three_servos(study_dir: Path) -> None:
    names = ["best_gains.toml", "pole_placement_gains.toml", "manual_gains.toml", "top_trials.csv",
             "failed_trials.csv", "manual_tuning.csv", "summary.json", "history.png",
             "importances.png", "step_response.png", "study.journal"]  # fmt: skip
    for name in names:
        assert (study_dir / name).stat().st_size > 0, name
    import json

    summary = json.loads((study_dir / "summary.json").read_text())
    assert set(summary["candidates"]) == {"tuned", "pole_placement", "manual"}
    assert summary["holdout"] == "figure_eight" and summary["trials"]["complete"] >= 1
    for row in summary["candidates"].values():
        assert row["objective"] is not None or row["failure"]
        assert row["holdout"] is not None or row["holdout_failure"]
    rows = (study_dir / "top_trials.csv").read_text().splitlines()
    assert (
        rows[0].startswith("trial,objective_0,") and len(rows) == summary["trials"]["complete"] + 1
    )


def test_best_gains_round_trip_through_ikservo_run(study_dir: Path, tmp_path: Path) -> None:
    import json

    summary = json.loads((study_dir / "summary.json").read_text())
    best = summary["candidates"]["tuned"]
    f = study_dir / "best_gains.toml"
    table = tomllib.loads(f.read_text())
    command = next(line for line in f.read_text().splitlines() if "ikservo run" in line).split()
    sets = [command[i + 1] for i, a in enumerate(command) if a == "--set"]
    assert sets == SHORT  # the study's own overrides: the file carries the whole servo
    assert table["servo"]["anti_windup"] == best["anti_windup"]
    run = sim.run_scenario("circle", sets, gains=f)
    plan = run.data.plan
    assert (plan.servo.filter_tau, plan.servo.anti_windup.value) == (
        best["filter_tau_s"],
        best["anti_windup"],
    )  # the tuned filter and anti-windup reached the run, not only the gains
    m = run.metrics
    servo = run.data.servo
    limit, dt = plan.servo.torque_limit, plan.timeline.rates.servo_dt
    effort = feedback_torque_rate_rms(servo.tau, servo.ff, limit, dt)
    value, _ = parse_objective(summary["objectives"][0]).value(m, float(effort[0]))
    assert value == pytest.approx(best["objective"][0], rel=1e-6)  # circle: no noise, seeds agree
    study = optuna.load_study(
        study_name=summary["study"],
        storage=optuna.storages.JournalStorage(
            JournalFileBackend(str(study_dir / "study.journal"))
        ),
    )
    assert study.trials[summary["best_trial"]].value == pytest.approx(value, rel=1e-6)
    flags = [x for s in sets for x in ("--set", s)]
    folder = tmp_path / "run"  # not into the tuning folder: refused there
    code = main(["run", "circle", "--gains", str(f), *flags, "--no-record", "--out", str(folder)])
    assert code == 0


def test_continuing_with_another_space_is_refused(
    study_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    space = tmp_path / "space.toml"
    space.write_text("damping = [0.5, 1.0]\n")
    code = main(["tune", "circle", "--trials", "2", "--out", str(study_dir), "--space", str(space),
                 "--set", SHORT[0]])  # fmt: skip
    assert code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "another space" in line and "--study" in line
    code = main(["tune", "circle", "--trials", "2", "--out", str(study_dir), "--set", "duration=2"])
    assert code == 2 and "another scenarios" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--sampler", "bayes"], "invalid choice"),
        (["--batch", "0"], "--batch"),
        (["--timeout", "-1"], "--timeout"),
        (["--objective", "ee"], "unknown figure"),
        (["--storage", "mysql://x"], "--storage"),
        (["--holdout", "circle"], "held-out"),
    ],
)
def test_bad_options_exit_2_with_one_line(
    tmp_path: Path, argv: list[str], match: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) if match == "invalid choice" else contextlib.nullcontext():
        code = main(["tune", "circle", "--trials", "1", "--out", str(tmp_path / "o"), *argv,
                     "--set", SHORT[0]])  # fmt: skip
        assert code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert match in line


@pytest.mark.parametrize("record", ["all", "best"])
def test_recordings_are_written_per_trial_and_read_back(tmp_path: Path, record: str) -> None:
    from rerun.chunk import RrdReader

    out = tmp_path / record
    result = sim.tune(["circle"], 4, batch=2, out=out, overrides=SHORT, seed=1, record=record,
                      say=lambda s: None)  # fmt: skip
    files = sorted((out / "recordings").glob("trial_*_circle.rrd"))
    numbers = {int(f.name.split("_")[1]) for f in files}
    if record == "all":
        assert numbers == {0, 1, 2, 3}
    else:
        assert numbers == {result.study.best_trial.number}
    entities = {str(c.entity_path) for c in RrdReader(files[0]).stream().to_chunks()}
    assert {"/ee/position_error", "/meta/metrics"} <= entities


def test_a_lock_a_killed_worker_released_halfway_is_the_folders_own(
    study_dir: Path, tmp_path: Path
) -> None:
    """Optuna releases the journal lock by a rename then an unlink; a kill between leaves one."""
    from ikservo.sim.tuning import folder
    from ikservo.sim.tuning.storage import JOURNAL_LOCK, storage_files

    copy = tmp_path / "copy"
    shutil.copytree(study_dir, copy, symlinks=True)
    leftover = copy / f"{JOURNAL_LOCK}01d7ad54-09a1-4e12-9a82-01ebea6d2c35.rename"
    leftover.symlink_to(copy / "study.journal")
    assert not folder.check(copy, "--out DIR", storage_files(None, copy)).new
    (copy / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match=r"not the tuning folder's \(notes.txt\)"):
        folder.check(copy, "--out DIR", storage_files(None, copy))
