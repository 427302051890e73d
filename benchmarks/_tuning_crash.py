"""Distributed tuning under SIGKILL, with real ``ikservo tune`` processes (issue 28, point 1).

- ``race``: two workers started at the same instant on a fresh PostgreSQL database (both
  creating Optuna's tables and the study), ``--tries`` times; counts the tries where both exit 0.
- ``chaos``: two workers (A and B) started together on a fresh database (or one journal file),
  both with ``--total-trials TOTAL``; B's own ``--trials`` is below the total, so the study needs
  A. A is SIGKILLed ``--kills`` times at seeded moments and restarted each time: first during its
  start-up (imports, opening the database, creating the study: a random delay), then inside
  ``study.ask`` (B and A are stopped at random moments until A holds a trial whose parameters are
  not all sampled yet, then A is killed), then at any moment of a batch; the last two alternate.
  The last A and B then run to the end. Printed: where each kill landed, the study's trial states,
  the retries, and the invariants (no RUNNING or WAITING trial, every stale FAIL retried with its
  parameters, no parameter set COMPLETE twice, COMPLETE within [TOTAL, TOTAL + batch]).

The scenario is the planar arm's 1.5 s circle (trials of milliseconds: the processes' start-up
dominates), batch 3, heartbeat 1 s. tests/sim/tuning/test_tune_crash.py runs :func:`chaos`. Not
in ``make bench`` (hence the underscore): a measurement of crash safety, not of speed, it takes
minutes and needs PostgreSQL (Debian's ``postgresql`` package; its server is started here).

Run: ``.venv/bin/python benchmarks/_tuning_crash.py [--tries 10] [--kills 5] [--seed 0]
[--journal]``
"""

from __future__ import annotations

import argparse
import json
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path[0] = str(Path(__file__).resolve().parents[1])  # benchmarks/ik.py would shadow ik
import optuna
from optuna.storages.journal import JournalFileBackend
from optuna.trial import FrozenTrial, TrialState

from benchmarks._postgres import new_database, throwaway_server

SCENARIO = ["planar_2r", "--set", "duration=1.5", "--batch", "3", "--heartbeat", "1"]
BATCH = 3
STUDY = "tune-planar_2r"
TOTAL, B_TRIALS = 36, 12  # the study's total (the tests'), and B's own share (the rest needs A)
FAIL_REASON = "fail_reason"  # ikservo's user attribute of a trial failed by its evaluation


def _worker(out: Path, log: Path, storage: str | None, *args: str) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, "-m", "ikservo.sim.cli.main", "tune", *SCENARIO, "--out", str(out)]
    cmd += [*(["--storage", storage] if storage else []), *args]
    with open(log.with_suffix(".out"), "wb") as o, open(log.with_suffix(".err"), "wb") as e:
        return subprocess.Popen(cmd, stdout=o, stderr=e)


def race(server: str, tries: int, folder: Path) -> int:
    """Start two workers at once on a fresh database ``tries`` times; tries where both exit 0."""
    ok = 0
    for i in range(tries):
        url = new_database(server)
        procs = [
            _worker(folder / f"race{i}-{k}", folder / f"race{i}-{k}", url, "--trials", "2")
            for k in range(2)
        ]
        codes = [p.wait(120) for p in procs]
        ok += codes == [0, 0]
        errors = [(folder / f"race{i}-{k}.err").read_text()[-300:] for k in range(2)]
        print(f"try {i}: exit codes {codes}" + ("" if codes == [0, 0] else f" {errors}"))
    return ok


@dataclass(frozen=True)
class ChaosResult:
    """What :func:`chaos` found.

    Attributes:
        kills: where each kill of A landed (``start-up``, ``ask``, ``batch``).
        stops: for each kill inside the ask, how often A was stopped at random until then.
        total: the study's ``--total-trials``.
        trials: every trial of the study at the end.
        exits: the exit codes of the last A and of B.
        errors: their standard error.
    """

    kills: list[str]
    stops: list[int]
    total: int
    trials: list[FrozenTrial]
    exits: list[int]
    errors: list[str]


