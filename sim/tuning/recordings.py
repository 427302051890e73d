"""Rerun recordings of trials: ``recordings/trial_NNNNN_SCENARIO.rrd`` in the tuning folder.

``--record all`` writes every trial's after its batch (:class:`TrialRecorder`, the batch's own
runs: each trial's first noise seed); ``--record best`` the chosen trial's on every scenario,
held-out one included, at the end (:func:`record`).
"""

from __future__ import annotations

from pathlib import Path

import optuna

from ikservo.sim.planning.plan import Plan
from ikservo.sim.tuning.evaluate import Batch, Evaluator, KeptRun
from ikservo.sim.tuning.folder import adopt_renamed
from ikservo.sim.tuning.space import Candidate
from ikservo.sim.tuning.study import Context


class TrialRecorder:
    """``--record all``: every trial's recordings, after each batch (the batch's own runs)."""

    def __init__(self, ctx: Context) -> None:
        """Record into ``ctx.folder/recordings``."""
        self.ctx = ctx

    def __call__(self, asked: list[optuna.trial.Trial], batch: Batch) -> None:
        """Write one recording per trial and scenario.

        Each is written under a temporary name, listed in the folder's manifest and renamed
        into place: a kill leaves a temporary, never an unlisted recording.
        """
        from ikservo.sim.runs.output import new_run_id
        from ikservo.sim.runs.recovery import temporary

        folder = self.ctx.folder / "recordings"
        folder.mkdir(exist_ok=True)
        for plan in self.ctx.plans:
            for kept in batch.runs.get(plan.scenario.name, []):
                numbers = [asked[i].number for i in kept.sims]
                names = [_recording_name(n, plan) for n in numbers]
                temps = [temporary(folder / n, "new", new_run_id()) for n in names]
                _write_recordings(temps, plan, kept)
                written = {f"recordings/{n}": t for n, t in zip(names, temps, strict=True)}
                adopt_renamed(self.ctx.folder, written)


def _recording_name(number: int, plan: Plan) -> str:
    return f"trial_{number:05d}_{plan.scenario.name}.rrd"


def _write_recordings(files: list[Path], plan: Plan, kept: KeptRun) -> None:
    """One recording per simulation of a kept run, into ``files`` (one per simulation)."""
    from ikservo.sim import recording
    from ikservo.sim.scenario.scenario import to_tables
    from ikservo.sim.scenario.toml_writer import dump_toml

    paths: list[Path | None] = list(files)
    ids = [recording.new_recording_id() for _ in files]
    toml = dump_toml(to_tables(plan.scenario))
    recording.write(kept.data, kept.ee, kept.metrics, toml, paths, ids)


def record(
    folder: Path, plans: list[Plan], ctx: Context, numbers: list[int], cands: list[Candidate]
) -> list[str]:
    """Record the candidates on each plan into ``folder/recordings``; the relative paths."""
    (folder / "recordings").mkdir(exist_ok=True)
    written = []
    for plan in plans:
        batch = Evaluator([plan], ctx.objectives, ctx.plants).evaluate(cands, keep=True)
        for kept in batch.runs.get(plan.scenario.name, []):
            names = [_recording_name(numbers[i], plan) for i in kept.sims]
            _write_recordings([folder / "recordings" / n for n in names], plan, kept)
            written += [f"recordings/{n}" for n in names]
    return written
