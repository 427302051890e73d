"""ikservo tune across processes: a shared journal file, PostgreSQL, SIGKILL, Ctrl-C, dashboard.

Every study is the planar 2R arm's short circle: 2 joints, 1.5 s, so that a trial costs
milliseconds and a process mostly its start-up.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
import uuid
from pathlib import Path

import optuna
import pytest
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState

from benchmarks._postgres import free_port

SCENARIO = ["planar_2r", "--set", "duration=1.5"]


def _tune(out: Path, *args: str) -> subprocess.Popen[str]:
    cmd = [
        sys.executable,
        "-m",
        "ikservo.sim.cli.main",
        "tune",
        *SCENARIO,
        "--out",
        str(out),
        *args,
    ]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(p: subprocess.Popen[str], timeout: float = 120) -> tuple[int, str, str]:
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def _journal(out: Path) -> optuna.Study:
    storage = optuna.storages.JournalStorage(JournalFileBackend(str(out / "study.journal")))
    return optuna.load_study(study_name="tune-planar_2r", storage=storage)


def _check_counts(study: optuna.Study, expected: int, workers: int) -> None:
    trials = study.get_trials()
    numbers = [t.number for t in trials]
    assert sorted(numbers) == list(range(len(trials)))  # unique and dense: nothing lost
    assert len(trials) == expected
    assert all(t.state in (TrialState.COMPLETE, TrialState.FAIL) for t in trials)
    by_worker: dict[str, int] = {}
    for t in trials:
        by_worker[t.user_attrs["worker"]] = by_worker.get(t.user_attrs["worker"], 0) + 1
    assert sorted(by_worker.values()) == [expected // workers] * workers, by_worker
    params = [json.dumps(t.params, sort_keys=True) for t in trials]
    assert len(set(params)) == len(params)  # no trial evaluated twice


@pytest.fixture(scope="module")
def shared(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two `ikservo tune` processes on one journal file, at the same time."""
    out = tmp_path_factory.mktemp("shared")
    procs = [_tune(out, "--trials", "6", "--batch", "3", "--seed", str(i)) for i in range(2)]
    for p in procs:
        code, stdout, err = _finish(p)
        assert code == 0, err
        assert "optuna-dashboard --host 127.0.0.1" in stdout
        assert "leaked" not in err  # multiprocessing's resource tracker: nothing left behind
    return out


def test_two_processes_share_one_journal_file(shared: Path) -> None:
    _check_counts(_journal(shared), 12, 2)


