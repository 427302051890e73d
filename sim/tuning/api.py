"""One call from scenarios to a tuned servo: :func:`tune` (``ikservo tune`` is this and printing).

Example — twelve trials of the default space and objective on a short circle, written to a
folder, then the summary's three candidates on the tuning scenario::

    import ikservo
    result = ikservo.tune(["circle"], trials=12, batch=4, overrides=["duration=2"],
                      out="runs/tune/demo")
    for name, row in result.summary["candidates"].items():
        print(name, row["objective"], row["holdout"])

The same call continues the study (same study name and storage), from any process or machine
that reaches the storage. With ``workers > 1`` the workers are processes: a script that asks for
them needs the usual ``if __name__ == "__main__":`` guard of :mod:`multiprocessing`.
"""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ikservo.models.errors import ConfigError, checked_path, shown_path
from ikservo.sim.planning.plan import Plan
from ikservo.sim.tuning.folder import TuningFolder
from ikservo.sim.tuning.folder import check as check_folder
from ikservo.sim.tuning.folder import create as create_folder
from ikservo.sim.tuning.journal_check import journal_damage, repair_journal
from ikservo.sim.tuning.processes import StopFlag, Workers
from ikservo.sim.tuning.settings import Settings
from ikservo.sim.tuning.storage import JOURNAL, JOURNAL_FILES, open_storage, storage_files
from ikservo.sim.tuning.study import (
    Context,
    Setup,
    find_study,
    open_context,
    plan_scenarios,
    resolve,
)
from ikservo.sim.tuning.worker import Progress, work

if TYPE_CHECKING:
    from optuna.storages import BaseStorage


@dataclass(frozen=True)
class TuneResult:
    """What :func:`tune` gives back.

    Attributes:
        study: the Optuna study (all its trials, every worker's).
        summary: what ``summary.json`` holds: the best trial, the baselines and their values.
        folder: the output folder.
        paths: every file written, by name.
        progress: this process's counts (trials told, failed, physics steps, why it stopped).
        interrupted: a Ctrl-C stopped it after a batch.
        dashboard: the command that opens the study in optuna-dashboard.
    """

    study: Any
    summary: dict[str, Any]
    folder: Path
    paths: dict[str, Path]
    progress: Progress
    interrupted: bool
    dashboard: str


def tune(
    scenarios: Sequence[str],
    trials: int,
    *,
    study: str | None = None,
    storage: str | None = None,
    sampler: str = Settings.sampler,
    space: str | os.PathLike[str] | None = None,
    objective: str | Sequence[str] | None = None,
    batch: int = Settings.batch,
    workers: int = Settings.workers,
    timeout: float | None = None,
    out: str | os.PathLike[str] | None = None,
    record: str = Settings.record,
    overrides: Sequence[str] = (),
    holdout: str | None = None,
    seed: int | None = None,
    heartbeat: int = Settings.heartbeat,
    total_trials: int | None = None,
    noise_seeds: int = Settings.noise_seeds,
    min_gain_margin_db: float = Settings.min_gain_margin_db,
    min_phase_margin_deg: float = Settings.min_phase_margin_deg,
    max_compliance_db: float = Settings.max_compliance_db,
    say: Callable[[str], None] | None = None,
) -> TuneResult:
    """Run (or continue) a tuning study, then compare its best servo with the baselines.

    Args:
        scenarios: tuning scenarios (shipped names or TOML files).
        trials: trials to add, spread over the workers (0: only the baselines and outputs).
        study: the study's name (default ``tune-`` + the scenario names).
        storage: ``sqlite:///FILE`` or ``postgresql+psycopg://…`` (default: the journal file
            ``study.journal`` in ``out``).
        sampler: ``tpe``, ``cmaes``, ``gp``, ``nsga2`` or ``grid``.
        space: a search-space TOML file (:mod:`ikservo.sim.tuning.space`); default the defaults.
        objective: one expression or several (multi-objective), see
            :mod:`ikservo.sim.tuning.objective`.
        batch: trials per batched simulation.
        workers: worker processes on this machine.
        timeout: start no batch after this many seconds [s].
        out: output folder (default ``runs/tune/STUDY``).
        record: ``best`` (the best trial on every scenario), ``all`` (every trial) or ``none``.
        overrides: ``KEY=VALUE`` edits of every scenario, held-out one included.
        holdout: the scenario not tuned on (default: a shipped one of the same arm).
        seed: the samplers' seed.
        heartbeat: heartbeat interval [s]; a dead worker's trial fails after twice that.
        total_trials: the study's total: no worker asks once the study has this many COMPLETE
            and RUNNING trials, and each waits for the others' before it ends (``trials`` still
            caps this call).
        noise_seeds: noise seeds every trial is scored over (the same for every trial).
        min_gain_margin_db: the constraint on every joint loop's gain margin [dB].
        min_phase_margin_deg: the constraint on every joint loop's phase margin [deg].
        max_compliance_db: the constraint on every joint's compliance against the default
            design's [dB] (:mod:`ikservo.sim.tuning.margins`).
        say: where progress lines go (default: stdout).

    Raises:
        IkservoError: bad input, or a study made with another space, objective or scenarios.
    """
    texts = (objective,) if isinstance(objective, str) else tuple(objective or ())
    settings = Settings(
        tuple(scenarios),
        trials,
        study,
        storage,
        sampler,
        None if space is None else os.fspath(space),
        texts,
        batch,
        workers,
        timeout,
        None if out is None else os.fspath(out),
        record,
        tuple(overrides),
        holdout,
        seed,
        heartbeat,
        total_trials=total_trials,
        noise_seeds=noise_seeds,
        min_gain_margin_db=min_gain_margin_db,
        min_phase_margin_deg=min_phase_margin_deg,
        max_compliance_db=max_compliance_db,
    )
    return tune_settings(settings, say)


