"""The ikservo console script: help, version, ``run`` and ``list``, one-line errors with exit 2."""

from __future__ import annotations

import gc
import json
import os
import re
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import pytest

from sim import loop, metrics, plan, recording
from sim.cli import _collector_off, main
from tests.sim.cases import KICK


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


def test_the_collector_comes_back_on_with_nothing_young_to_walk() -> None:
    """A command runs with the collector off; after it, what it made is in the oldest generation.

    Left in the youngest, the first collection after the command walks it all (55-90 ms at the
    end of ``ikservo run circle``, which has imported about a million objects by then).
    """
    young: list[int] = []

    def count_young(phase: str, info: dict[str, int]) -> None:
        if phase == "start" and not young:
            young.append(len(gc.get_objects(generation=0)))

    threshold = gc.get_threshold()[0]
    gc.collect()
    gc.callbacks.append(count_young)
    try:
        with _collector_off():
            assert not gc.isenabled()
            kept: list[list[int]] = [[] for _ in range(20 * threshold)]  # a command's imports, say
        assert gc.isenabled()
        made: list[list[int]] = [[] for _ in range(2 * threshold)]  # the next collection comes
    finally:
        gc.callbacks.remove(count_young)
    assert kept and made and young and young[0] < 2 * threshold, young
    gc.disable()
    try:
        with _collector_off():
            pass
        assert not gc.isenabled()  # as it was before the command
    finally:
        gc.enable()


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


SHORT = ["--set", "duration=1.2"]  # the approach and a little of the path
PHASES = ("plan_seconds", "loop_seconds", "metrics_seconds", "recording_seconds")


def test_each_run_gets_a_new_folder_and_latest_points_at_the_newest(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["run", "circle", *SHORT]) == 0
    first = capsys.readouterr().out
    assert main(["run", "circle", *SHORT, "--set", "trajectory.radius=0.05", "--no-record"]) == 0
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
    assert main(["run", "circle", *SHORT, "--out", str(out), "--no-record", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == [
        "ikservo-run.json",
        "metrics.json",
        "scenario.toml",
    ]
    assert m["recording_id"] is None and m["recording"] is None and m["recording_seconds"] == 0


def test_timings_cover_the_command_and_every_simulation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["run", "disturbance_pulse", "--set", "duration=1.6", "--seeds", "2"]
    assert main([*argv, "--out", str(tmp_path / "t")]) == 0
    summary = capsys.readouterr().out
    m = json.loads((tmp_path / "t" / "metrics.json").read_text())
    assert m["simulations"] == 2 and all(m[k] > 0 for k in PHASES)
    assert m["total_seconds"] >= sum(m[k] for k in PHASES)
    simulated = 2 * m["simulated_seconds"]  # every simulation counts
    assert m["realtime_factor"] == pytest.approx(simulated / m["total_seconds"], rel=1e-12)
    assert m["loop_realtime_factor"] == pytest.approx(simulated / m["loop_seconds"], rel=1e-12)
    assert "wall_seconds" not in m and all("realtime_factor" not in r for r in m["runs"])
    line = next(x for x in summary.splitlines() if x.startswith("time: "))
    assert "2 simulations x 1.60 s = 3.20 s simulated in" in line
    assert all(f"{p} " in line for p in ("plan", "loop", "metrics", "recording"))
    assert "start-up, imports and the rest" in line
    assert "mean ± std over 2 seeds" in summary


def test_the_total_counts_from_the_process_start(tmp_path: Path) -> None:
    ikservo = Path(sys.executable).with_name("ikservo")
    argv = [str(ikservo), "run", "circle", *SHORT, "--no-record", "--json"]
    start = time.perf_counter()
    done = subprocess.run([*argv, "--out", str(tmp_path / "p")], capture_output=True, text=True)
    wall = time.perf_counter() - start
    assert done.returncode == 0, done.stderr
    m = json.loads(done.stdout)
    before_the_phases = m["total_seconds"] - sum(m[k] for k in PHASES)
    assert before_the_phases > 0.05  # importing numpy, MuJoCo and numba cannot be faster
    tick = 1 / os.sysconf("SC_CLK_TCK")  # /proc gives the start in whole ticks, rounded down
    assert m["total_seconds"] < wall + tick


_THREADS_AFTER_NUMPY = (
    "import os, sys\n"
    "import sim.cli\n"
    "def command(argv):\n"
    "    import numpy, scipy.linalg\n"
    "    print(os.environ.get('OPENBLAS_NUM_THREADS'), len(os.listdir('/proc/self/task')))\n"
    "    return 0\n"
    "sim.cli._run = command\n"
    "sys.argv = ['ikservo']\n"
    "sim.cli.main()\n"
)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in /proc")
@pytest.mark.parametrize(("given", "expected"), [(None, "1"), ("2", "2")])
def test_the_console_script_starts_no_blas_threads(given: str | None, expected: str) -> None:
    """Each OpenBLAS started (numpy's, scipy's) would spin a thread on the other core."""
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:  # a user's own setting stands
        env["OPENBLAS_NUM_THREADS"] = given
    done = subprocess.run(
        [sys.executable, "-c", _THREADS_AFTER_NUMPY], env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    setting, threads = done.stdout.split()
    assert setting == expected
    if given is None:
        assert int(threads) == 2  # the main thread and the Ctrl-C watchdog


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
    argv = ["run", "circle", *SHORT, "--out", str(out), "--json"]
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
    assert main(["run", "circle", *SHORT, "--no-record", "--out", str(tmp_path / "w")]) == 0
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
    argv = ["run", "circle", *SHORT, "--gains", str(gains_file), "--out", str(out), "--json"]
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
    argv = ["run", "circle", *SHORT, "--unset", "servo.design", "--no-record", "--json"]
    argv += [f"--set={g}" for g in gains] + ["--out", str(tmp_path / "u")]
    assert main(argv) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["gains"] == {"kp": [2000.0] * 6, "ki": [0.0] * 6, "kd": [100.0] * 6}


_KILLED_RUN = """
import os, signal, sys
from sim import output
def kill(step):
    if step == "aside":  # the earlier run renamed aside, the new one not yet in place
        os.kill(os.getpid(), signal.SIGKILL)
output._checkpoint = kill
from sim.cli import main
main(sys.argv[1:])
"""


def test_a_run_killed_while_replacing_is_recovered_by_the_next_and_said(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    argv = ["run", "circle", *SHORT, "--out", str(out), "--no-record"]
    assert main(argv) == 0
    capsys.readouterr()
    killed = subprocess.run([sys.executable, "-c", _KILLED_RUN, *argv], capture_output=True)
    assert killed.returncode == -9 and not out.exists()
    assert main([*argv, "--json"]) == 0
    notes = capsys.readouterr().err.splitlines()
    assert [n.split(" ")[1] for n in notes] == ["recovered", "removed"], notes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert (out / "ikservo-run.json").is_file()
