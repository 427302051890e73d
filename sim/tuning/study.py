"""A tuning study: its setup (stored with it and checked) and its sampler.

:func:`plan_scenarios` loads and plans the scenarios (one arm), :func:`resolve` reads the search
space on the first scenario's plants and checks the objectives against its joints, and
:func:`find_study` looks the study up and checks it, reading only; :func:`open_context` then
creates the study (when new) once every input has been checked. A study stores what
makes its trials comparable as user attributes (``ikservo.space``, ``ikservo.objectives``,
``ikservo.scenarios``, ``ikservo.robust``: noise seeds, margins) plus the baselines; a worker
that continues it with anything else is refused (exit 2). Workers started together create it in
turns (:func:`~.storage.creating`); :mod:`~.worker` runs the trials.
"""

from __future__ import annotations

import json
import os
import socket
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import BaseStorage

from ikservo.controllers.placement import JointPlant, joint_plants
from ikservo.models.errors import ConfigError
from ikservo.sim.planning.plan import Plan
from ikservo.sim.tuning.baseline_cache import cached_baselines
from ikservo.sim.tuning.baselines import Baselines
from ikservo.sim.tuning.evaluate import Evaluator, Outcome
from ikservo.sim.tuning.margins import MarginLimits
from ikservo.sim.tuning.objective import DEFAULT, DEFAULT_PAIR, Objective, parse_objective
from ikservo.sim.tuning.settings import Settings
from ikservo.sim.tuning.space import SearchSpace
from ikservo.sim.tuning.space_file import load_space
from ikservo.sim.tuning.storage import creating, open_storage

ATTR = "ikservo."  # prefix of the study's user attributes
FAIL_REASON = "fail_reason"
WORKER = f"{socket.gethostname()}:{os.getpid()}"  # a trial's worker, as its user attr "worker"
Say = Callable[[str], None]


def objective_texts(s: Settings) -> tuple[str, ...]:
    """The objectives as given, or the default for the sampler."""
    if s.objectives:
        return s.objectives
    return DEFAULT_PAIR if s.sampler == "nsga2" else (DEFAULT,)


@dataclass(frozen=True)
class Setup:
    """What makes a study's trials comparable, resolved from the options before anything opens.

    Attributes:
        plans: the tuning scenarios, planned.
        plants: the first scenario's joint plants (the space's defaults are placed on them).
        space: the search space.
        objectives: the objectives, checked against the arm's joints.
        stored: what the study keeps of them (user attributes ``ikservo.space`` …), JSON-ready.
    """

    plans: list[Plan]
    plants: list[JointPlant]
    space: SearchSpace
    objectives: list[Objective]
    stored: dict[str, Any]


@dataclass
class Context:
    """A worker's open study and what it evaluates with.

    ``baseline_outcomes``: the baselines' outcomes on the tuning scenarios, evaluated once when the
    study was created and stored with it (None for a study made before they were stored).
    """

    settings: Settings
    plans: list[Plan]
    plants: list[JointPlant]
    space: SearchSpace
    objectives: list[Objective]
    storage: BaseStorage
    storage_name: str
    study: optuna.Study
    baselines: Baselines
    evaluator: Evaluator
    folder: Path
    baseline_outcomes: dict[str, Outcome] | None = None  # on the tuning scenarios; None: not stored


def plan_scenarios(
    names: tuple[str, ...], overrides: tuple[str, ...], role: str = "tune"
) -> list[Plan]:
    """Load (with the overrides), check and plan each scenario, once; all of one arm.

    Args:
        names: scenario names or files.
        overrides: ``--set`` edits of each.
        role: how messages name them (``tune``'s scenarios, or ``--holdout``).

    Raises:
        ConfigError: a scenario that cannot be planned, or scenarios of different arms (naming
            each scenario's model).
    """
    from ikservo.sim.planning.plan import make_plan
    from ikservo.sim.scenario.budget import check_budget
    from ikservo.sim.scenario.scenario import load_scenario

    plans = []
    for name in names:
        scenario = load_scenario(name, overrides)
        check_budget(scenario, 1)
        plans.append(make_plan(scenario))
    check_one_arm(plans, role)
    if len({p.scenario.name for p in plans}) != len(plans):
        raise ConfigError(f"{role}: two scenarios have the same name")
    return plans


