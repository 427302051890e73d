"""``ikservo inspect`` and ``ikservo report`` from the file alone: JSON-safe summaries, windows,
and figures that name their run and window, scale to their data and keep their labels apart."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

import matplotlib.pyplot as plt
import numpy as np
import pytest

from ikservo.sim import report
from ikservo.sim.cli.main import main
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.recording import LIMITS_SHOWN_FROM, Recorded, read
from ikservo.sim.scenario.scenario import load_scenario
from tests.sim.cases import KICK


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Run folders of a short circle and of the disturbance pulse (held pose, then a push)."""
    out = {}
    for name, overrides in (("circle", ["trajectory.duration=2.0"]), ("disturbance_pulse", [])):
        folder = tmp_path_factory.mktemp("report") / name
        assert (
            main(["run", name, "--out", str(folder), *(a for o in overrides for a in ("--set", o))])
            == 0
        )
        out[name] = folder
    return out


def _refuse(constant: str) -> None:
    raise AssertionError(f"bare {constant} in the JSON")


def test_inspect_json_and_table(runs: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    rrd = runs["circle"] / "recording.rrd"
    assert main(["inspect", str(rrd), "--json"]) == 0
    s = json.loads(capsys.readouterr().out, parse_constant=_refuse)
    assert [r["joint"] for r in s["joints"]] == ["j1", "j2", "j3", "j4", "j5", "j6"]
    assert s["scenario"] == "circle" and s["seed"] == 0
    assert main(["inspect", str(rrd)]) == 0
    table = capsys.readouterr().out
    assert "err RMS" in table and "path window 1.00 to 3.50 s" in table
    assert main(["inspect", str(runs["circle"] / "nope.rrd")]) == 2
    assert "no such recording" in capsys.readouterr().err


def test_the_summary_says_its_windows_and_matches_the_metrics(runs: dict[str, Path]) -> None:
    rec = read(runs["circle"] / "recording.rrd")
    metrics = json.loads((runs["circle"] / "metrics.json").read_text())
    s = report.summary(rec)
    timeline = make_plan(load_scenario("circle", ["trajectory.duration=2.0"])).timeline
    assert s["window"] == {"start_s": timeline.tracking.start_s, "end_s": timeline.tracking.end_s}
    assert s["whole_run"]["window"] == {"start_s": 0.0, "end_s": timeline.whole_run.end_s}
    windows = (
        timeline.approach,
        timeline.path,
        timeline.hold,
        timeline.tracking,
        timeline.whole_run,
    )
    stored = rec.timeline["windows"]  # meta/timeline: the plan's own windows
    assert stored == {w.name: {"start_s": w.start_s, "end_s": w.end_s} for w in windows}
    assert rec.timeline["rates"]["servo_dt_s"] == timeline.rates.servo_dt
    assert s["ee_position_rms_m"] == pytest.approx(metrics["ee_position_rms_m"], rel=1e-9)
    for row, rms in zip(s["joints"], metrics["joint_rms_rad"], strict=True):
        assert row["error_rms_rad"] == pytest.approx(rms, rel=1e-9)
    position = rec.series["/ee/position_error"][:, 0]  # the whole run: every tick
    assert s["whole_run"]["ee_position_max_m"] == pytest.approx(np.max(position), rel=1e-12)
    whole = s["whole_run"]["joints"][1]["error_rms_rad"]
    assert whole == pytest.approx(np.sqrt(np.mean(rec.series["/joints/j2/error"][:, 0] ** 2)))
    assert s["joints"][0]["kp"] > 0 and s["joints"][0]["saturation_fraction"] == 0.0


def test_the_summary_is_json_safe_where_figures_do_not_exist(runs: dict[str, Path]) -> None:
    """A joint whose error never was measured, NaN and inf metrics: null, never bare NaN."""
    rec = read(runs["circle"] / "recording.rrd")
    series = dict(rec.series)
    series["/joints/j3/error"] = np.full_like(series["/joints/j3/error"], np.nan)
    broken = replace(rec, series=series, metrics=rec.metrics | {"x": float("nan"), "y": [np.inf]})
    s = report.summary(broken)
    text = json.dumps(s, allow_nan=False)  # raises on NaN or inf
    assert s["joints"][2]["error_rms_rad"] is None and s["joints"][2]["error_max_rad"] is None
    assert s["metrics"]["x"] is None and s["metrics"]["y"] == [None]
    assert "n/a" in report.format_summary(json.loads(text))


def test_the_unit_fits_the_data() -> None:
    assert report.scaled(np.array([0.0, 2e-6]), "m") == (1e6, "µm")
    assert report.scaled(np.array([-5.3e-3, np.nan]), "m") == (1e3, "mm")
    assert report.scaled(np.array([0.3]), "m") == (1e3, "mm")  # 300 mm
    assert report.scaled(np.array([1.7]), "rad") == (1.0, "rad")
    assert report.scaled(np.array([np.nan]), "rad") == (1.0, "rad")


def _texts(fig: Any) -> str:
    return " ".join([fig.texts[0].get_text()] if fig.texts else []) + " ".join(
        ax.get_title() for ax in fig.axes
    )


def _overlap(labels: list[Any], renderer: Any) -> bool:
    """Whether any two of an axis's (drawn) tick labels overlap."""
    boxes = [t.get_window_extent(renderer) for t in labels if t.get_visible() and t.get_text()]
    return any(a.overlaps(b) for k, a in enumerate(boxes) for b in boxes[k + 1 :])


def test_the_overlap_check_sees_labels_that_run_together() -> None:
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0.600001, 0.600009], [0, 1])
    ax.set_xticks(np.linspace(0.600001, 0.600009, 9))
    ax.ticklabel_format(useOffset=False)
    fig.canvas.draw()
    assert _overlap(ax.get_xticklabels(), cast(Any, fig.canvas).get_renderer())
    plt.close(fig)


