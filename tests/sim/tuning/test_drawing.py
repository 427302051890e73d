"""The tuning run's PNGs drawn by child processes, and here when a child cannot draw them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import optuna
import pytest

from ikservo.sim.tuning import plots
from ikservo.sim.tuning.drawing import StepCurve, StepPicture, StudyPicture, draw


def _step() -> StepPicture:
    t = np.linspace(0.0, 0.5, 200)
    curve = StepCurve(t, 1 - np.exp(-t / 0.05), 1 - np.exp(-t / 0.06), 1.0, "j1 displacement [deg]")
    return StepPicture([curve, curve], ["j1", "j2"], "a step per joint")


def _history(n: int) -> StudyPicture:
    study = optuna.create_study()
    rng = np.random.default_rng(0)
    for _ in range(n):
        x = float(rng.uniform(-1, 1))
        study.add_trial(optuna.trial.create_trial(
            params={"x": x}, distributions={"x": optuna.distributions.FloatDistribution(-1, 1)},
            value=x * x + 0.1,
        ))  # fmt: skip
    return StudyPicture("history.png", list(study.directions), study.trials, {"baseline": 0.7})


def test_the_children_draw_and_this_process_does_not(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def here(*_: object) -> str:
        raise AssertionError("drawn in the parent")

    monkeypatch.setattr(plots.Drawer, "_draw_here", here)  # the parent's fallback
    with plots.Drawer(children=2) as drawer:
        drawer.draw(_step(), tmp_path)
        drawer.draw(_history(6), tmp_path)
        drawer.draw(StudyPicture("importances.png", [], [], {}), tmp_path)  # refused: left out
        written = drawer.finish()
    assert set(written) == {"step_response.png", "history.png"}
    for path in written.values():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["history.png", "step_response.png"]


def test_a_child_that_dies_leaves_its_pictures_to_this_process(tmp_path: Path) -> None:
    with plots.Drawer(children=1) as drawer:
        drawer.draw(_history(3), tmp_path)
        (child,) = drawer._children
        child.proc.kill()  # drawing, or not yet
        child.proc.wait()
        drawer.draw(_step(), tmp_path)
        written = drawer.finish()
    assert set(written) == {"step_response.png", "history.png"}


def test_without_children_this_process_draws(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refused(*_: object, **__: object) -> None:
        raise OSError("no processes")

    monkeypatch.setattr(subprocess, "Popen", refused)  # as plots calls it
    with plots.Drawer() as drawer:
        drawer.draw(_step(), tmp_path)
        assert set(drawer.finish()) == {"step_response.png"}


def test_a_picture_optuna_refuses_is_left_out(tmp_path: Path) -> None:
    refused = StudyPicture("importances.png", [], [], {})  # no objective: Optuna's ValueError
    assert draw(refused, tmp_path) is None
    assert list(tmp_path.iterdir()) == []  # not even its temporary file


def test_a_script_that_tunes_at_its_top_level_runs_once(tmp_path: Path) -> None:
    """The children do not run the caller's main script again (as spawned multiprocessing does)."""
    out = tmp_path / "study"
    script = tmp_path / "tune_me.py"
    script.write_text(
        "import ikservo\n"
        "print('script ran', flush=True)\n"
        f"ikservo.tune(['disturbance_pulse'], 4, batch=4, out={str(out)!r}, seed=0,\n"
        "             overrides=['duration=1.7'], say=lambda s: None)\n"
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True)
    assert done.stdout.count("script ran") == 1
    assert {"history.png", "importances.png", "step_response.png"} <= {
        p.name for p in out.iterdir()
    }
