"""One call from a scenario to its metrics, its data and its files: :func:`run_scenario`.

``ikservo run`` is argument parsing, this call, and printing. The first 1.5 s of the circle
(the approach and a quarter of the path), then three gain sets in one batch — a gain sweep, one
simulation per row — where twice the designed gains track a little better::

    >>> import numpy as np
    >>> import ikservo
    >>> short = ["duration=1.5"]
    >>> result = ikservo.run_scenario("circle", short)
    >>> result.metrics["ik_failures"], result.folder, result.data.q.shape
    (0, None, (1, 1501, 6))
    >>> kp, ki, kd = (g[0, 0] for g in result.data.gains)  # the gains the servo used, (n,) each
    >>> scale = np.array([[0.5], [1.0], [2.0]])
    >>> sweep = ikservo.run_scenario("circle", short, gains=(scale * kp, scale * ki, scale * kd))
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
import operator
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ikservo.models.errors import ConfigError
from ikservo.sim.runs import manifest, output
from ikservo.sim.runs.background_recording import BackgroundRecorder
from ikservo.sim.runs.measure import Clock, measure, prepare_background, timed
from ikservo.sim.scenario import gain_source
from ikservo.sim.scenario.gain_source import GainSource

if TYPE_CHECKING:
    from ikservo.sim.loop.planned import RunData
    from ikservo.sim.scenario.scenario import Scenario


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
    noise_seed: int | Sequence[int] | None = None,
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
            shape (B, n) each: B simulations); see :mod:`ikservo.sim.scenario.gain_source`.
        seeds: simulations in one batch, seeds ``seed`` … ``seed + seeds − 1`` (a sweep of B
            sets runs B simulations: give 1 or B).
        noise_seed: pin the sensor-noise seed: one integer for every simulation (every row of
            a sweep then meets the same noise: common random numbers), or one per simulation;
            default the scenario's ``seed`` + the simulation's index.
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
            :mod:`ikservo.sim.runs.background_recording`); default: they are written in this
            process.

    Returns:
        the metrics, the data, the scenario, and what was written where.

    Raises:
        IkservoError: bad input of any kind, with a one-line message (nothing written).
    """
    clock = Clock(time.perf_counter() if started is None else started)
    say = notify or _to_stderr
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ConfigError(f"seeds: must be an integer >= 1, got {seeds!r}")
    live = {"connect": connect, "spawn": spawn}
    if connect is not None:
        from ikservo.sim.recording import url_error

        if why := url_error(connect):
            raise ConfigError(f"--connect {connect}: {why}")
    gains_file, one_set, sweep = gain_source.split(gains)
    nsim = gain_source.simulations(seeds, sweep)
    noise = _noise_seeds(noise_seed, nsim)
    scenario = _load(os.fspath(name_or_path), overrides, unset, gains_file, nsim)
    if one_set is not None:
        scenario = gain_source.with_gains(scenario, one_set)
    run_id, created = output.new_run_id(), output.created_now()
    dest = output.destination(out, runs_dir, scenario.name, run_id, created)
    for note in output.prepare(dest) if dest is not None else []:
        say(note)

    from ikservo.sim.loop.planned import run
    from ikservo.sim.planning.plan import make_plan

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
                background = prepare_background(background, plan, toml, paths, ids, live)
        with clock.phase("loop"):
            data = run(plan, nsim, progress, gains=per_sim_gains, seeds=noise)
        measured = measure(data, toml, paths, ids, live, clock, background)
        metrics = timed(measured, run_id, data, clock)
        if stage is None:
            return RunResult(metrics, data, scenario, None, {})
        stage.write_text("metrics.json", json.dumps(metrics, indent=2, allow_nan=False) + "\n")
        stage.write_text("scenario.toml", toml)
        notes = stage.commit()
    for note in notes:
        say(note)
    written = {n: stage.dest.folder / n for n in [*stage.names, manifest.MANIFEST]}
    return RunResult(metrics, data, scenario, stage.dest.folder, written)


def _noise_seeds(noise_seed: int | Sequence[int] | None, nsim: int) -> list[int] | None:
    """Each simulation's noise seed (None: the loop's default), checked.

    Raises:
        ConfigError: ``noise_seed: …``: not an integer >= 0, or not one per simulation.
    """
    if noise_seed is None:
        return None
    many: Any = noise_seed  # a sequence or an array of seeds, or one seed
    given: list[Any] = list(many) if hasattr(many, "__len__") else [many] * nsim
    allowed = f"an integer 0 .. 2**63 - 1, or {nsim} of them (one per simulation)"
    try:
        if isinstance(noise_seed, bool) or any(isinstance(v, bool) for v in given):
            raise TypeError
        values = [operator.index(v) for v in given]
    except TypeError:
        values = []
    if len(values) != nsim or not all(0 <= v < 2**63 for v in values):
        raise ConfigError(f"noise_seed: {noise_seed!r}; allowed: {allowed}")
    return values


def _to_stderr(note: str) -> None:
    print(f"ikservo: {note}", file=sys.stderr)


def _load(
    name: str, overrides: Sequence[str], unset: Sequence[str], gains_file: str | None, nsim: int
) -> Scenario:
    """Load the scenario (overrides, removals, a gains file) and check its memory budget."""
    from ikservo.sim.scenario.budget import check_budget
    from ikservo.sim.scenario.scenario import load_scenario

    scenario = load_scenario(name, tuple(overrides), unset=tuple(unset), gains_file=gains_file)
    check_budget(scenario, nsim)
    return scenario


def _resolved_toml(s: Scenario, swept: bool) -> str:
    from ikservo.sim.scenario.scenario import to_tables
    from ikservo.sim.scenario.toml_writer import dump_toml

    note = (
        "# The gains were swept, one set per simulation: see runs[i].gains in metrics.json.\n"
        "# The servo tables below are the scenario's own gain source, not what the runs used.\n"
        if swept
        else ""
    )
    return note + dump_toml(to_tables(s))


def _recording_names(seed: int, nsim: int) -> list[str | None]:
    return ["recording.rrd", *(f"recording_seed{seed + i}.rrd" for i in range(1, nsim))]