@pytest.mark.parametrize("name", ["circle", "disturbance_pulse"])
def test_every_figure_names_its_run_and_window(runs: dict[str, Path], name: str) -> None:
    rec = read(runs[name] / "recording.rrd")
    figs = report.figures(rec)
    try:
        assert list(figs) == ["ee_error", "joint_error", "torques", "torque_terms", "path"]
        for stem, fig in figs.items():
            text = _texts(fig)
            assert f"{name}, seed 0" in text, stem
            assert ("whole run 0.00 to" if stem != "path" else "path window 1.00 to") in text
            fig.canvas.draw()
            renderer = fig.canvas.get_renderer()
            for ax in fig.axes:  # tick labels that do not run together
                assert not _overlap(ax.get_xticklabels(), renderer), (stem, "x")
                assert not _overlap(ax.get_yticklabels(), renderer), (stem, "y")
                assert len([t for t in ax.get_yticklabels() if t.get_text()]) >= 3, stem
        unit = figs["ee_error"].axes[0].get_ylabel()
        assert (
            unit
            == {"circle": "position error [µm]", "disturbance_pulse": "position error [mm]"}[name]
        )
        for ax, j in zip(figs["joint_error"].axes, report._joints(rec), strict=True):
            unit = report.scaled(rec.series[f"/joints/{j}/error"][:, 0], "rad")[1]
            assert ax.get_ylabel() == f"{j} [{unit}]"  # each in the unit its size calls for
        _check_torques(rec, figs["torques"], figs["torque_terms"])
    finally:
        for fig in figs.values():
            plt.close(fig)


def _check_torques(rec: Recorded, torques: Any, terms: Any) -> None:
    """Scaled to the torque; limits dashed, drawn on the scale only when the torque nears them."""
    for ax, j in zip(torques.axes, [f"j{k}" for k in range(1, 7)], strict=True):
        tau = rec.series[f"/joints/{j}/torque"][:, 0]
        limit = float(np.nanmax(rec.series[f"/joints/{j}/torque_limits"][:, 0]))
        peak, (low, high) = np.max(np.abs(tau)), ax.get_ylim()
        near = peak >= LIMITS_SHOWN_FROM * limit
        reach = limit if near else peak
        factor, unit = report.scaled(np.array([reach]), "N·m")
        assert ax.get_ylabel() == f"{j} [{unit}]"
        dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
        drawn = sorted(line.get_ydata()[0] / factor for line in dashed)
        assert drawn == pytest.approx([-limit, limit])
        assert high == pytest.approx(1.15 * reach * factor) and low == -high
    worst = report.worst_joint(rec)
    rms = [r["error_rms_rad"] for r in report.summary(rec)["joints"]]
    assert worst == f"j{int(np.argmax(rms)) + 1}" and terms.axes[0].get_title().count(worst) >= 2
    labels = [line.get_label() for ax in terms.axes for line in ax.get_lines()]
    assert labels == ["torque", "feedforward", "P", "I", "D"]
    split = rec.series[f"/joints/{worst}/torque"]
    factor, unit = report.scaled(split[:, 1:4], "N·m")
    assert terms.axes[1].get_ylabel() == f"[{unit}]"
    drawn = terms.axes[1].get_lines()[0].get_ydata()
    np.testing.assert_allclose(drawn / factor, split[:, 1], rtol=1e-12)  # P, as recorded


def test_report_writes_every_png(runs: dict[str, Path]) -> None:
    assert main(["report", str(runs["disturbance_pulse"])]) == 0
    pngs = sorted(p.name for p in (runs["disturbance_pulse"] / "report").iterdir())
    assert pngs == [
        "ee_error.png",
        "joint_error.png",
        "path.png",
        "torque_terms.png",
        "torques.png",
    ]


def test_a_held_pose_is_drawn_as_a_point_about_which_the_tool_moves(runs: dict[str, Path]) -> None:
    rec = read(runs["disturbance_pulse"] / "recording.rrd")
    fig = report.figures(rec)["path"]
    try:
        desired, actual = fig.axes[0].get_lines()[:2]
        assert desired.get_marker() == "x" and desired.get_linestyle() == "None"
        assert fig.axes[1].get_xlabel() == "x - 0.600 m [mm]"  # about the pose, in mm
        assert np.ptp(actual.get_xdata()) > 1.0  # the push moves the tool by millimetres
    finally:
        plt.close("all")


def test_a_diverged_run_is_summarized_with_nulls(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "diverged"
    overrides = ["--set", KICK, "--set", "duration=1.2"]
    assert main(["run", "circle", "--out", str(out), *overrides]) == 1
    capsys.readouterr()
    assert main(["inspect", str(out / "recording.rrd"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out, parse_constant=_refuse)
    assert s["metrics"]["diverged"] is True
    assert main(["report", str(out)]) == 0
    assert len(list((out / "report").glob("*.png"))) == 5