def test_optuna_dashboard_lists_the_study_over_http(shared: Path) -> None:
    port = free_port()
    exe = Path(sys.executable).with_name("optuna-dashboard")
    dash = subprocess.Popen(
        [str(exe), "--host", "127.0.0.1", "--port", str(port), str(shared / "study.journal")],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline, body = time.monotonic() + 30, None
        while body is None and time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/studies", timeout=2) as r:
                    body = json.loads(r.read())
            except OSError:
                time.sleep(0.2)
        assert body is not None, "optuna-dashboard did not answer"
        names = [s["study_name"] for s in body["study_summaries"]]
        assert names == ["tune-planar_2r"]
    finally:
        dash.terminate()
        dash.wait(10)


def _states(out: Path) -> dict[int, TrialState]:
    if not (out / "study.journal").exists():
        return {}
    try:
        return {t.number: t.state for t in _journal(out).get_trials()}
    except KeyError:  # the study is not created yet
        return {}


def _kill_mid_batch(out: Path) -> dict[int, TrialState]:
    """Start a worker, SIGKILL it once trials are done and others run; the states after."""
    worker = _tune(out, "--trials", "200", "--batch", "2", "--heartbeat", "1", "--seed", "0",
                   "--set", "duration=3")  # fmt: skip
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        states = _states(out)
        done = [n for n, s in states.items() if s == TrialState.COMPLETE]
        if len(done) >= 2 and TrialState.RUNNING in states.values():
            break
        time.sleep(0.05)
    worker.send_signal(signal.SIGKILL)
    worker.wait(10)
    return _states(out)


def test_a_killed_worker_loses_nothing_and_its_trial_is_retried(tmp_path: Path) -> None:
    out = tmp_path / "killed"
    for _ in range(5):  # the kill can land between two batches, with no trial running: again
        states = _kill_mid_batch(out)
        if TrialState.RUNNING in states.values():
            break
    complete = {n for n, s in states.items() if s == TrialState.COMPLETE}
    running = {n for n, s in states.items() if s == TrialState.RUNNING}
    assert len(complete) >= 2 and running, states
    time.sleep(2.5)  # the grace period: twice the heartbeat interval
    code, _, err = _finish(_tune(out, "--trials", "4", "--batch", "2", "--heartbeat", "1",
                                 "--set", "duration=3"))  # fmt: skip
    assert code == 0, err
    study = _journal(out)
    trials = {t.number: t for t in study.get_trials()}
    assert complete <= {n for n, t in trials.items() if t.state == TrialState.COMPLETE}
    assert not [t for t in trials.values() if t.state == TrialState.RUNNING]
    for n in running:
        assert trials[n].state == TrialState.FAIL
        (retry,) = [t for t in trials.values() if t.system_attrs.get("failed_trial") == n]
        assert retry.state == TrialState.COMPLETE  # with the parameters the dead one had (a
        assert trials[n].params.items() <= retry.params.items()  # kill during ask: some)


def test_ctrl_c_stops_after_the_current_batch(tmp_path: Path) -> None:
    out = tmp_path / "interrupted"
    worker = _tune(out, "--trials", "400", "--batch", "2", "--set", "duration=3")
    assert worker.stdout is not None
    for line in worker.stdout:  # the first batch is done
        if line.startswith("worker 0:"):
            break
    worker.send_signal(signal.SIGINT)
    code, stdout, err = _finish(worker)
    assert code == 130, err
    assert "stopping after the current batch" in err
    states = _states(out)
    assert TrialState.RUNNING not in states.values() and len(states) < 400
    assert (out / "summary.json").exists() and "study tune-planar_2r" in stdout


def test_two_workers_on_postgresql(postgres: str, tmp_path: Path) -> None:
    code, stdout, err = _finish(_tune(tmp_path / "pg", "--trials", "8", "--batch", "2",
                                      "--workers", "2", "--storage", postgres))  # fmt: skip
    assert code == 0, err
    assert f"optuna-dashboard --host 127.0.0.1 {postgres}" in stdout
    assert "leaked" not in err  # the flag shared with the worker process is removed
    study = optuna.load_study(study_name="tune-planar_2r", storage=postgres)
    _check_counts(study, 8, 2)
    # a second machine's worker (here: process) continues the same study
    code, _, err = _finish(_tune(tmp_path / "pg2", "--trials", "2", "--batch", "2",
                                 "--storage", postgres))  # fmt: skip
    assert code == 0, err
    assert len(optuna.load_study(study_name="tune-planar_2r", storage=postgres).trials) == 10


def _marked(token: str, workers: bool = False) -> set[int]:
    """The live processes whose environment holds ``IKSERVO_TEST_MARK=token`` (``workers``: the
    spawned workers alone, not the parent or multiprocessing's resource tracker)."""
    found = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            marked = f"IKSERVO_TEST_MARK={token}".encode() in (proc / "environ").read_bytes()
            zombie = (proc / "stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
            cmdline = (proc / "cmdline").read_bytes()
        except OSError:  # gone meanwhile, or not ours to read
            continue
        worker = b"spawn_main" in cmdline and b"resource_tracker" not in cmdline
        if marked and not zombie and (worker or not workers):
            found.add(int(proc.name))
    return found


def test_ctrl_c_while_a_worker_starts_ends_every_worker_within_a_batch(tmp_path: Path) -> None:
    """Ctrl-C after the parent's first batch, worker 1 still importing and planning: it is ended
    at once (it holds no trial), the parent after its batch; exit 130, no process left behind."""
    token = uuid.uuid4().hex
    cmd = [sys.executable, "-m", "ikservo.sim.cli.main", "tune", *SCENARIO, "--out",
           str(tmp_path / "w"), "--workers", "2", "--trials", "400", "--batch", "2",
           "--set", "duration=3"]  # fmt: skip
    env = os.environ | {"IKSERVO_TEST_MARK": token}
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert p.stdout is not None
    for line in p.stdout:  # the parent's first batch is done; worker 1 is still starting
        if line.startswith("worker 0:"):
            break
    assert _marked(token, workers=True)
    sent = time.monotonic()
    p.send_signal(signal.SIGINT)
    while _marked(token, workers=True) and time.monotonic() - sent < 30:
        time.sleep(0.02)
    workers_gone = time.monotonic() - sent
    code, _, err = _finish(p)
    elapsed = time.monotonic() - sent
    assert code == 130, err
    assert "Traceback" not in err and len(err.splitlines()) <= 2, err
    assert workers_gone < 3.0, f"workers took {workers_gone:.1f} s to stop"  # a batch + 1 s
    assert elapsed < 30, f"{elapsed:.1f} s to exit"  # the outputs are written after the stop
    assert not _marked(token)
