"""The result of a study beside its baselines: the best trial, and all three on every scenario.

The best trial of a single-objective study is Optuna's ``best_trial``. Of a multi-objective one
it is the Pareto-optimal trial nearest the utopia point once each objective is scaled to [0, 1]
over the front (a knee of the front; every front trial is in ``pareto_front.csv``). The tuned
servo and the two baselines (:mod:`ikservo.sim.tuning.baselines`) are evaluated again on the tuning
scenarios and on the held-out scenario, with the same objectives, in one batch per scenario.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import optuna

from ikservo.models.errors import ConfigError, UnknownNameError
from ikservo.sim.planning.plan import Plan
from ikservo.sim.tuning.evaluate import Evaluator, Outcome
from ikservo.sim.tuning.space import Candidate
from ikservo.sim.tuning.study import Context, arm_of, plan_scenarios

PREFERRED_HOLDOUT = "figure_eight"


def best_trial(study: optuna.Study) -> optuna.trial.FrozenTrial | None:
    """The study's best complete trial (see the module docstring); None if none completed."""
    front = study.best_trials if len(study.directions) > 1 else []
    if len(study.directions) == 1:
        try:
            return study.best_trial
        except ValueError:
            return None
    if not front:
        return None
    values = np.array([t.values for t in front], dtype=np.float64)
    low, high = values.min(0), values.max(0)
    scaled = (values - low) / np.where(high > low, high - low, 1.0)
    return front[int(np.argmin(np.linalg.norm(scaled, axis=1)))]


def holdout_plan(plans: list[Plan], overrides: tuple[str, ...], name: str | None) -> Plan | None:
    """The held-out scenario's plan: ``name``, or a shipped scenario of the same arm not tuned on.

    Raises:
        ConfigError: ``--holdout NAME: …``: a scenario that cannot be loaded or planned, one of
            the tuning ones, or one of another arm (naming both models).
    """
    from ikservo.sim.scenario.scenario import load_scenario, shipped

    tuned = {p.scenario.name for p in plans}
    model = plans[0].scenario.model.name
    if name is not None:
        role = f"--holdout {name}"
        plan = _plan(name, overrides, role)
        if plan.scenario.name in tuned:
            raise ConfigError(f"{role}: a tuning scenario; give a held-out one (not tuned on)")
        if arm_of(plan) != arm_of(plans[0]):
            raise ConfigError(
                f"{role}: drives {plan.scenario.model.name}, the tuning scenarios {model}; "
                "give a held-out scenario of the same arm"
            )
        return plan
    names = sorted(shipped(), key=lambda n: (n != PREFERRED_HOLDOUT, n))
    for candidate in names:
        if candidate in tuned or load_scenario(candidate).model.name != model:
            continue
        return _plan(candidate, overrides, f"--holdout (not given: {candidate})")
    return None


def _plan(name: str, overrides: tuple[str, ...], role: str) -> Plan:
    """Plan the held-out scenario; a bad-input error names ``role`` first."""
    try:
        (plan,) = plan_scenarios((name,), overrides, role)
    except (ConfigError, UnknownNameError) as exc:
        text = str(exc)
        raise ConfigError(text if text.startswith(role) else f"{role}: {text}") from None
    return plan


def compare(
    ctx: Context, best: optuna.trial.FrozenTrial | None, holdout: Plan | None
) -> dict[str, Any]:
    """The three candidates on the tuning scenarios and the held-out one (JSON-ready)."""
    candidates: dict[str, Candidate] = {}
    if best is not None:
        candidates["tuned"] = ctx.space.candidate(best.params)
    candidates.update(ctx.baselines.candidates)
    names = list(candidates)
    tuned = Evaluator(ctx.plans, ctx.objectives, ctx.plants).evaluate(list(candidates.values()))
    held: list[Outcome] | None = None
    if holdout is not None:
        held = (
            Evaluator([holdout], ctx.objectives, ctx.plants)
            .evaluate(list(candidates.values()))
            .outcomes
        )
    rows = {}
    for i, name in enumerate(names):
        c, outcome = candidates[name], tuned.outcomes[i]
        rows[name] = {
            "objective": list(outcome.values) or None,
            "scenarios": outcome.per_scenario,
            "failure": outcome.failure,
            "holdout": (list(held[i].values) or None) if held else None,
            "holdout_failure": held[i].failure if held else "",
            "gains": {k: getattr(c.gains, k).tolist() for k in ("kp", "ki", "kd")},
            "filter_tau_s": c.filter_tau,
            "anti_windup": c.anti_windup,
            **({} if c.observer_hz is None else {"observer_hz": c.observer_hz}),
        }
    return {
        "study": ctx.study.study_name,
        "objectives": [o.text for o in ctx.objectives],
        "scenarios": [p.scenario.name for p in ctx.plans],
        "holdout": None if holdout is None else holdout.scenario.name,
        "best_trial": None if best is None else best.number,
        "best_params": None if best is None else best.params,
        "candidates": rows,
    }
