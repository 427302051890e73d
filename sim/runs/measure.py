"""Measuring a run and recording it, and the command's time per phase.

The metrics are computed in this process, the recordings here or in the recording process
(:mod:`ikservo.sim.runs.background_recording`).

:func:`ikservo.sim.runs.api.run_scenario` calls these around the loop: :func:`prepare_background`
before it, :func:`measure` after it, :func:`timed` last.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ikservo.sim.metrics.schema import strict_json
from ikservo.sim.runs.background_recording import BackgroundRecorder, serves

if TYPE_CHECKING:
    from ikservo.sim.loop.planned import RunData
    from ikservo.sim.planning.plan import Plan

PHASES = ("plan", "loop", "metrics", "recording")


def prepare_background(
    background: BackgroundRecorder, plan: Plan, toml: str, paths: list[Path | None],
    ids: list[str], live: dict[str, Any],
) -> BackgroundRecorder | None:  # fmt: skip
    """``background``, given the plan, if it takes this run's files; else None (it is ended).

    It takes them where every simulation has a file and no live viewer is asked for (whose
    warnings belong to this process).
    """
    files = [p for p in paths if p is not None]
    wanted = serves(len(files) == len(paths), live["connect"], live["spawn"])
    if wanted and background.prepare(plan, toml, files, ids):
        return background
    background.close()
    return None


class Clock:
    """Wall time [s] per phase, and in total since ``started`` (a perf_counter reading)."""

    def __init__(self, started: float) -> None:
        """Count from ``started``; every phase at 0 s."""
        self.started = started
        self.seconds = dict.fromkeys(PHASES, 0.0)

    @contextlib.contextmanager
    def phase(self, name: str) -> Iterator[None]:
        """Add the time the ``with`` block takes to phase ``name`` (one of :data:`PHASES`)."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - start

    def total(self) -> float:
        """The seconds since ``started``."""
        return time.perf_counter() - self.started


def measure(
    data: RunData, toml: str, paths: list[Path | None], ids: list[str], live: dict[str, Any],
    clock: Clock, background: BackgroundRecorder | None,
) -> dict[str, Any]:  # fmt: skip
    """Compute the metrics and, when there is anywhere to send them, the recordings.

    The recordings go to ``background`` when it was given the plan and the files
    (:meth:`BackgroundRecorder.prepare`), else they are made here; either way the run is sent
    before the metrics are computed, and the rest after.
    """
    from ikservo.sim.metrics import compute as metrics_mod

    def measure(ids: Sequence[str | None]) -> tuple[Any, list[dict[str, Any]], dict[str, Any]]:
        with clock.phase("metrics"):
            ee = metrics_mod.ee_track(data)
            per_sim = metrics_mod.compute(data, ee)
            return ee, per_sim, _summary(per_sim, data, ids, paths)

    if all(p is None for p in paths) and not live["connect"] and not live["spawn"]:
        return measure([None] * len(paths))[2]
    measured = None
    if background is not None:
        with clock.phase("recording"):
            handed = background.open(data)
        if handed:
            measured = measure(ids)  # the recording process sends the run's bulk meanwhile
            ee, per_sim, summary = measured
            with clock.phase("recording"):
                if background.finish(ee, per_sim):
                    return summary
        # it is gone: the recordings are made here
    with clock.phase("recording"):
        from ikservo.sim import recording  # importing rerun is part of what recording costs

        recorder = recording.Recorder(data.plan, toml, paths, ids, **live)
        recorder.open(data)
    with recorder:
        ee, per_sim, summary = measured or measure(ids)  # Rerun encodes the bulk meanwhile
        with clock.phase("recording"):
            recorder.finish(ee, per_sim)
    return summary


def _summary(
    per_sim: list[dict[str, Any]],
    data: RunData,
    ids: Sequence[str | None],
    paths: Sequence[Path | None],
) -> dict[str, Any]:
    """Label each simulation's metrics (recording id and file, gains) and aggregate them.

    Timings are the command's, not a simulation's: they are set at the top by :func:`timed`.
    """
    from ikservo.sim.metrics import compute as metrics_mod

    for i, (m, rid, path) in enumerate(zip(per_sim, ids, paths, strict=True)):
        m["recording_id"], m["recording"] = rid, None if path is None else path.name
        m["gains"] = {k: g[i, 0].tolist() for k, g in data.gains._asdict().items()}
    summary = metrics_mod.aggregate(per_sim)
    summary.setdefault("recording_id", ids[0])  # recording.rrd's: the first simulation's
    return summary


def timed(summary: dict[str, Any], run_id: str, data: RunData, clock: Clock) -> dict[str, Any]:
    """Set the run id and the command's timings [s]; return the summary, JSON-ready."""
    s = clock.seconds
    total = clock.total()
    nsim = int(data.q.shape[0])
    simulated = nsim * float(data.t[-1])  # every simulation counts
    summary |= {
        "run_id": run_id,
        "simulations": nsim,
        **{f"{p}_seconds": s[p] for p in PHASES},
        "total_seconds": total,
        "realtime_factor": simulated / total,
        "loop_realtime_factor": simulated / s["loop"] if s["loop"] > 0 else None,
    }
    finite: dict[str, Any] = strict_json(summary)
    return finite
