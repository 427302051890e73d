"""``ikservo tune``: PID gain-tuning studies (Optuna) over batched scenario runs.

Argument parsing, :func:`ikservo.sim.tuning.tune` and the exit code: 0 when done, 130 after a Ctrl-C
(which stops after the current batch, outputs written), 2 for bad input (one line). Optuna is
imported only when the command runs, so that ``ikservo --help`` stays fast.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from ikservo.sim.cli.args import finite_float
from ikservo.sim.tuning.settings import RECORD, SAMPLERS, Settings

if TYPE_CHECKING:
    _SubParsers = argparse._SubParsersAction[Any]
else:
    _SubParsers = argparse._SubParsersAction

EXIT_OK, EXIT_INTERRUPTED = 0, 130


def _count(text: str) -> int:
    """An integer option's value (argparse ``type=``)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def _settings(args: argparse.Namespace) -> Settings:
    """The options checked (:class:`Settings`), before Optuna and the simulation are imported.

    Raises:
        ConfigError: the option's one-line error (exit 2).
    """
    return Settings(
        tuple(args.scenario),
        args.trials,
        study=args.study,
        storage=args.storage,
        sampler=args.sampler,
        space=args.space,
        objectives=tuple(args.objective or ()),
        batch=args.batch,
        workers=args.workers,
        timeout=args.timeout,
        out=args.out,
        record=args.record,
        overrides=tuple(args.set or ()),
        holdout=args.holdout,
        seed=args.seed,
        heartbeat=args.heartbeat,
        total_trials=args.total_trials,
        noise_seeds=args.noise_seeds,
        min_gain_margin_db=args.min_gain_margin,
        min_phase_margin_deg=args.min_phase_margin,
        max_compliance_db=args.max_compliance,
    )


def _cmd_tune(args: argparse.Namespace) -> int:
    settings = _settings(args)  # a bad number answers now, not after seconds of imports
    import logging

    from ikservo.sim.cli.args import collect_from_now
    from ikservo.sim.tuning.api import tune_settings

    collect_from_now()  # a study runs for long: its own garbage is collected as it comes
    logging.getLogger("optuna").setLevel(logging.WARNING)
    result = tune_settings(settings)
    return EXIT_INTERRUPTED if result.interrupted else EXIT_OK


def add_tune(sub: _SubParsers) -> None:
    """Register ``ikservo tune``."""
    p = sub.add_parser(
        "tune",
        help="tune the PID gains with Optuna over scenarios; compare with the baselines",
        description="Search the servo's gains (pole-placement bandwidth and damping per joint "
        "group, or raw kp/ki/kd), derivative filter and anti-windup mode on one or more "
        "scenarios, B trials per batched simulation. The study is kept in a journal file in "
        "--out (or a database, --storage) and continued when run again; the best servo is "
        "compared with the pole-placement design and the manual procedure, also on a held-out "
        "scenario. --trials 0 computes the baselines only.",
    )
    p.add_argument("scenario", nargs="+", help="tuning scenarios (names or TOML files)")
    p.add_argument(
        "--trials",
        type=_count,
        required=True,
        metavar="N",
        help="trials to add, over all workers (0: baselines and outputs only)",
    )
    p.add_argument(
        "--total-trials",
        type=_count,
        metavar="N",
        help="the study's total over every worker and run: ask no trial once it has N complete "
        "or running (a killed worker's are failed and run again); --trials still caps this command",
    )
    p.add_argument("--study", metavar="NAME", help="study name (default tune-SCENARIOS)")
    p.add_argument(
        "--storage",
        metavar="URL",
        help="sqlite:///FILE or postgresql+psycopg://USER@HOST:PORT/DB for workers "
        "on several machines (default: DIR/study.journal, no server)",
    )
    p.add_argument(
        "--sampler",
        choices=SAMPLERS,
        default=Settings.sampler,
        help=f"Optuna sampler (default {Settings.sampler})",
    )
    p.add_argument("--space", metavar="FILE", help="search-space TOML (default: the defaults)")
    p.add_argument(
        "--objective",
        action="append",
        metavar="EXPR",
        help="a weighted sum of metrics, e.g. '1000*whole_run.ee_position_rms_m + "
        "10*saturation_fraction'; repeat for a multi-objective study",
    )
    p.add_argument(
        "--batch",
        type=_count,
        default=Settings.batch,
        metavar="B",
        help=f"trials per batched simulation (default {Settings.batch})",
    )
    p.add_argument(
        "--workers",
        type=_count,
        default=Settings.workers,
        metavar="K",
        help=f"worker processes on this machine (default {Settings.workers})",
    )
    p.add_argument(
        "--timeout", type=finite_float, metavar="S", help="start no batch after S seconds"
    )
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/tune/STUDY)")
    p.add_argument(
        "--record",
        choices=RECORD,
        default=Settings.record,
        help=f"Rerun recordings: the best trial, every trial, or none (default {Settings.record})",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a key of every scenario, e.g. duration=2",
    )
    p.add_argument(
        "--holdout",
        metavar="SCENARIO",
        help="the held-out scenario (default: figure_eight or another of the same arm)",
    )
    p.add_argument("--seed", type=_count, help="the samplers' seed (worker i: seed + i)")
    p.add_argument(
        "--heartbeat",
        type=_count,
        default=Settings.heartbeat,
        metavar="S",
        help="heartbeat interval [s]; a dead worker's trial is failed and retried "
        f"after twice that (default {Settings.heartbeat})",
    )
    p.add_argument(
        "--noise-seeds",
        type=_count,
        default=Settings.noise_seeds,
        metavar="S",
        help="score every trial over S noise seeds of each scenario, the same seeds for every "
        f"trial (common random numbers; default {Settings.noise_seeds})",
    )
    p.add_argument(
        "--min-gain-margin",
        type=finite_float,
        default=Settings.min_gain_margin_db,
        metavar="DB",
        help="constraint: every joint loop's gain margin at least DB "
        f"(default {Settings.min_gain_margin_db:g} dB)",
    )
    p.add_argument(
        "--min-phase-margin",
        type=finite_float,
        default=Settings.min_phase_margin_deg,
        metavar="DEG",
        help="constraint: every joint loop's phase margin at least DEG "
        f"(default {Settings.min_phase_margin_deg:g}°)",
    )
    p.add_argument(
        "--max-compliance",
        type=finite_float,
        default=Settings.max_compliance_db,
        metavar="DB",
        help="constraint: no joint's peak compliance (position per torque) more than DB above "
        f"the default design's (default {Settings.max_compliance_db:g} dB: none softer)",
    )
    p.set_defaults(func=_cmd_tune)
