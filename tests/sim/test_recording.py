"""Recordings read back from the file alone: content against the metrics, inspect and report."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sim.cli import main
from sim.recording import matrix_to_xyzw, read, xyzw
from sim.report import summary
from sim.trajectory import rpy_pose


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rec") / "circle"
    assert main(["run", "circle", "--out", str(out), "--set", "trajectory.duration=2.0"]) == 0
    return out


def test_recording_matches_the_metrics(run_dir: Path) -> None:
    metrics = json.loads((run_dir / "metrics.json").read_text())
    rec = read(run_dir / "recording.rrd")
    assert rec.recording_id == metrics["recording_id"]
    assert rec.metrics["ee_position_rms_m"] == metrics["ee_position_rms_m"]
    assert "[trajectory]" in rec.scenario and rec.versions.startswith("ikservo ")
    assert np.allclose(np.diff(rec.t), 1e-3)
    s = summary(rec)
    assert s["ee_position_rms_m"] == pytest.approx(metrics["ee_position_rms_m"], rel=1e-9)
    for row, rms, sat in zip(
        s["joints"], metrics["joint_rms_rad"], metrics["saturation_fraction"], strict=True
    ):
        assert row["error_rms_rad"] == pytest.approx(rms, rel=1e-9)
        assert row["saturation_fraction"] == pytest.approx(sat, abs=1e-12)
    expected = {"/ee/position_error", "/ee/orientation_error", "/ik/damping", "/ik/manipulability"}
    for j in ("j1", "j6"):
        expected |= {
            f"/joints/{j}/{k}"
            for k in ("position", "error", "torque", "torque_limits", "saturated", "gains")
        }
    assert expected <= set(rec.series)
    assert (
        rec.series["/joints/j2/torque"].shape[1] == 5  # torque, P, I, D, feedforward
        and rec.series["/joints/j2/torque_limits"].shape[1] == 2
    )
    assert rec.paths["desired_path"].shape[1] == 3 and len(rec.paths["actual_path"]) > 100


def test_inspect_and_report(run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", str(run_dir / "recording.rrd"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert [r["joint"] for r in s["joints"]] == ["j1", "j2", "j3", "j4", "j5", "j6"]
    assert main(["inspect", str(run_dir / "recording.rrd")]) == 0
    assert "err RMS" in capsys.readouterr().out
    assert main(["report", str(run_dir)]) == 0
    pngs = sorted(p.name for p in (run_dir / "report").iterdir())
    assert pngs == ["ee_error.png", "joint_error.png", "path.png", "torques.png"]
    assert main(["inspect", str(run_dir / "nope.rrd")]) == 2
    assert "no such recording" in capsys.readouterr().err


def test_quaternion_orders() -> None:
    np.testing.assert_array_equal(xyzw(np.array([1.0, 2.0, 3.0, 4.0])), [2.0, 3.0, 4.0, 1.0])
    R = np.array([rpy_pose(0, 0, 0, *a)[:3, :3] for a in ([0.1, 0.2, 0.3], [3.0, -0.5, 1.0])])
    q = matrix_to_xyzw(R)
    for Ri, (x, y, z, w) in zip(R, q, strict=True):  # rebuild R from the quaternion
        back = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])  # fmt: skip
        np.testing.assert_allclose(back, Ri, atol=1e-12)


def test_step_mean_counts_a_sparse_flag_over_every_tick() -> None:
    from sim.report import _step_mean

    t = np.arange(10.0)
    flag = np.full(10, np.nan)
    flag[[0, 3, 4, 8, 9]] = [0.0, 0.0, 1.0, 1.0, 0.0]  # 0 until 3, 1 from 4 to 8, 0 at 9
    assert _step_mean(t, flag) == pytest.approx(5 / 10)
