"""The ikservo console script: help, version, ``run`` and ``list``, one-line errors with exit 2."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

from ikservo.sim import recording
from ikservo.sim.cli.main import main
from ikservo.sim.loop import planned as loop
from ikservo.sim.metrics import compute as metrics
from ikservo.sim.planning import plan
from tests.sim.cases import KICK, SHORT_FLAGS


def test_help_and_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_help:
        main(["--help"])
    assert exit_help.value.code == 0
    out = capsys.readouterr().out
    assert all(c in out for c in ("run", "list", "ik", "gains", "inspect", "report"))
    with pytest.raises(SystemExit) as exit_version:
        main(["--version"])
    assert exit_version.value.code == 0
    assert capsys.readouterr().out.startswith("ikservo ")


def test_run_writes_metrics_recording_and_resolved_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    argv = ["run", "payload_step", "--out", str(out), "--set", "duration=2.0", "--json"]
    assert main(argv) == 0
    printed = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == [
        "ikservo-run.json",
        "metrics.json",
        "recording.rrd",
        "scenario.toml",
    ]
    stored = json.loads((out / "metrics.json").read_text())
    assert printed == stored
    required = ["ee_position_rms_m", "ee_position_max_m", "ee_orientation_rms_rad", "joint_rms_rad"]
    required += ["saturation_fraction", "ik_failures", "realtime_factor", "recording_id"]
    assert set(required) <= set(stored)
    assert "duration = 2.0" in (out / "scenario.toml").read_text()
    # the resolved scenario runs again to the same metrics
    again = tmp_path / "again"
    assert main(["run", str(out / "scenario.toml"), "--out", str(again), "--json"]) == 0
    second = json.loads(capsys.readouterr().out)
    for key in ("ee_position_rms_m", "joint_rms_rad", "saturation_fraction"):
        assert second[key] == stored[key]


def test_seeds_write_one_recording_per_simulation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "seeds"
    argv = ["run", "disturbance_pulse", "--out", str(out), "--seeds", "2", "--set", "duration=1.6"]
    assert main(argv) == 0
    assert "recording.rrd" in capsys.readouterr().out
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "ikservo-run.json",
        "metrics.json",
        "recording.rrd",
        "recording_seed1.rrd",
        "scenario.toml",
    ]
    metrics = json.loads((out / "metrics.json").read_text())
    assert [r["seed"] for r in metrics["runs"]] == [0, 1]
    assert len({r["recording_id"] for r in metrics["runs"]}) == 2


def test_a_viewer_that_is_not_there_only_warns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as probe:  # a port nothing listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    argv = ["run", "circle", "--out", str(tmp_path / "c"), "--set", "duration=1.5"]
    assert main([*argv, "--connect", url]) == 0
    assert f"not streaming to {url}: nothing listens" in capsys.readouterr().err
    assert (tmp_path / "c" / "recording.rrd").stat().st_size > 0


def test_divergence_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["run", "circle", "--out", str(tmp_path / "d"), "--set", KICK, "--set", "duration=1.2"]
    assert main(argv) == 1
    assert "joint speed" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "circel"], "did you mean 'circle'"),
        (["run", "circle", "--set", "trajectory.raduis=1"], "trajectory.raduis: unknown key"),
        (["run", "circle", "--set", "rates.ik_dt=0.0015"], "rates.ik_dt"),
        (["run", "circle", "--set", "nonsense"], "expected key=value"),
        (["run", "circle", "--seeds", "0"], "--seeds"),
        (["run", "circle", "--connect", "localhost:9876"], "not a Rerun gRPC URL"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    out = tmp_path / "never"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_list(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {"circle", "planar_2r"} <= {r["name"] for r in rows}
    assert all(r["description"] for r in rows)
    assert main(["list"]) == 0
    assert "circle" in capsys.readouterr().out


def test_bad_flag_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_bad:
        main(["run", "circle", "--seeds", "abc"])
    assert exit_bad.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_out_that_holds_other_files_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "thesis.tex").write_text("precious")
    assert main(["run", "payload_step", "--out", str(tmp_path)]) == 2
    assert "not an ikservo run" in capsys.readouterr().err
    assert (tmp_path / "thesis.tex").read_text() == "precious"


def test_each_run_gets_a_new_folder_and_latest_points_at_the_newest(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["run", "circle", *SHORT_FLAGS]) == 0
    first = capsys.readouterr().out
    smaller = ["--set", "trajectory.radius=0.05", "--no-record"]
    assert main(["run", "circle", *SHORT_FLAGS, *smaller]) == 0
    second = capsys.readouterr().out
    folders = sorted(p for p in (tmp_path / "runs" / "circle").iterdir() if p.name != "latest")
    assert len(folders) == 2 and all(
        re.fullmatch(r"\d{8}T\d{6}Z-[0-9a-f]{8}", p.name) for p in folders
    )
    latest = tmp_path / "runs" / "circle" / "latest"
    newest = json.loads((latest / "metrics.json").read_text())
    assert latest.is_symlink() and "; runs/circle/latest points at it" in second
    assert "radius = 0.05" in (latest / "scenario.toml").read_text()
    (earlier,) = [p for p in folders if p.name != os.readlink(latest)]
    assert f"wrote runs/circle/{earlier.name}/" in first
    assert (earlier / "recording.rrd").is_file()  # untouched
    assert json.loads((earlier / "metrics.json").read_text())["run_id"] != newest["run_id"]
    assert newest["run_id"] == json.loads((latest / "ikservo-run.json").read_text())["run_id"]


def test_no_record_writes_no_recording(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "plain"
    assert main(["run", "circle", *SHORT_FLAGS, "--out", str(out), "--no-record", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == [
        "ikservo-run.json",
        "metrics.json",
        "scenario.toml",
    ]
    assert m["recording_id"] is None and m["recording"] is None and m["recording_seconds"] == 0


@pytest.mark.parametrize(
    ("where", "message"),
    [
        ("afile/run", "afile is a file, not a folder"),
        ("afile", "is a file"),
        ("alink", "is a symbolic link"),
        ("locked/run", "cannot write in"),
    ],
)
def test_out_that_cannot_hold_a_run_is_refused_before_simulating(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    where: str,
    message: str,
) -> None:
    (tmp_path / "afile").write_text("mine")
    (tmp_path / "real").mkdir()
    (tmp_path / "alink").symlink_to(tmp_path / "real")
    (tmp_path / "locked").mkdir()
    (tmp_path / "locked").chmod(0o555)
    real_access = os.access
    monkeypatch.setattr(  # root ignores mode bits: answer as a read-only mount does
        os, "access", lambda p, m: Path(p).name != "locked" and real_access(p, m)
    )

    def simulate(*args: object, **kwargs: object) -> None:
        raise AssertionError("simulated before the output was checked")

    monkeypatch.setattr(loop, "run", simulate)
    monkeypatch.setattr(plan, "make_plan", simulate)
    before = sorted(tmp_path.rglob("*"))
    assert main(["run", "circle", "--out", str(tmp_path / where)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ikservo: error: --out {tmp_path / where}") and message in err
    assert err.count("\n") == 1 and sorted(tmp_path.rglob("*")) == before
    (tmp_path / "locked").chmod(0o755)


def test_out_replaces_an_earlier_run_with_its_report_but_never_a_users_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    argv = ["run", "circle", *SHORT_FLAGS, "--out", str(out), "--json"]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)["run_id"]
    assert main(["report", str(out)]) == 0  # its PNGs join the run's manifest
    assert "ee_error.png" in capsys.readouterr().out
    assert main(argv) == 0
    second = json.loads(capsys.readouterr().out)["run_id"]
    assert second != first and not (out / "report").exists()
    for mine in ("recording_my_talk.rrd", "report/my_notes.txt"):
        (out / mine).parent.mkdir(exist_ok=True)
        (out / mine).write_text("mine")
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert mine in err and err.count("\n") == 1
        assert (out / mine).read_text() == "mine"
        assert json.loads((out / "metrics.json").read_text())["run_id"] == second
        (out / mine).unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporaries left


def test_metrics_warnings_go_to_stderr(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    real = metrics.compute

    def warned(*args: Any, **kwargs: Any) -> list[dict[str, Any]]:
        return [
            m | {"warnings": ["torque saturates 97 % of the time on j2"]}
            for m in real(*args, **kwargs)
        ]

    monkeypatch.setattr(metrics, "compute", warned)
    assert main(["run", "circle", *SHORT_FLAGS, "--no-record", "--out", str(tmp_path / "w")]) == 0
    assert "ikservo: warning: torque saturates 97 % of the time on j2\n" in capsys.readouterr().err


def test_designed_gains_flow_into_a_run_and_its_records(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gains_file = tmp_path / "gains.toml"
    design = ["gains", "design", "puma560", "--bandwidth", "4", "--damping", "0.9"]
    assert main([*design, "--out", str(gains_file)]) == 0
    assert "pole placement" in capsys.readouterr().out
    designed = tomllib.loads(gains_file.read_text())["servo"]["gains"]
    out = tmp_path / "run"
    argv = ["run", "circle", *SHORT_FLAGS, "--gains", str(gains_file), "--out", str(out), "--json"]
    assert main(argv) == 0
    used = json.loads(capsys.readouterr().out)["gains"]
    resolved = tomllib.loads((out / "scenario.toml").read_text())["servo"]
    assert "design" not in resolved
    for k in ("kp", "ki", "kd"):
        assert used[k] == pytest.approx(designed[k], rel=1e-9)
        assert resolved["gains"][k] == pytest.approx(designed[k], rel=1e-9)
    stored = recording.read(out / "recording.rrd").metrics["gains"]
    assert stored == used


def test_unset_removes_a_table_so_that_set_can_give_gains(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gains = [
        f"servo.gains.{k}=[{', '.join([v] * 6)}]"
        for k, v in (("kp", "2e3"), ("ki", "0"), ("kd", "1e2"))
    ]
    argv = ["run", "circle", *SHORT_FLAGS, "--unset", "servo.design", "--no-record", "--json"]
    argv += [f"--set={g}" for g in gains] + ["--out", str(tmp_path / "u")]
    assert main(argv) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["gains"] == {"kp": [2000.0] * 6, "ki": [0.0] * 6, "kd": [100.0] * 6}


_KILLED_RUN = """
import os, signal, sys
from ikservo.sim.runs import output
def kill(step):
    if step == "aside":  # the earlier run renamed aside, the new one not yet in place
        os.kill(os.getpid(), signal.SIGKILL)
output._checkpoint = kill
from ikservo.sim.cli.main import main
main(sys.argv[1:])
"""


def test_a_run_killed_while_replacing_is_recovered_by_the_next_and_said(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    argv = ["run", "circle", *SHORT_FLAGS, "--out", str(out), "--no-record"]
    assert main(argv) == 0
    capsys.readouterr()
    killed = subprocess.run([sys.executable, "-c", _KILLED_RUN, *argv], capture_output=True)
    assert killed.returncode == -9 and not out.exists()
    assert main([*argv, "--json"]) == 0
    notes = capsys.readouterr().err.splitlines()
    assert [n.split(" ")[1] for n in notes] == ["recovered", "removed"], notes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert (out / "ikservo-run.json").is_file()
