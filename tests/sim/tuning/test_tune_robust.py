"""The default objective's robustness: noise seeds shared by every trial, the loops' margins as
constraints, the best chosen on the held-out scenario, its terms kept; the options checked early."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import control
import numpy as np
import optuna
import pytest

from ikservo import sim
from ikservo.controllers.design import loops
from ikservo.controllers.gains import PIDGains
from ikservo.controllers.placement import JointPlant, joint_plants, place_gains
from ikservo.sim.cli.main import main
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import load_scenario
from ikservo.sim.tuning.drawing import history_axes
from ikservo.sim.tuning.evaluate import Evaluator, Outcome
from ikservo.sim.tuning.margins import CAP, MarginLimits, loop_margins
from ikservo.sim.tuning.objective import DEFAULT, feedback_torque_rate_rms, parse_objective
from ikservo.sim.tuning.space import Candidate

NOISY = ["duration=1.7"]  # disturbance_pulse: sensor noise, the push at 1.5 s included


def _one(plant: JointPlant, kp: float, ki: float, kd: float, tau: float, hz: float | None) -> Any:
    g = PIDGains(np.array([kp]), np.array([ki]), np.array([kd]))
    return loop_margins([plant], Candidate(g, tau, "clamp", hz))[plant.joint]


def _gain_margin_by_eigenvalues(plant: JointPlant, kp: float, ki: float, kd: float, tau: float,
                                hz: float) -> float:  # fmt: skip
    """The least loop-gain change [dB], up or down, that puts a closed-loop pole outside |z| = 1."""
    L, _, _ = loops(plant, kp, ki, kd, tau, hz)
    A, B, C = (np.asarray(m) for m in (L.A, L.B, L.C))
    found = []
    for sign in (1.0, -1.0):
        for db in np.arange(0.0, 120.0, 0.01):
            k = 10 ** (sign * db / 20)
            if np.abs(np.linalg.eigvals(A - k * B @ C)).max() >= 1.0:
                found.append(db)
                break
    return min(found, default=CAP)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_margins_agree_with_the_closed_loop_and_python_control(seed: int) -> None:
    rng = np.random.default_rng(seed)
    plant = JointPlant("j", float(rng.uniform(0.05, 5)), float(rng.uniform(0, 10)), 1e-3)
    kp, ki, kd = place_gains(plant, float(rng.uniform(1, 30)), float(rng.uniform(0.4, 2.0)))
    tau, hz = float(rng.uniform(0, 0.002)), (20.0 if seed == 3 else None)
    gm, pm, _ = _one(plant, kp, ki, kd, tau, hz)
    truth = _gain_margin_by_eigenvalues(plant, kp, ki, kd, tau, hz or 0.0)
    assert gm == pytest.approx(truth, abs=0.05)  # [dB]
    L, _, _ = loops(plant, kp, ki, kd, tau, hz or 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its 'frd' fallback note
        _, pm_control, *_ = control.stability_margins(L)
    assert pm == pytest.approx(pm_control, abs=0.01)  # [deg]


def test_python_control_and_the_margins_agree_at_the_default_design() -> None:
    plant = JointPlant("j", 4.4, 9.5, 1e-3)
    kp, ki, kd = place_gains(plant, 5.0, 0.8)
    gm, pm, compliance = _one(plant, kp, ki, kd, 0.0, None)
    assert compliance == pytest.approx(0.0, abs=1e-9)  # the default design against itself
    L, _, _ = loops(plant, kp, ki, kd)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm_control, pm_control, *_ = control.stability_margins(L)
    assert gm == pytest.approx(abs(20 * np.log10(gm_control)), abs=0.05)
    assert pm == pytest.approx(pm_control, abs=0.01)
    limits = MarginLimits()
    assert (limits.min_gain_margin_db, limits.min_phase_margin_deg) == (6.0, 45.0)
    assert limits.max_compliance_db == 0.0
    assert limits.met({"j": [gm, pm, 0.0]}) and not limits.met({"j": [gm, 44.0, 0.0]})
    assert not limits.met({"j": [gm, pm, 0.5]})
    assert limits.violations({"j": [gm, pm, -3.0], "k": [5.0, 80.0, 2.0]}) == [1.0, 45.0 - pm, 2.0]


@pytest.mark.parametrize(("hz", "tau", "observer"), [(2.0, 0.0, None), (12.0, 0.001, None),
                                                     (8.0, 0.0, 15.0)])  # fmt: skip
def test_the_compliance_is_the_disturbance_response_peak_against_the_default_design(
    hz: float, tau: float, observer: float | None
) -> None:
    plant = JointPlant("j", 2.0, 3.0, 1e-3)
    kp, ki, kd = place_gains(plant, hz, 0.8)
    _, _, compliance = _one(plant, kp, ki, kd, tau, observer)
    omega = np.geomspace(1e-2, np.pi / plant.dt, 20000)

    def peak(kp: float, ki: float, kd: float, tau: float = 0.0, observer: float = 0.0) -> float:
        _, _, T_d = loops(plant, kp, ki, kd, tau, observer)
        return float(np.abs(control.frequency_response(T_d, omega).complex).max())

    ratio = peak(kp, ki, kd, tau=tau, observer=observer or 0.0) / peak(*place_gains(plant, 5, 0.8))
    assert compliance == pytest.approx(20 * np.log10(ratio), abs=0.05)  # [dB]
    assert (compliance > 0) == (hz < 5.0)  # softer below the default design's 5 Hz


def test_every_trial_meets_the_same_noise_and_scores_its_mean() -> None:
    plan = make_plan(load_scenario("disturbance_pulse", NOISY))
    plants = joint_plants(plan.nominal, plan.chain, plan.q0, plan.timeline.rates.servo_dt)
    objective = parse_objective(DEFAULT)
    c = Candidate(plan.gains, plan.servo.filter_tau, plan.servo.anti_windup.value)
    hot = Candidate(PIDGains(c.gains.kp * 2, c.gains.ki * 2, c.gains.kd), c.filter_tau, "clamp")
    evaluator = Evaluator([plan], [objective], plants, noise_seeds=3)
    batch = evaluator.evaluate([c, hot, c]).outcomes
    assert batch[0].values == batch[2].values  # the same servo twice: the same noise
    assert evaluator.evaluate([c]).outcomes[0].values == batch[0].values  # alone or in a batch
    per_seed = []
    for k in range(3):  # each seed as ikservo.run_scenario runs it, the noise seed pinned
        run = sim.run_scenario("disturbance_pulse", NOISY, noise_seed=k, record=False)
        servo, limit = run.data.servo, plan.servo.torque_limit
        effort = feedback_torque_rate_rms(servo.tau, servo.ff, limit, plan.timeline.rates.servo_dt)
        per_seed.append(objective.value(run.metrics, float(effort[0]))[0])
    assert len(set(per_seed)) == 3  # the seeds differ ...
    assert batch[0].values[0] == pytest.approx(np.mean(per_seed), rel=1e-12)  # ... and count alike
    terms = batch[0].terms
    assert set(terms) == {"whole_run.ee_position_rms_m", "saturation_fraction",
                          "feedback_torque_rate_rms"}  # fmt: skip
    weighted = sum(t.weight * terms[t.key] for t in objective.terms)
    assert weighted == pytest.approx(batch[0].values[0], rel=1e-12)
    assert set(batch[0].margins) == set(plan.chain.joint_names)


def test_a_scenario_without_noise_runs_once_per_candidate() -> None:
    plan = make_plan(load_scenario("circle", ["duration=1.5"]))
    plants = joint_plants(plan.nominal, plan.chain, plan.q0, plan.timeline.rates.servo_dt)
    c = Candidate(plan.gains, plan.servo.filter_tau, plan.servo.anti_windup.value)
    one, three = (
        Evaluator([plan], [parse_objective(DEFAULT)], plants, k).evaluate([c, c]) for k in (1, 3)
    )
    assert three.physics_steps == one.physics_steps  # every seed would give the same run
    assert three.outcomes[0].values == one.outcomes[0].values


@pytest.fixture(scope="module")
def robust_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("robust")
    sim.tune(["disturbance_pulse"], 8, batch=4, out=out, overrides=NOISY, seed=0,
             holdout="payload_step", say=lambda s: None)  # fmt: skip
    return out


def _study(folder: Path) -> optuna.Study:
    summary = json.loads((folder / "summary.json").read_text())
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(folder / "study.journal"))
    )
    return optuna.load_study(study_name=summary["study"], storage=storage)


def test_trials_keep_their_terms_and_margins_and_the_sampler_its_constraints(
    robust_study: Path,
) -> None:
    study = _study(robust_study)
    assert study.user_attrs["ikservo.robust"] == {
        "noise_seeds": 3, "min_gain_margin_db": 6.0, "min_phase_margin_deg": 45.0,
        "max_compliance_db": 0.0,
    }  # fmt: skip
    limits = MarginLimits()
    for t in study.get_trials(states=(optuna.trial.TrialState.COMPLETE,)):
        assert set(t.user_attrs["terms"]) >= {"whole_run.ee_position_rms_m"}
        margins = t.user_attrs["margins"]
        assert list(t.system_attrs["constraints"]) == limits.violations(margins)
    with (robust_study / "top_trials.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {"whole_run.ee_position_rms_m", "feedback_torque_rate_rms", "j2_gain_margin_db",
            "j2_phase_margin_deg", "j2_compliance_db", "margins_met"} <= set(rows[0])  # fmt: skip
    first = study.trials[int(rows[0]["trial"])]
    assert float(rows[0]["saturation_fraction"]) == first.user_attrs["terms"]["saturation_fraction"]


def test_the_best_is_chosen_on_the_held_out_scenario(robust_study: Path) -> None:
    summary = json.loads((robust_study / "summary.json").read_text())
    short = summary["shortlist"]
    assert summary["chosen_by"].startswith("held-out payload_step") and len(short) >= 2
    assert [r["objective"] for r in short] == sorted(r["objective"] for r in short)
    chosen = min(short, key=lambda r: r["holdout"][0])
    assert summary["best_trial"] == chosen["trial"]
    tuned = summary["candidates"]["tuned"]
    assert tuned["holdout"] == chosen["holdout"]
    assert MarginLimits().met(tuned["margins"])


def test_the_history_draws_the_baselines(robust_study: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    ax = history_axes(_study(robust_study), {"pole placement": 0.7, "manual": 6.8})
    lines = {line.get_label(): line.get_ydata()[0] for line in ax.lines}
    assert lines["pole placement"] == 0.7 and lines["manual"] == 6.8
    assert (robust_study / "history.png").stat().st_size > 0


def test_the_summary_outcomes_are_what_a_fresh_evaluation_gives(robust_study: Path) -> None:
    """The tuned servo's outcome comes from its trial, the baselines' from the study's store."""
    summary = json.loads((robust_study / "summary.json").read_text())
    study = _study(robust_study)
    assert set(study.user_attrs["ikservo.baseline_outcomes"]) == {"pole_placement", "manual"}
    plan = make_plan(load_scenario("disturbance_pulse", NOISY))
    plants = joint_plants(plan.nominal, plan.chain, plan.q0, plan.timeline.rates.servo_dt)
    rows = summary["candidates"]
    cands = [Candidate(PIDGains(**r["gains"]), r["filter_tau_s"], r["anti_windup"])
             for r in rows.values()]  # fmt: skip
    fresh = Evaluator([plan], [parse_objective(DEFAULT)], plants, summary["noise_seeds"])
    for row, outcome in zip(rows.values(), fresh.evaluate(cands).outcomes, strict=True):
        assert row["objective"] == list(outcome.values)  # bit for bit
        assert row["scenarios"] == outcome.per_scenario
        assert row["terms"] == outcome.terms
        assert row["margins"] == outcome.margins


