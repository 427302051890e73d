"""What a tuning run is asked to do: ``ikservo tune``'s options and :func:`~.api.tune`'s arguments.

:class:`Settings` declares each option once, with its default, and checks it on construction; the
command line's defaults and choices are read from here (this module imports neither Optuna nor
numpy, so that ``ikservo --help`` stays fast).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ikservo.models.errors import ConfigError, name_problem, safe_name

SAMPLERS = ("tpe", "cmaes", "gp", "nsga2", "grid")
RECORD = ("best", "all", "none")
MAX_NOISE_SEEDS = 64


@dataclass(frozen=True)
class Settings:
    """What a tuning run is asked to do (``ikservo tune``'s options), validated on construction.

    Attributes:
        scenarios: the tuning scenarios (names or files), at least one.
        trials: trials this run adds (over all its workers), >= 0.
        study: the study's name (default ``tune-`` and the scenario names).
        storage: a database URL, or None for the journal file in ``out``.
        sampler: one of :data:`SAMPLERS`.
        space: the search-space file (None: the defaults).
        objectives: objective expressions; two or more: multi-objective. Empty: the default
            (NSGA-II: tracking against effort).
        batch: trials evaluated in one batched simulation, >= 1.
        workers: processes on this machine, >= 1.
        timeout: no batch starts after this many seconds [s] (None: no limit).
        out: the output folder (default ``runs/tune/STUDY``).
        record: ``best``, ``all`` or ``none``: Rerun recordings of trials.
        overrides: ``KEY=VALUE`` edits applied to every scenario (``--set``).
        holdout: the held-out scenario (None: one chosen for the model, see tune()).
        seed: the samplers' seed (worker i uses seed + i; None: random).
        heartbeat: heartbeat interval [s], >= 1 (grace period: twice that).
        total_trials: the study's total, >= 1: every worker stops asking once the study has
            this many COMPLETE and RUNNING trials (None: no total; ``trials`` alone counts).
        noise_seeds: noise seeds each trial is scored over, 1-64: seeds ``seed`` …
            ``seed + noise_seeds − 1`` of each scenario, the same for every trial of the study
            (common random numbers); the objective is the mean over them.
        min_gain_margin_db: the least gain margin of every joint's loop [dB] (a constraint), 0-40.
        min_phase_margin_deg: the least phase margin of every joint's loop [deg], 0-90.
        max_compliance_db: the most compliance of every joint against the default design's
            [dB], -40 .. 40 (0: no joint softer; see :mod:`~ikservo.sim.tuning.margins`).
    """

    scenarios: tuple[str, ...]
    trials: int
    study: str | None = None
    storage: str | None = None
    sampler: str = "tpe"
    space: str | None = None
    objectives: tuple[str, ...] = ()
    batch: int = 8
    workers: int = 1
    timeout: float | None = None
    out: str | None = None
    record: str = "none"
    overrides: tuple[str, ...] = ()
    holdout: str | None = None
    seed: int | None = None
    heartbeat: int = 10
    total_trials: int | None = None
    noise_seeds: int = 3
    min_gain_margin_db: float = 6.0
    min_phase_margin_deg: float = 45.0
    max_compliance_db: float = 0.0

    def __post_init__(self) -> None:
        """Check every option (one-line errors naming the option)."""
        if not self.scenarios:
            raise ConfigError("tune: give at least one scenario")
        counts = {
            "--trials": (self.trials, 0),
            "--batch": (self.batch, 1),
            "--workers": (self.workers, 1),
            "--heartbeat": (self.heartbeat, 1),
            "--noise-seeds": (self.noise_seeds, 1),
        }
        if self.total_trials is not None:
            counts["--total-trials"] = (self.total_trials, 1)
        for name, (value, low) in counts.items():
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ConfigError(f"{name}: must be an integer >= {low}, got {value!r}")
        if self.noise_seeds > MAX_NOISE_SEEDS:
            raise ConfigError(
                f"--noise-seeds: must be an integer 1 .. {MAX_NOISE_SEEDS}, got {self.noise_seeds}"
            )
        for option, margin, bottom, top, unit in (
            ("--min-gain-margin", self.min_gain_margin_db, 0.0, 40.0, "dB"),
            ("--min-phase-margin", self.min_phase_margin_deg, 0.0, 90.0, "degrees"),
            ("--max-compliance", self.max_compliance_db, -40.0, 40.0, "dB"),
        ):
            if (
                isinstance(margin, bool)
                or not isinstance(margin, int | float)
                or not bottom <= margin <= top
            ):
                raise ConfigError(f"{option}: must be {bottom:g} .. {top:g} {unit}, got {margin!r}")
        if self.sampler not in SAMPLERS:
            raise ConfigError(f"--sampler {self.sampler!r}: allowed: {', '.join(SAMPLERS)}")
        if self.record not in RECORD:
            raise ConfigError(f"--record {self.record!r}: allowed: {', '.join(RECORD)}")
        if self.timeout is not None and not (math.isfinite(self.timeout) and self.timeout > 0):
            raise ConfigError(f"--timeout: must be > 0 seconds, got {self.timeout}")
        if self.seed is not None and not (isinstance(self.seed, int) and 0 <= self.seed < 2**31):
            raise ConfigError(f"--seed: must be an integer 0 .. 2**31 - 1, got {self.seed!r}")
        if len(set(self.scenarios)) != len(self.scenarios):
            raise ConfigError("tune: a scenario is named twice")
        if self.study is not None:  # the name becomes a folder (runs/tune/STUDY): a safe name
            safe_name(self.study, "--study")
        elif problem := name_problem(self.study_name):
            raise ConfigError(f"--study: the default name ({problem}); give --study NAME")

    @property
    def robust(self) -> dict[str, int | float]:
        """The noise seeds and the margins, as the study stores them (``ikservo.robust``)."""
        return {
            "noise_seeds": self.noise_seeds,
            "min_gain_margin_db": self.min_gain_margin_db,
            "min_phase_margin_deg": self.min_phase_margin_deg,
            "max_compliance_db": self.max_compliance_db,
        }

    @property
    def study_name(self) -> str:
        """The study's name."""
        return self.study or "tune-" + "-".join(Path(s).stem for s in self.scenarios)