def tune_settings(settings: Settings, say: Callable[[str], None] | None = None) -> TuneResult:
    """:func:`tune` with its options as one checked :class:`Settings` (what ``ikservo tune`` does).

    Raises:
        IkservoError: as :func:`tune`.
    """
    from ikservo.sim.tuning import outputs, plots
    from ikservo.sim.tuning.kept_warnings import KeptWarnings

    trials, workers, record = settings.trials, settings.workers, settings.record
    tell = say or _print
    kept = KeptWarnings()
    with kept.keeping():
        checked = _check(settings)  # every input, file and term; the storage opened: no write
        ctx = _begin(settings, checked, tell)
        shares = [trials // workers + (i < trials % workers) for i in range(workers)]
        stop = StopFlag(shared=any(shares[1:]))
        with plots.Drawer() as drawer:  # its workers import matplotlib while the search runs
            with stop.handling(), Workers(settings, ctx.folder, shares[1:], stop) as pool:
                recorder = outputs.TrialRecorder(ctx) if record == "all" else None
                progress = work(ctx, shares[0], 0, stop.gate(None), tell, recorder)
                pool.join(tell)
            interrupted = stop.is_set()
            del stop, pool  # a shared flag's semaphores go now: the console script's exit skips it
            summary, paths = outputs.write_all(ctx, checked.holdout, progress, tell, kept, drawer)
    return TuneResult(
        ctx.study,
        summary,
        ctx.folder,
        paths,
        progress,
        interrupted,
        outputs.dashboard(ctx),
    )


@dataclass(frozen=True)
class _Checked:
    """What :func:`_check` found, nothing written yet.

    Attributes:
        folder: the tuning folder, checked.
        setup: the scenarios, space and objectives.
        holdout: the held-out scenario's plan, or None.
        storage: the storage opened and its name; None: a journal still to be made.
        study: the study found in it (checked against the setup), or None: a new one.
    """

    folder: TuningFolder
    setup: Setup
    holdout: Plan | None
    storage: tuple[BaseStorage, str] | None
    study: Any


def _check(s: Settings) -> _Checked:
    """Check every input before anything is created (a refusal leaves no trace)."""
    from ikservo.sim.scenario.budget import check_budget
    from ikservo.sim.tuning.outputs import holdout_plan

    plans = plan_scenarios(s.scenarios, s.overrides)
    holdout = holdout_plan(plans, s.overrides, s.holdout)
    for plan in [*plans, *([holdout] if holdout else [])]:  # B trials, or 3 servos, at once
        try:
            check_budget(plan.scenario, max(s.batch, 3))
        except ConfigError as exc:
            raise ConfigError(f"--batch {s.batch}: {exc}") from None
    setup = resolve(s, plans)
    if s.out is not None:
        path, label = checked_path(s.out, "--out"), f"--out {shown_path(s.out)}"
    else:
        path = Path("runs", "tune", s.study_name)
        label = f"--out (not given: {shown_path(path)})"
    if path.name in ("", ".", ".."):
        path = Path(os.path.abspath(path))
    own = storage_files(s.storage, path)
    place = check_folder(path, label, own)
    storage = study = None
    journal = path / JOURNAL
    later = s.storage is not None and own != JOURNAL_FILES and place.new  # a database in new DIR
    if (s.storage is not None and not later) or os.path.lexists(journal):
        if s.storage is None:
            journal_damage(journal)  # a broken line refuses; a cut last line is repaired later
        storage = open_storage(s.storage, path, s.heartbeat)
        study = find_study(s, setup, storage[0])
    return _Checked(place, setup, holdout, storage, study)


def _begin(s: Settings, checked: _Checked, say: Callable[[str], None]) -> Context:
    """Make the folder and its manifest, repair a cut journal, open (or create) the study."""
    path = checked.folder.path
    notes = create_folder(checked.folder)
    if s.storage is None:
        notes += [n for n in [repair_journal(path / JOURNAL)] if n]
    for note in notes:
        print(f"ikservo: {note}", file=sys.stderr)
    try:
        storage = checked.storage or open_storage(s.storage, path, s.heartbeat)
    except ConfigError:  # a database file in the new folder: the folder goes with it
        if checked.folder.new:
            shutil.rmtree(path, ignore_errors=True)
        raise
    return open_context(s, path, say, checked.setup, storage, checked.study)


def _print(line: str) -> None:
    print(line, flush=True)
