"""benchmarks/learn.py's parts that need no torch: the goal set, the evaluation, the records.

The training itself (stable-baselines3, the ``rl`` extra) is not run here; importing the script
must not import torch, so CI runs these without the extra.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import ikservo  # noqa: F401  (registers the ids)
from benchmarks import learn
from benchmarks._learn_curve import (
    COLUMNS,
    CurvePoint,
    band,
    evaluate,
    goal_set,
    plot,
    read_csv,
    summary,
    write_csv,
)
from ikservo.sim.env import ENV_ID, FETCH_ID, POSE_ID

ROOT = Path(__file__).resolve().parents[2]


class TowardGoal:
    """A scripted policy: the ee_delta action that moves the tool straight at the goal.

    Args:
        env: the env (its largest tool move per step, its action size).
        gain: 0: stay at home.
    """

    def __init__(self, env: gym.Env[Any, Any], gain: float = 1.0) -> None:
        self.step_m = env.unwrapped.config.max_ee_step  # type: ignore[attr-defined]
        self.size, self.gain = env.action_space.shape[0], gain  # type: ignore[index]

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, None]:
        gap = observation["desired_goal"][:3] - observation["achieved_goal"][:3]
        action = np.zeros(self.size, np.float32)  # a pose task's rotation part: none
        action[:3] = np.clip(self.gain * gap / self.step_m, -1.0, 1.0)
        return action, None


class DropsOptions(gym.Wrapper[Any, Any, Any, Any]):
    """An env that ignores reset's options (what the issue found the env did)."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        return self.env.reset(seed=seed)


def test_the_goal_set_is_seeded_and_the_same_for_ids_with_one_region() -> None:
    goals = goal_set(FETCH_ID, 5)
    assert goals.shape == (5, 3)
    assert np.array_equal(goals, goal_set(FETCH_ID, 5))  # seeded
    assert np.array_equal(goals, goal_set(ENV_ID, 5))  # 1 cm and 5 cm: one region, one set
    assert len({tuple(g) for g in goals}) == 5
    pose = goal_set(POSE_ID, 3)
    assert pose.shape == (3, 7)
    assert np.allclose(np.linalg.norm(pose[:, 3:], axis=1), 1.0, atol=1e-12)  # unit quaternions


def test_evaluate_passes_each_goal_through_reset_options() -> None:
    env = gym.make(FETCH_ID)
    goals = goal_set(FETCH_ID, 3)
    rate, dist, angle = evaluate(TowardGoal(env), env, goals)
    assert rate == 1.0 and dist < 0.05 and math.isnan(angle)
    rate, dist, _ = evaluate(TowardGoal(env, gain=0.0), env, goals)  # stays at home
    home = env.reset(seed=0)[0]["achieved_goal"]
    assert rate == 0.0
    assert dist == pytest.approx(np.linalg.norm(goals - home, axis=1).mean(), abs=2e-3)
    with pytest.raises(RuntimeError, match="ignored options"):
        evaluate(TowardGoal(env), DropsOptions(gym.make(FETCH_ID)), goals)


def test_evaluate_reports_the_angle_of_pose_goals() -> None:
    env = gym.make(POSE_ID)
    goals = goal_set(POSE_ID, 2)
    rate, _, angle = evaluate(TowardGoal(env), env, goals)  # never turns the tool
    assert rate == 0.0 and 0.0 < angle <= 0.5 + 1e-9  # goal_rotation: at most 0.5 rad off


def _points() -> list[CurvePoint]:
    rng = np.random.default_rng(3)
    return [
        CurvePoint(FETCH_ID, seed, step, float(rng.uniform()), float(rng.uniform(0, 0.3)),
                   float("nan"), 10.0 * step / 1000 + seed)
        for seed in (0, 1, 2) for step in (0, 1000, 2000)
    ]  # fmt: skip


def test_the_csv_round_trips(tmp_path: Path) -> None:
    points = _points()
    path = tmp_path / "sub" / "curve.csv"
    write_csv(path, points)
    assert path.read_text().splitlines()[0] == ",".join(COLUMNS)
    back = read_csv(path)
    assert len(back) == len(points)
    for a, b in zip(back, points, strict=True):
        assert (a.env_id, a.seed, a.step) == (b.env_id, b.seed, b.step)
        assert a.success_rate == pytest.approx(b.success_rate, rel=1e-5)
        assert a.final_distance_m == pytest.approx(b.final_distance_m, rel=1e-5)
        assert math.isnan(a.final_angle_rad)


def test_band_and_summary_are_median_and_range_over_seeds(tmp_path: Path) -> None:
    points = _points()
    b = band(points, "success_rate")
    assert b.steps.tolist() == [0, 1000, 2000]
    last = sorted(p.success_rate for p in points if p.step == 2000)
    assert (b.median[-1], b.low[-1], b.high[-1]) == (last[1], last[0], last[2])
    partial = [*points, CurvePoint(FETCH_ID, 0, 3000, 1.0, 0.0, float("nan"), 40.0)]
    assert band(partial, "success_rate").steps.tolist() == [0, 1000, 2000]  # all seeds' steps
    text = summary(points, 2000)
    assert f"success {last[1]:.0%} median ({last[0]:.0%}-{last[2]:.0%} over seeds)" in text
    assert "seeds 0, 1, 2" in text and "angle" not in text
    png = tmp_path / "curve.png"
    plot(points, png, "test", 0.05)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["ikservo/NoSuch-v0"], "env_id: 'ikservo/NoSuch-v0' is not registered; allowed:"),
        ([FETCH_ID, "--steps", "0"], "--steps: 0 is not allowed; allowed: an integer >= 1"),
        ([FETCH_ID, "--steps", "100", "--eval-every", "200"], "--eval-every: 200 is more than"),
        ([FETCH_ID, "--seeds", "1", "1"], "--seeds: [1, 1] is not allowed; allowed: distinct"),
        ([FETCH_ID, "--name", "a/b"], "--name: 'a/b' is not allowed"),
        ([FETCH_ID, "--replot", "--out", "/nonexistent"], "--replot: /nonexistent/learn_"),
    ],
)
def test_bad_arguments_exit_2_with_one_line_naming_them(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        learn.read_plan(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in err


def test_the_plan_names_its_outputs_after_the_id() -> None:
    plan = learn.read_plan([POSE_ID, "--steps", "10", "--eval-every", "5", "--seeds", "4"])
    assert plan.csv == learn.DATA / "learn_PumaPoseReach-v0.csv"
    assert plan.png == learn.IMAGES / "learn_PumaPoseReach-v0.png"
    assert plan.seeds == (4,) and plan.threads == 1


def test_importing_the_script_imports_no_torch() -> None:
    heavy = "{'torch', 'stable_baselines3'}"
    code = f"import sys, benchmarks.learn; print(sorted({heavy} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True)  # fmt: skip
    assert out.stdout.strip() == "[]"
