"""One call from a scenario to its metrics, its data and its files: :func:`run_scenario`.

``ikservo run`` is argument parsing, this call, and printing. The first 1.5 s of the circle
(the approach and a quarter of the path), then three gain sets in one batch — a gain sweep, one
simulation per row — where twice the designed gains track a little better::

    >>> import numpy as np
    >>> import sim
    >>> short = ["duration=1.5"]
    >>> result = sim.run_scenario("circle", short)
    >>> result.metrics["ik_failures"], result.folder, result.data.q.shape
    (0, None, (1, 1501, 6))
    >>> kp, ki, kd = (g[0, 0] for g in result.data.gains)  # the gains the servo used, (n,) each
    >>> scale = np.array([[0.5], [1.0], [2.0]])
    >>> sweep = sim.run_scenario("circle", short, gains=(scale * kp, scale * ki, scale * kd))
    >>> [float(m["gains"]["kp"][0] / kp[0]) for m in sweep.runs]
    [0.5, 1.0, 2.0]
    >>> rms = [m["ee_position_rms_m"] for m in sweep.runs]  # [m]
    >>> rms[0] > rms[1] > rms[2], rms[1] == result.metrics["ee_position_rms_m"]
    (True, True)

With ``out="runs/mine"`` (or ``runs_dir="runs"``) the run is also written, as ``ikservo run``
writes it, and ``result.paths`` names each file.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from models.errors import ConfigError
from sim import gain_source, manifest, output
from sim.background_recording import BackgroundRecorder, serves
from sim.gain_source import GainSource
from sim.metrics_schema import strict_json

if TYPE_CHECKING:
    from sim.loop import RunData
    from sim.plan import Plan
    from sim.scenario import Scenario

PHASES = ("plan", "loop", "metrics", "recording")


@dataclass(frozen=True)
class RunResult:
    """What :func:`run_scenario` gives back.

    Attributes:
        metrics: the metrics, with the same keys as ``metrics.json`` (JSON-ready: NaN is None).
        data: what the loop measured (``RunData``: q, q̇, setpoints, servo terms, gains).
        scenario: the scenario as run (overrides, unset keys and gains applied).
        folder: the run folder, or None when nothing was written.
        paths: every file written, by name (``"metrics.json"``, ``"recording.rrd"``, …).
    """

    metrics: dict[str, Any]
    data: RunData
    scenario: Scenario
    folder: Path | None
    paths: dict[str, Path]

    @property
    def runs(self) -> list[dict[str, Any]]:
        """The metrics of each simulation (one entry without ``--seeds`` or a sweep)."""
        runs: list[dict[str, Any]] = self.metrics.get("runs", [self.metrics])
        return runs

    @property
    def diverged(self) -> list[dict[str, Any]]:
        """The metrics of the simulations that diverged (``seed``, ``divergence_reason``)."""
        return [m for m in self.runs if m["diverged"]]


def run_scenario(
    name_or_path: str | os.PathLike[str],
    overrides: Sequence[str] = (),
    *,
    unset: Sequence[str] = (),
    gains: GainSource | None = None,
    seeds: int = 1,
    out: str | os.PathLike[str] | None = None,
    runs_dir: str | os.PathLike[str] | None = None,
    record: bool = True,
    connect: str | None = None,
    spawn: bool = False,
    progress: Callable[[float], None] | None = None,
    notify: Callable[[str], None] | None = None,
    started: float | None = None,
    background: BackgroundRecorder | None = None,
) -> RunResult:
    """Load, plan, simulate, measure and (when asked) record and write one scenario.

    Everything is checked before the first step is simulated; nothing is written on an error.

    Args:
        name_or_path: a shipped scenario's name (``ikservo list``) or a TOML file.
        overrides: ``key=value`` assignments, as ``--set`` takes them.
        unset: keys or tables to remove, as ``--unset`` takes them.
        gains: a gains TOML file (as ``--gains``), one set for every simulation (a
            ``PIDGains``, or (kp, ki, kd) of shape (n,) each), or a sweep ((kp, ki, kd) of
            shape (B, n) each: B simulations); see :mod:`sim.gain_source`.
        seeds: simulations in one batch, seeds ``seed`` … ``seed + seeds − 1`` (a sweep of B
            sets runs B simulations: give 1 or B).
        out: write the run into this folder, replacing it only if it holds an earlier run
            (``--out``).
        runs_dir: write the run into a new folder ``runs_dir/<name>/<UTC time>-<id>/`` and
            point ``runs_dir/<name>/latest`` at it (``ikservo run``'s default, ``"runs"``).
        record: write a Rerun recording per simulation (``--no-record``: False).
        connect: also stream to a Rerun viewer at this gRPC URL.
        spawn: also start a local Rerun viewer and stream to it.
        progress: called with the fraction of the loop done.
        notify: called with each one-line note (temporaries recovered or removed); default:
            printed on stderr.
        started: the ``time.perf_counter()`` reading ``total_seconds`` counts from; default:
            this call. ``ikservo run`` passes the process's start, imports included.
        background: a recording process started before this call, to write the recording
            files when no live viewer is asked for (``ikservo run`` passes one: see
            :mod:`sim.background_recording`); default: they are written in this process.

    Returns:
        the metrics, the data, the scenario, and what was written where.

    Raises:
        IkservoError: bad input of any kind, with a one-line message (nothing written).
    """
    clock = _Clock(time.perf_counter() if started is None else started)
    say = notify or _to_stderr
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ConfigError(f"seeds: must be an integer >= 1, got {seeds!r}")
    live = {"connect": connect, "spawn": spawn}
    if connect is not None:
        from sim.recording import url_error

        if why := url_error(connect):
            raise ConfigError(f"--connect {connect}: {why}")
    gains_file, one_set, sweep = gain_source.split(gains)
    nsim = gain_source.simulations(seeds, sweep)
    scenario = _load(os.fspath(name_or_path), overrides, unset, gains_file, nsim)
    if one_set is not None:
        scenario = gain_source.with_gains(scenario, one_set)
    run_id, created = output.new_run_id(), output.created_now()
    dest = output.destination(out, runs_dir, scenario.name, run_id, created)
    for note in output.prepare(dest) if dest is not None else []:
        say(note)

    from sim.loop import run
    from sim.plan import make_plan

    with clock.phase("plan"):
        plan = make_plan(scenario)
    per_sim_gains = None if sweep is None else gain_source.checked(sweep, plan.chain.n)
    toml = _resolved_toml(scenario, swept=sweep is not None)
    ids = [output.new_recording_id() for _ in range(nsim)]
    with contextlib.ExitStack() as stack:  # left in reverse: the recording process ends first
        stage = None
        if dest is not None:  # the run's files are made before the loop, moved in place after
            stage = stack.enter_context(output.Staging(dest, run_id, output.iso(created)))
        names = _recording_names(scenario.seed, nsim) if record else [None] * nsim
        paths = [None if n is None or stage is None else stage.path(n) for n in names]
        if background is not None:
            stack.callback(background.close)
            with clock.phase("recording"):  # what the plan gives goes to it during the loop
                background = _prepared(background, plan, toml, paths, ids, live)
        with clock.phase("loop"):
            data = run(plan, nsim, progress, gains=per_sim_gains)
        measured = _measure(data, toml, paths, ids, live, clock, background)
        metrics = _timed(measured, run_id, data, clock)
        if stage is None:
            return RunResult(metrics, data, scenario, None, {})
        stage.write_text("metrics.json", json.dumps(metrics, indent=2, allow_nan=False) + "\n")
        stage.write_text("scenario.toml", toml)
        notes = stage.commit()
    for note in notes:
        say(note)
    written = {n: stage.dest.folder / n for n in [*stage.names, manifest.MANIFEST]}
    return RunResult(metrics, data, scenario, stage.dest.folder, written)


def _prepared(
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


class _Clock:
    """Wall time [s] per phase, and in total since ``started`` (a perf_counter reading)."""

    def __init__(self, started: float) -> None:
        self.started = started
        self.seconds = dict.fromkeys(PHASES, 0.0)

    @contextlib.contextmanager
    def phase(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - start

    def total(self) -> float:
        return time.perf_counter() - self.started


def _to_stderr(note: str) -> None:
    print(f"ikservo: {note}", file=sys.stderr)


def _load(
    name: str, overrides: Sequence[str], unset: Sequence[str], gains_file: str | None, nsim: int
) -> Scenario:
    """Load the scenario (overrides, removals, a gains file) and check its memory budget."""
    from sim.budget import check_budget
    from sim.scenario import load_scenario

    scenario = load_scenario(name, tuple(overrides), unset=tuple(unset), gains_file=gains_file)
    check_budget(scenario, nsim)
    return scenario


def _resolved_toml(s: Scenario, swept: bool) -> str:
    from sim.scenario import to_tables
    from sim.toml_writer import dump_toml

    note = (
        "# The gains were swept, one set per simulation: see runs[i].gains in metrics.json.\n"
        "# The servo tables below are the scenario's own gain source, not what the runs used.\n"
        if swept
        else ""
    )
    return note + dump_toml(to_tables(s))


def _recording_names(seed: int, nsim: int) -> list[str | None]:
    return ["recording.rrd", *(f"recording_seed{seed + i}.rrd" for i in range(1, nsim))]


def _measure(
    data: RunData, toml: str, paths: list[Path | None], ids: list[str], live: dict[str, Any],
    clock: _Clock, background: BackgroundRecorder | None,
) -> dict[str, Any]:  # fmt: skip
    """Compute the metrics and, when there is anywhere to send them, the recordings.

    The recordings go to ``background`` when it was given the plan and the files
    (:meth:`BackgroundRecorder.prepare`), else they are made here; either way the run is sent
    before the metrics are computed, and the rest after.
    """
    from sim import metrics as metrics_mod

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
        from sim import recording  # importing rerun is part of what recording costs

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

    Timings are the command's, not a simulation's: they are set at the top by :func:`_timed`.
    """
    from sim import metrics as metrics_mod

    for i, (m, rid, path) in enumerate(zip(per_sim, ids, paths, strict=True)):
        m["recording_id"], m["recording"] = rid, None if path is None else path.name
        m["gains"] = {k: g[i, 0].tolist() for k, g in data.gains._asdict().items()}
    summary = metrics_mod.aggregate(per_sim)
    summary.setdefault("recording_id", ids[0])  # recording.rrd's: the first simulation's
    return summary


def _timed(summary: dict[str, Any], run_id: str, data: RunData, clock: _Clock) -> dict[str, Any]:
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