class _Reader:
    """The study as another process sees it (opened once the tables and the study exist)."""

    def __init__(self, storage: str | None, out: Path) -> None:
        self.storage: Any = (
            optuna.storages.RDBStorage(storage, skip_table_creation=True)
            if storage
            else optuna.storages.JournalStorage(JournalFileBackend(str(out / "study.journal")))
        )
        self.study_id = self.storage.get_study_id_from_name(STUDY)

    def trials(self, *states: TrialState) -> list[FrozenTrial]:
        return list(self.storage.get_all_trials(self.study_id, states=states or None))


def _lines(log: Path) -> int:
    path = log.with_suffix(".out")
    return path.read_text().count("worker 0:") if path.exists() else 0


def _wait_for_batches(p: subprocess.Popen[bytes], log: Path, n: int, timeout: float) -> None:
    """Wait until the worker has printed ``n`` batch lines (or has ended)."""
    deadline = time.monotonic() + timeout
    while _lines(log) < n and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)


def _kill_inside_ask(
    a: subprocess.Popen[bytes], b: subprocess.Popen[bytes], reader: _Reader, rng: random.Random
) -> int:
    """Stop B, let A run a random moment, stop A: kill it if it holds a half-asked trial.

    Returns:
        how many times A was stopped until then; 0: A ended first.
    """
    n_params = max((len(t.params) for t in reader.trials(TrialState.COMPLETE)), default=1)
    stops = 0
    while a.poll() is None:
        stops += 1
        live_b = b.poll() is None
        if live_b:
            b.send_signal(signal.SIGSTOP)  # whatever RUNNING trial appears now is A's
        before = {t._trial_id for t in reader.trials(TrialState.RUNNING)}
        a.send_signal(signal.SIGCONT)
        time.sleep(rng.uniform(0.005, 0.1))
        a.send_signal(signal.SIGSTOP)
        mid_ask = [
            t
            for t in reader.trials(TrialState.RUNNING)
            if t._trial_id not in before and len(t.params) < n_params
        ]
        if mid_ask:
            a.kill()
        else:
            a.send_signal(signal.SIGCONT)
        if live_b:
            b.send_signal(signal.SIGCONT)
        if mid_ask:
            a.wait(30)
            return stops
        time.sleep(rng.uniform(0.0, 0.05))
    return 0


KILLS = ("start-up", "ask", "batch")  # where the kills of A land: in this order, then repeated


def chaos(
    storage: str | None,
    folder: Path,
    rng: random.Random,
    kills: Sequence[str] = KILLS,
    total: int = TOTAL,
) -> ChaosResult:
    """Run the scenario of the module docstring; ``storage`` None: one shared journal file.

    Args:
        storage: the fresh database's URL, or None.
        folder: an empty folder for the workers' outputs and logs.
        rng: draws the kill moments.
        kills: where each kill of A lands: ``start-up`` (a random delay after its start),
            ``ask`` (inside ``study.ask``), ``batch`` (a random moment after its first batch).
        total: the study's ``--total-trials`` (B's ``--trials`` stays :data:`B_TRIALS`).
    """

    def outs(k: int) -> Path:  # worker k's --out (B: -1); on a journal, the journal's folder
        return folder / ("shared" if storage is None else f"w{k}")

    given = ("--total-trials", str(total))
    b = _worker(outs(-1), folder / "b", storage, *given, "--trials", str(B_TRIALS), "--seed", "1")
    where: list[str] = []
    stopped: list[int] = []
    reader: _Reader | None = None
    for k, kind in enumerate([*kills, "none"]):
        log = folder / f"a{k}"
        a = _worker(outs(k), log, storage, *given, "--trials", "1000", "--seed", "0")
        if kind == "none":  # the last A runs to the end
            break
        if kind == "start-up":
            time.sleep(rng.uniform(0.3, 4.0))  # importing, opening, creating (or first batches)
            a.kill()
        else:
            _wait_for_batches(a, log, 1, 120)
            reader = reader or _Reader(storage, outs(-1))
        if kind == "ask" and reader and not (stops := _kill_inside_ask(a, b, reader, rng)):
            kind = f"none (A exited {a.returncode}: {_tail(log)})"
        if kind == "ask":
            stopped.append(stops)
        if kind == "batch":
            time.sleep(rng.uniform(0.0, 1.0))
            a.kill()
        a.wait(30)
        where.append(kind)
    exits = [a.wait(180), b.wait(180)]
    errors = [log.with_suffix(".err").read_text(), (folder / "b.err").read_text()]
    reader = reader or _Reader(storage, outs(-1))
    return ChaosResult(where, stopped, total, reader.trials(), exits, errors)