def arm_of(plan: Plan) -> tuple[str, tuple[str, ...]]:
    """What makes two scenarios one arm: the model's name and its joints."""
    return plan.scenario.model.name, tuple(plan.chain.joint_names)


def check_one_arm(plans: list[Plan], role: str) -> None:
    """Refuse plans of more than one arm: one servo is tuned for one arm.

    Raises:
        ConfigError: ``role: the scenarios drive different arms (name: model, ...)``.
    """
    if len({arm_of(p) for p in plans}) > 1:
        models = ", ".join(f"{p.scenario.name}: {p.scenario.model.name}" for p in plans)
        raise ConfigError(
            f"{role}: the scenarios drive different arms ({models}); tune one arm at a time"
        )


def resolve(s: Settings, plans: list[Plan]) -> Setup:
    """The space (its file read) and the objectives (their joints checked) of the options.

    Raises:
        ConfigError: naming ``--space FILE: key`` or ``--objective 'TEXT'``.
    """
    first = plans[0]
    plants = joint_plants(first.nominal, first.chain, first.q0, first.timeline.rates.servo_dt)
    space = load_space(s.space, plants)
    joints = list(first.chain.joint_names)
    objectives = [parse_objective(t, joints) for t in objective_texts(s)]
    if not space.distributions() and s.trials:
        raise ConfigError(f"--space {s.space}: every parameter is fixed; nothing to tune")
    stored = {
        "space": space.as_dict(),
        "objectives": [o.text for o in objectives],
        "scenarios": {"names": [p.scenario.name for p in plans], "set": list(s.overrides)},
        "robust": s.robust,
    }
    return Setup(plans, plants, space, objectives, json.loads(json.dumps(stored)))


def find_study(s: Settings, setup: Setup, storage: BaseStorage) -> optuna.Study | None:
    """The study named ``s.study_name`` in the storage, checked against ``setup``; None if none.

    Reads only: a study is created by :func:`open_context`, once everything is checked.

    Raises:
        ConfigError: a study made with other objectives, space or scenarios, naming the option.
    """
    try:
        storage.get_study_id_from_name(s.study_name)
    except KeyError:
        return None
    study = optuna.load_study(study_name=s.study_name, storage=storage)
    check_same(s, study, setup)
    return study


def check_same(s: Settings, study: optuna.Study, setup: Setup) -> None:
    """Refuse to continue a study with anything that makes its trials incomparable.

    Raises:
        ConfigError: ``OPTION: the study NAME was made with another KEY (...)``.
    """
    given = {
        "space": f"--space {s.space}" if s.space else "--space (not given: the default space)",
        "objectives": "--objective"
        if s.objectives
        else f"--objective (not given: the default of --sampler {s.sampler})",
        "scenarios": "the scenarios and --set",
        "robust": "--noise-seeds, --min-gain-margin, --min-phase-margin, --max-compliance",
    }
    stored = study.user_attrs
    n, made = len(setup.objectives), len(study.directions)
    if n != made:
        old = json.dumps(stored.get(ATTR + "objectives"))[:160]
        raise ConfigError(
            f"{given['objectives']}: {n} objective(s), but the study {s.study_name} has {made} "
            f"({old}); continue it with the same ones, or start a new --study"
        )
    if ATTR + "space" not in stored:  # made by a run killed before its setup was stored
        return
    for key, value in setup.stored.items():
        if value != stored.get(ATTR + key):
            old = json.dumps(stored.get(ATTR + key), separators=(",", ":"))
            raise ConfigError(
                f"{given[key]}: the study {s.study_name} was made with another {key} "
                f"({old[:160]}); continue it with the same one, or start a new --study"
            )


