"""The result of a study beside its baselines: the best trial, and all three on every scenario.

The best trial is chosen on the held-out scenario, not on the training score: the
:data:`SHORTLIST` best trials that meet the stability margins (:mod:`ikservo.sim.tuning.margins`)
by training score are run on the held-out scenario, and the best there is the result (of a
multi-objective study, the shortlist is the feasible Pareto front's trials nearest the utopia
point once each objective is scaled to [0, 1], a knee, and the held-out values choose the same
way). Without a held-out scenario, the best by training score; when no trial meets the margins,
the shortlist is the least infeasible trials (``summary.json`` says so). The tuned servo and
the two baselines (:mod:`ikservo.sim.tuning.baselines`) are then evaluated again on the tuning
scenarios, with the same objectives and noise seeds, in one batch per scenario.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from ikservo.models.errors import ConfigError, UnknownNameError
from ikservo.sim.planning.plan import Plan
from ikservo.sim.tuning.evaluate import Evaluator, Outcome
from ikservo.sim.tuning.margins import MARGINS, MarginLimits
from ikservo.sim.tuning.space import Candidate
from ikservo.sim.tuning.study import Context, arm_of, plan_scenarios

PREFERRED_HOLDOUT = "figure_eight"
SHORTLIST = 8  # trials, best by training score, that the held-out scenario chooses from


def _knee_order(values: np.ndarray) -> list[int]:
    """Indices ordered by distance to the utopia point, each column scaled to [0, 1]."""
    low, high = values.min(0), values.max(0)
    scaled = (values - low) / np.where(high > low, high - low, 1.0)
    return [int(i) for i in np.argsort(np.linalg.norm(scaled, axis=1), kind="stable")]


def _front(trials: list[FrozenTrial]) -> list[FrozenTrial]:
    """The non-dominated trials (all objectives minimised)."""
    v = np.array([t.values for t in trials], dtype=np.float64)
    keep = [
        t
        for i, t in enumerate(trials)
        if not np.any(np.all(v <= v[i], axis=1) & np.any(v < v[i], axis=1))
    ]
    return keep


def shortlist(study: optuna.Study, limits: MarginLimits) -> tuple[list[FrozenTrial], bool]:
    """The trials the held-out scenario chooses from, best first; and whether they are feasible.

    Single objective: the :data:`SHORTLIST` best feasible trials; several: the feasible Pareto
    front's, knee first. With no feasible trial, the :data:`SHORTLIST` least infeasible (the
    violations summed), then by the first objective.
    """
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    feasible = [t for t in complete if limits.met(t.user_attrs.get(MARGINS))]
    if not feasible and complete:  # the least violation first, then the training score
        ranked = sorted(complete, key=lambda t: (_violation(t, limits), t.values[0], t.number))
        return ranked[:SHORTLIST], False
    pool = feasible
    if not pool:
        return [], False
    if len(study.directions) == 1:
        ranked = sorted(pool, key=lambda t: (t.value, t.number))
    else:
        front = _front(pool)
        ranked = [front[i] for i in _knee_order(np.array([t.values for t in front]))]
    return ranked[:SHORTLIST], bool(feasible)


def _violation(t: FrozenTrial, limits: MarginLimits) -> float:
    """A trial's constraint violations summed (0: feasible)."""
    margins = t.user_attrs.get(MARGINS)
    return sum(max(v, 0.0) for v in limits.violations(margins)) if margins else math.inf


def best_trial(study: optuna.Study, limits: MarginLimits) -> FrozenTrial | None:
    """The best trial by training score alone (the first of :func:`shortlist`); None if none."""
    ranked, _ = shortlist(study, limits)
    return ranked[0] if ranked else None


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


def compare(ctx: Context, holdout: Plan | None) -> tuple[dict[str, Any], FrozenTrial | None]:
    """Choose the best trial, then the three candidates on the tuning and held-out scenarios.

    Only the held-out scenario is simulated here: on the tuning scenarios the tuned servo's
    outcome is its trial's, the baselines' the one stored with the study (what an older study does
    not keep is simulated again).

    Returns:
        the summary (JSON-ready) and the chosen trial (None when no trial completed).
    """
    limits = MarginLimits.of(ctx.settings)
    short, feasible = shortlist(ctx.study, limits)
    baselines = ctx.baselines.candidates
    S = ctx.evaluator.noise_seeds
    held: dict[str, Outcome] = {}
    best = short[0] if short else None
    shortlisted: list[dict[str, Any]] = []
    if holdout is not None:
        cands = [ctx.space.candidate(t.params) for t in short] + list(baselines.values())
        out = Evaluator([holdout], ctx.objectives, ctx.plants, S).evaluate(cands).outcomes
        held = dict(zip(baselines, out[len(short) :], strict=True))
        ok = [i for i in range(len(short)) if not out[i].failure]
        if ok:
            best = short[ok[_knee_order(np.array([out[i].values for i in ok]))[0]]]
            held["tuned"] = out[short.index(best)]
        shortlisted = [
            {"trial": t.number, "objective": list(t.values),
             "holdout": list(out[i].values) or None, "holdout_failure": out[i].failure}
            for i, t in enumerate(short)
        ]  # fmt: skip
    candidates: dict[str, Candidate] = {}
    if best is not None:
        candidates["tuned"] = ctx.space.candidate(best.params)
    candidates.update(baselines)
    outcomes = dict(ctx.baseline_outcomes or {})  # stored with the study
    told = None if best is None else Outcome.of_trial(best)  # as its worker told it
    if told is not None:
        outcomes["tuned"] = told
    missing = [name for name in candidates if name not in outcomes]  # an older study's
    if missing:
        again = ctx.evaluator.evaluate([candidates[name] for name in missing]).outcomes
        outcomes.update(zip(missing, again, strict=True))
    rows = {}
    for name, c in candidates.items():
        outcome, h = outcomes[name], held.get(name)
        rows[name] = {
            "objective": list(outcome.values) or None,
            "scenarios": outcome.per_scenario,
            "terms": outcome.terms,
            "margins": outcome.margins,
            "failure": outcome.failure,
            "holdout": (list(h.values) or None) if h else None,
            "holdout_failure": h.failure if h else "",
            "gains": {k: getattr(c.gains, k).tolist() for k in ("kp", "ki", "kd")},
            "filter_tau_s": c.filter_tau,
            "anti_windup": c.anti_windup,
            **({} if c.observer_hz is None else {"observer_hz": c.observer_hz}),
        }
    summary = {
        "study": ctx.study.study_name,
        "objectives": [o.text for o in ctx.objectives],
        "scenarios": [p.scenario.name for p in ctx.plans],
        "noise_seeds": S,
        "margins": {"min_gain_margin_db": limits.min_gain_margin_db,
                    "min_phase_margin_deg": limits.min_phase_margin_deg},
        "holdout": None if holdout is None else holdout.scenario.name,
        "best_trial": None if best is None else best.number,
        "best_params": None if best is None else best.params,
        "chosen_by": _chosen_by(holdout, feasible, len(short)),
        "shortlist": shortlisted,
        "candidates": rows,
    }  # fmt: skip
    return summary, best


def _chosen_by(holdout: Plan | None, feasible: bool, n: int) -> str:
    among = f"the {n} best trials" + ("" if feasible else " (none met the margins)")
    if holdout is None:
        return f"training score ({among}; no held-out scenario)"
    return f"held-out {holdout.scenario.name}, among {among} by training score"