def _tail(log: Path) -> str:
    return log.with_suffix(".err").read_text().strip()[-200:]


def stale_fails(trials: list[FrozenTrial]) -> list[FrozenTrial]:
    """The trials failed for a stale heartbeat (not by their evaluation)."""
    return [t for t in trials if t.state == TrialState.FAIL and FAIL_REASON not in t.user_attrs]


def retries_of(trial: FrozenTrial, trials: list[FrozenTrial]) -> list[FrozenTrial]:
    """The trials queued again for ``trial`` (Optuna's retry callback keeps the history)."""
    return [t for t in trials if trial.number in t.system_attrs.get("retry_history", [])]


def problems(result: ChaosResult) -> list[str]:
    """The invariants of the module docstring that do not hold (empty: all hold)."""
    trials, found = result.trials, []
    states = Counter(t.state for t in trials)
    if states[TrialState.RUNNING] or states[TrialState.WAITING]:
        found.append(f"left running or waiting: {dict(states)}")
    for f in stale_fails(trials):
        done = [r for r in retries_of(f, trials) if r.state == TrialState.COMPLETE]
        if not done or not all(f.params.items() <= r.params.items() for r in done):
            found.append(f"trial {f.number} failed stale, not completed again with its params")
    params = [
        json.dumps(t.params, sort_keys=True) for t in trials if t.state == TrialState.COMPLETE
    ]
    if len(set(params)) != len(params):
        found.append("a parameter set is COMPLETE twice")
    if not result.total <= states[TrialState.COMPLETE] <= result.total + BATCH:
        found.append(f"{states[TrialState.COMPLETE]} COMPLETE, asked {result.total} (+ {BATCH})")
    if result.exits != [0, 0]:
        found.append(f"exit codes {result.exits}: {[e[-300:] for e in result.errors]}")
    return found


def report(result: ChaosResult) -> str:
    """One paragraph: the kills, the states, the retries, the invariants."""
    states = Counter(t.state.name for t in result.trials)
    stale = stale_fails(result.trials)
    n_params = max((len(t.params) for t in result.trials), default=0)
    half = sum(len(t.params) < n_params for t in stale)
    bad = problems(result)
    return (
        f"kills: {', '.join(result.kills)} (inside ask after {result.stops} random stops)\n"
        f"states: {dict(sorted(states.items()))} (total asked: {result.total})\n"
        f"failed stale: {len(stale)} ({half} killed inside ask, parameters not all sampled), "
        f"every one completed again: {not any('stale' in p for p in bad)}\n"
        f"invariants: {bad or 'all hold'}"
    )


def main() -> None:
    """Parse the options, start a server, run both measurements."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tries", type=int, default=10, help="race tries (default 10)")
    parser.add_argument("--kills", type=int, default=5, help="kills of worker A (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="the kill moments' seed")
    parser.add_argument("--journal", action="store_true", help="chaos on a journal file too")
    args = parser.parse_args()
    with throwaway_server() as server, tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        ok = race(server, args.tries, folder)
        print(f"race: both workers exit 0 in {ok} of {args.tries} tries")
        storages: list[str | None] = [new_database(server)] + ([None] if args.journal else [])
        for i, storage in enumerate(storages):
            (folder / f"chaos{i}").mkdir()
            rng = random.Random(args.seed)
            kinds = [KILLS[0], *(KILLS[1 + j % 2] for j in range(args.kills - 1))]
            total = B_TRIALS + 12 * args.kills  # A has 4 batches of work per kill at least
            result = chaos(storage, folder / f"chaos{i}", rng, kinds, total)
            print(f"chaos on {'PostgreSQL' if storage else 'a journal file'}, seed {args.seed}:")
            print(report(result))


if __name__ == "__main__":
    main()
