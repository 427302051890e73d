"""A tuning study: its setup (stored with it and checked) and its sampler.

:func:`open_context` loads and plans the scenarios, resolves the search space on the first
scenario's plants, opens the storage and creates the study or loads it. A study stores what
makes its trials comparable as user attributes (``ikservo.space``, ``ikservo.objectives``,
``ikservo.scenarios``) plus the baselines; a worker that continues it with anything else is
refused (exit 2). :func:`work` is one worker's ask-and-tell loop: per batch, fail the trials of
dead workers (heartbeat), ask B trials, evaluate them in one batched simulation per scenario and
anti-windup mode, and tell each its values or its failure (``fail_reason``), until its trials
are done, the time is up, the grid is exhausted or a stop was requested (between batches).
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
from ikservo.sim.tuning.baselines import Baselines, compute_baselines
from ikservo.sim.tuning.evaluate import Evaluator
from ikservo.sim.tuning.objective import DEFAULT, DEFAULT_PAIR, Objective, parse_objective
from ikservo.sim.tuning.settings import Settings
from ikservo.sim.tuning.space import SearchSpace
from ikservo.sim.tuning.space_file import load_space
from ikservo.sim.tuning.storage import open_storage

ATTR = "ikservo."  # prefix of the study's user attributes
FAIL_REASON = "fail_reason"
WORKER = f"{socket.gethostname()}:{os.getpid()}"  # a trial's worker, as its user attr "worker"
Say = Callable[[str], None]


def objective_texts(s: Settings) -> tuple[str, ...]:
    """The objectives as given, or the default for the sampler."""
    if s.objectives:
        return s.objectives
    return DEFAULT_PAIR if s.sampler == "nsga2" else (DEFAULT,)


@dataclass
class Context:
    """A worker's open study and what it evaluates with."""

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


def plan_scenarios(names: tuple[str, ...], overrides: tuple[str, ...]) -> list[Plan]:
    """Load (with the overrides), check and plan each scenario, once."""
    from ikservo.sim.planning.plan import make_plan
    from ikservo.sim.scenario.budget import check_budget
    from ikservo.sim.scenario.scenario import load_scenario

    plans = []
    for name in names:
        scenario = load_scenario(name, overrides)
        check_budget(scenario, 1)
        plans.append(make_plan(scenario))
    models = {p.chain.joint_names for p in plans}
    if len(models) > 1:
        raise ConfigError("tune: the scenarios drive different arms; tune one arm at a time")
    if len({p.scenario.name for p in plans}) != len(plans):
        raise ConfigError("tune: two scenarios have the same name")
    return plans


def open_context(
    s: Settings, folder: Path, say: Say, create: bool = True, plans: list[Plan] | None = None
) -> Context:
    """Plan, resolve the space, open the storage and the study (see the module docstring).

    Raises:
        ConfigError: bad input, or a study made with another space, objective or scenarios.
    """
    plans = plans or plan_scenarios(s.scenarios, s.overrides)
    first = plans[0]
    plants = joint_plants(first.nominal, first.chain, first.q0, first.timeline.rates.servo_dt)
    space = load_space(s.space, plants)
    objectives = [parse_objective(t) for t in objective_texts(s)]
    if not space.distributions() and s.trials:
        raise ConfigError(f"{s.space}: every parameter is fixed; nothing to tune")
    storage, storage_name = open_storage(s.storage, folder, s.heartbeat)
    setup = {
        "space": space.as_dict(),
        "objectives": [o.text for o in objectives],
        "scenarios": {"names": [p.scenario.name for p in plans], "set": list(s.overrides)},
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        study = _study(s, storage, len(objectives), create)
    stored = study.user_attrs
    if ATTR + "space" not in stored:  # a new study: "space", set last, marks it complete
        say("computing the baselines (pole placement, the manual procedure)")
        baselines = compute_baselines(first, plants)
        study.set_user_attr(ATTR + "baselines", baselines.as_dict())
        for key in ("objectives", "scenarios", "space"):
            study.set_user_attr(ATTR + key, setup[key])
    else:
        _check_same(s.study_name, stored, setup)
        baselines = Baselines.from_dict(stored[ATTR + "baselines"])
    return Context(
        s,
        plans,
        plants,
        space,
        objectives,
        storage,
        storage_name,
        study,
        baselines,
        Evaluator(plans, objectives, plants),
        folder,
    )


def _study(s: Settings, storage: BaseStorage, n_objectives: int, create: bool) -> optuna.Study:
    directions = [optuna.study.StudyDirection.MINIMIZE] * n_objectives
    try:
        if create:
            return optuna.create_study(
                storage=storage,
                study_name=s.study_name,
                directions=directions,
                load_if_exists=True,
            )
        return optuna.load_study(study_name=s.study_name, storage=storage)
    except ValueError as exc:  # directions differ from the stored study's
        raise ConfigError(f"--study {s.study_name}: {exc}") from None


def _check_same(name: str, stored: dict[str, Any], setup: dict[str, Any]) -> None:
    for key, value in setup.items():
        if json.loads(json.dumps(value)) != stored.get(ATTR + key):
            old = json.dumps(stored.get(ATTR + key), separators=(",", ":"))
            raise ConfigError(
                f"--study {name}: the study was made with another {key} ({old[:160]}); "
                f"continue it with the same one, or start a new --study"
            )


def make_sampler(s: Settings, space: SearchSpace, worker: int) -> optuna.samplers.BaseSampler:
    """The sampler of one worker (seed + worker when seeded).

    Raises:
        ConfigError: ``gp`` without PyTorch, ``cmaes`` without the cmaes package.
    """
    import importlib.util

    seed = None if s.seed is None else s.seed + worker
    samplers = optuna.samplers
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if s.sampler == "tpe":  # constant liar: a batch's running trials repel each other
            return samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True)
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
            return samplers.GPSampler(seed=seed)
        if s.sampler == "nsga2":
            return samplers.NSGAIISampler(seed=seed)
        return samplers.GridSampler(space.grid(), seed=seed)