def test_a_study_that_keeps_no_outcomes_gets_them_simulated_again(
    robust_study: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """As a study made before the outcomes were kept: the same summary, simulated afterwards."""
    from ikservo.sim.tuning import outputs
    from ikservo.sim.tuning import summary as summary_module

    compare = summary_module.compare

    def without(ctx: Any, holdout: Any) -> Any:
        ctx.baseline_outcomes = None
        return compare(ctx, holdout)

    monkeypatch.setattr(outputs, "compare", without)
    monkeypatch.setattr(Outcome, "of_trial", classmethod(lambda cls, t: None))
    sim.tune(["disturbance_pulse"], 8, batch=4, out=tmp_path / "old", overrides=NOISY, seed=0,
             holdout="payload_step", say=lambda s: None)  # fmt: skip
    again = json.loads((tmp_path / "old" / "summary.json").read_text())["candidates"]
    kept = json.loads((robust_study / "summary.json").read_text())["candidates"]
    assert again == kept
    assert (tmp_path / "old" / "history.png").stat().st_size > 0


def test_no_trial_meeting_the_margins_is_said(tmp_path: Path) -> None:
    out = tmp_path / "strict"
    result = sim.tune(["disturbance_pulse"], 4, batch=4, out=out, overrides=NOISY, seed=0,
                      min_phase_margin_deg=89.0, holdout="payload_step",
                      say=lambda s: None)  # fmt: skip
    assert "(none met the margins)" in result.summary["chosen_by"]
    assert result.summary["best_trial"] is not None


def test_continuing_with_other_noise_seeds_is_refused(
    robust_study: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["tune", "disturbance_pulse", "--trials", "1", "--out", str(robust_study),
                 "--set", NOISY[0], "--noise-seeds", "2"])  # fmt: skip
    assert code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "--noise-seeds" in line and "another robust" in line


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--trials", "-1"], "--trials: must be an integer >= 0, got -1"),
        (["--noise-seeds", "0"], "--noise-seeds: must be an integer >= 1"),
        (["--noise-seeds", "65"], "--noise-seeds: must be an integer 1 .. 64"),
        (["--min-gain-margin", "-1"], "--min-gain-margin: must be 0 .. 40 dB"),
        (["--min-phase-margin", "91"], "--min-phase-margin: must be 0 .. 90 degrees"),
        (["--max-compliance", "50"], "--max-compliance: must be -40 .. 40 dB"),
    ],
)
def test_bad_numbers_answer_before_the_heavy_imports(
    tmp_path: Path, argv: list[str], match: str
) -> None:
    out = tmp_path / "o"
    args = ["tune", "circle", "--out", str(out), *(["--trials", "1"] if "--trials" not in argv
                                                   else []), *argv]  # fmt: skip
    code = (
        "import sys\nfrom ikservo.sim.cli.main import main\n"
        f"code = main({args!r})\n"
        "print(code, sorted(m for m in ('optuna', 'mujoco', 'numba') if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split("\n")[0] == "2 []"  # exit 2, neither Optuna nor MuJoCo imported
    (line,) = done.stderr.strip().splitlines()
    assert match in line and not out.exists()
