"""The recording process ``ikservo run`` starts before planning: same files, and every failure
falls back to recording in-process or says why."""

from __future__ import annotations

import io
import os
import pickle
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ikservo.sim.loop.planned import run
from ikservo.sim.metrics import compute as metrics
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.recording import read
from ikservo.sim.runs import background_recording as background
from ikservo.sim.runs.api import run_scenario
from ikservo.sim.runs.background_recording import BackgroundRecorder
from ikservo.sim.scenario.scenario import load_scenario, to_tables
from ikservo.sim.scenario.toml_writer import dump_toml

SHORT = ["duration=1.5"]
GARBLED = (
    "import pickle, sys; pickle.load(sys.stdin.buffer); pickle.load(sys.stdin.buffer); "
    "sys.stdout.buffer.write(b'not a pickle'); sys.stdout.flush()"
)


def _same_recordings(a: Path, b: Path) -> None:
    x, y = read(a), read(b)
    assert x.series.keys() == y.series.keys() and np.array_equal(x.t, y.t)
    for key in x.series:
        assert np.array_equal(x.series[key], y.series[key], equal_nan=True), key
    assert x.scenario == y.scenario and x.timeline == y.timeline
    assert {k: v for k, v in x.metrics.items() if k != "recording_id"} == {
        k: v for k, v in y.metrics.items() if k != "recording_id"
    }


@pytest.fixture
def answers(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """What each BackgroundRecorder.finish returned (True: the process wrote the files)."""
    returned: list[bool] = []
    finish = BackgroundRecorder.finish

    def spy(self: BackgroundRecorder, *args: Any) -> bool:
        returned.append(finish(self, *args))
        return returned[-1]

    monkeypatch.setattr(BackgroundRecorder, "finish", spy)
    return returned


def test_the_recording_process_writes_what_the_run_writes_in_process(
    tmp_path: Path, answers: list[bool]
) -> None:
    with BackgroundRecorder.start() as recorder:  # type: ignore[union-attr]
        there = run_scenario("circle", SHORT, out=tmp_path / "there", background=recorder)
    here = run_scenario("circle", SHORT, out=tmp_path / "here")
    assert answers == [True]
    assert recorder.process.wait(timeout=30) == 0  # having answered, it ends by itself
    _same_recordings(there.paths["recording.rrd"], here.paths["recording.rrd"])


@pytest.mark.parametrize(
    "command",
    [
        ("/nonexistent/python",),  # cannot start
        (sys.executable, "-c", "import sys; sys.exit(3)"),  # ends before the run
        (sys.executable, "-c", "import sys; sys.stdin.buffer.read(10); sys.exit(3)"),  # midway
        (sys.executable, "-c", GARBLED),  # an answer this process cannot read
    ],
)
def test_a_recording_process_that_is_gone_leaves_the_recording_to_this_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, command: tuple[str, ...]
) -> None:
    monkeypatch.setattr(background, "_COMMAND", command)
    recorder = BackgroundRecorder.start()
    assert (recorder is None) == command[0].startswith("/nonexistent")
    result = run_scenario("circle", SHORT, out=tmp_path / "run", background=recorder)
    rec = read(result.paths["recording.rrd"])
    assert rec.recording_id == result.metrics["recording_id"]
    if recorder is not None:
        assert recorder.process.returncode is not None


def test_an_error_in_the_recording_process_is_raised_here(tmp_path: Path) -> None:
    scenario = load_scenario("circle", SHORT)
    data = run(make_plan(scenario))
    ee = metrics.ee_track(data)
    recorder = BackgroundRecorder.start()
    assert recorder is not None
    missing = tmp_path / "no such folder" / "recording.rrd"
    assert recorder.prepare(data.plan, dump_toml(to_tables(scenario)), [missing], ["id"])

    def hand_over() -> None:  # it failed opening the file: raised as soon as it is seen
        if recorder.open(data):
            recorder.finish(ee, metrics.compute(data, ee))

    with pytest.raises(RuntimeError, match="No such file or directory"):
        hand_over()
    assert recorder.process.returncode is not None and not missing.parent.exists()


def test_a_run_that_stops_before_the_loop_ends_leaves_no_file(tmp_path: Path) -> None:
    """The process opened the files with the plan; the staging folder goes with them."""
    from ikservo.sim.loop import planned as loop_mod

    def interrupted(*args: Any, **kwargs: Any) -> Any:
        raise KeyboardInterrupt

    recorder = BackgroundRecorder.start()
    assert recorder is not None
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(loop_mod, "run", interrupted)
        with pytest.raises(KeyboardInterrupt):
            run_scenario("circle", SHORT, out=tmp_path / "run", background=recorder)
    assert recorder.process.returncode is not None  # killed and waited for before the clean-up
    assert list(tmp_path.iterdir()) == []