def open_context(
    s: Settings,
    folder: Path,
    say: Say,
    setup: Setup,
    storage: tuple[BaseStorage, str],
    study: optuna.Study | None,
) -> Context:
    """Create the study when ``study`` is None, store its setup and baselines once; the context.

    Raises:
        ConfigError: another process created the study with another setup meanwhile.
    """
    store, storage_name = storage
    evaluator = Evaluator(setup.plans, setup.objectives, setup.plants, s.noise_seeds)
    with creating(s.storage, s.study_name):  # workers started together: one creates, one waits
        study, baselines = _create(s, say, setup, store, study, evaluator)
    outcomes = study.user_attrs.get(ATTR + "baseline_outcomes")
    return Context(
        s,
        setup.plans,
        setup.plants,
        setup.space,
        setup.objectives,
        store,
        storage_name,
        study,
        baselines,
        evaluator,
        folder,
        None if outcomes is None else {k: Outcome.from_dict(v) for k, v in outcomes.items()},
    )


def _create(
    s: Settings,
    say: Say,
    setup: Setup,
    store: BaseStorage,
    study: optuna.Study | None,
    evaluator: Evaluator,
) -> tuple[optuna.Study, Baselines]:
    """The study (created when None) with its setup, baselines and their outcomes stored once."""
    if study is None:
        directions = [optuna.study.StudyDirection.MINIMIZE] * len(setup.objectives)
        try:
            study = optuna.create_study(
                storage=store, study_name=s.study_name, directions=directions
            )
        except optuna.exceptions.DuplicatedStudyError:  # another process made it just now
            study = optuna.load_study(study_name=s.study_name, storage=store)
    check_same(s, study, setup)  # again: another process may have completed it since
    if ATTR + "space" in (stored := study.user_attrs):  # "space", set last, marks it complete
        return study, Baselines.from_dict(stored[ATTR + "baselines"])
    baselines, cached = cached_baselines(setup.plans[0], setup.plants)  # baseline_cache.py
    how = "from the cache" if cached else "computed"
    say(f"the baselines (pole placement, the manual procedure): {how}")
    study.set_user_attr(ATTR + "baselines", baselines.as_dict())
    outcomes = evaluator.evaluate(list(baselines.candidates.values())).outcomes
    named = dict(zip(baselines.candidates, (o.as_dict() for o in outcomes), strict=True))
    study.set_user_attr(ATTR + "baseline_outcomes", named)
    for key in ("objectives", "scenarios", "robust", "space"):
        study.set_user_attr(ATTR + key, setup.stored[key])
    return study, baselines


def worker_context(s: Settings, folder: Path) -> Context:
    """A worker process's context: the study its parent checked and created, opened again.

    Raises:
        ConfigError: as in the parent (the study changed meanwhile, or went away).
    """
    plans = plan_scenarios(s.scenarios, s.overrides)
    setup = resolve(s, plans)
    storage = open_storage(s.storage, folder, s.heartbeat)
    study = find_study(s, setup, storage[0])
    if study is None:
        raise ConfigError(f"--study {s.study_name}: not in the storage any more")
    return open_context(s, folder, lambda line: None, setup, storage, study)


def make_sampler(s: Settings, space: SearchSpace, worker: int) -> optuna.samplers.BaseSampler:
    """The sampler of one worker (seed + worker); TPE, NSGA-II and GP with the margins' constraints.

    Raises:
        ConfigError: ``gp`` without PyTorch, ``cmaes`` without the cmaes package.
    """
    import importlib.util

    seed = None if s.seed is None else s.seed + worker
    samplers = optuna.samplers
    constraints = MarginLimits.of(s).constraints_func()  # the loops' margins (margins.py)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if s.sampler == "tpe":  # constant liar: a batch's running trials repel each other
            return samplers.TPESampler(
                seed=seed, multivariate=True, constant_liar=True, constraints_func=constraints
            )
        if s.sampler == "cmaes":
            if importlib.util.find_spec("cmaes") is None:
                raise ConfigError(
                    "--sampler cmaes needs the cmaes package (in requirements.lock: make test)"
                )
            return samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
        if s.sampler == "gp":
            if importlib.util.find_spec("torch") is None:
                raise ConfigError(
                    "--sampler gp needs PyTorch (make rl installs it, from requirements-rl.lock)"
                )
            return samplers.GPSampler(seed=seed, constraints_func=constraints)
        if s.sampler == "nsga2":
            return samplers.NSGAIISampler(seed=seed, constraints_func=constraints)
        return samplers.GridSampler(space.grid(), seed=seed)