def test_a_run_too_large_to_copy_is_recorded_in_process(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(background, "MAX_BYTES", 1000)
    with BackgroundRecorder.start() as recorder:  # type: ignore[union-attr]
        result = run_scenario("circle", SHORT, out=tmp_path / "run", background=recorder)
    assert read(result.paths["recording.rrd"]).recording_id == result.metrics["recording_id"]
    scenario = load_scenario("circle", SHORT)
    data = run(make_plan(scenario))
    assert background.run_bytes(data.plan, 1) > 1000
    recorded = (data.q, data.qd, *data.servo, *data.gains, data.q_des, data.qd_des)
    assert background.run_bytes(data.plan, 1) == sum(a.size * a.itemsize for a in recorded)


def test_closing_with_bytes_the_gone_process_cannot_take_does_not_raise(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A write that failed on a broken pipe leaves bytes in the buffer: closing flushes them."""
    monkeypatch.setattr(background, "_COMMAND", (sys.executable, "-c", "pass"))
    recorder = BackgroundRecorder.start()
    assert recorder is not None and recorder.process.stdin is not None
    recorder.process.wait()
    recorder.process.stdin.write(b"unsent")  # buffered: the flush on close meets a broken pipe
    recorder.close()
    assert recorder.process.stdin.closed


def test_an_exception_that_cannot_be_pickled_is_answered_as_its_type_and_text() -> None:
    from ikservo.sim.recording.serve import _answer

    class UnpicklableError(Exception):
        def __reduce__(self) -> tuple[object, ...]:
            raise TypeError("not picklable")

    out = io.BytesIO()
    _answer(out, "failed", UnpicklableError("the disk is on fire"))
    kind, value = pickle.loads(out.getvalue())
    assert kind == "failed" and isinstance(value, RuntimeError)
    assert str(value) == "UnpicklableError: the disk is on fire"


@pytest.mark.parametrize(
    "jobs",
    [
        b"",
        pickle.dumps(("prepare", 1, 2, 3, 4))[:-5],
        pickle.dumps(("open", 1, 2)),
        pickle.dumps(("finish", None, None)),
    ],
)
def test_a_message_cut_short_or_out_of_turn_is_dropped_and_owes_no_answer(jobs: bytes) -> None:
    from ikservo.sim.recording.serve import serve

    out = io.BytesIO()
    assert serve(io.BytesIO(jobs), out) == 0 and out.getvalue() == b""


def test_a_module_in_the_working_folder_does_not_shadow_the_recording_process(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, answers: list[bool]
) -> None:
    (tmp_path / "rerun.py").write_text("raise SystemExit('shadowed')\n")
    monkeypatch.chdir(tmp_path)
    with BackgroundRecorder.start() as recorder:  # type: ignore[union-attr]
        run_scenario("circle", SHORT, out=tmp_path / "run", background=recorder)
    assert answers == [True]  # the process recorded it (no fall-back to this one)


def test_a_recording_process_whose_import_fails_ends_quietly(tmp_path: Path) -> None:
    """The run is then recorded in-process, where a real fault shows in the user's view."""
    (tmp_path / "ikservo").mkdir()
    (tmp_path / "ikservo" / "__init__.py").write_text("raise ImportError('a broken install')\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    done = subprocess.run(
        background._COMMAND, env=env, capture_output=True, stdin=subprocess.DEVNULL, check=False
    )
    assert done.returncode == 3 and done.stderr == b""


def test_the_recording_process_runs_at_the_lowest_priority_with_a_wide_pipe() -> None:
    """It takes idle CPU only (nice 19), and the run goes to it through a 1 MB pipe (Linux)."""
    import time

    recorder = BackgroundRecorder.start()
    assert recorder is not None
    with recorder:
        pid = recorder.process.pid
        for _ in range(500):  # it lowers its own priority first thing
            if os.getpriority(os.PRIO_PROCESS, pid) == 19:
                break
            time.sleep(0.01)
        assert os.getpriority(os.PRIO_PROCESS, pid) == 19
        if sys.platform == "linux":
            import fcntl

            stdin = recorder.process.stdin
            assert stdin is not None
            assert fcntl.fcntl(stdin.fileno(), fcntl.F_GETPIPE_SZ) == background.PIPE_BYTES
