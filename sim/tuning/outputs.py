"""What a tuning run writes in its folder, and the summary it prints.

- ``best_gains.toml``: the best trial's ``[servo.gains]`` (``ikservo run SCENARIO --gains FILE``
  takes them, and its ``[servo]`` anti-windup and filter), the ``[model]`` it was tuned for, and
  in its header the ``ikservo run`` command that reproduces the trial;
  ``pole_placement_gains.toml`` and ``manual_gains.toml`` the same for the
  baselines;
- ``top_trials.csv``: the complete trials, best first (multi-objective: the Pareto front first),
  with their values, parameters, values per scenario, the objective's terms (each figure, the
  mean over scenarios and noise seeds), each joint's margins and whether they are met;
  ``failed_trials.csv``: each failed trial and its reason; ``manual_tuning.csv``: every step
  test of the manual procedure;
- ``summary.json``: what :func:`ikservo.sim.tuning.summary.compare` gives, the trial counts and this
  run's physics steps per second;
- PNGs (:mod:`ikservo.sim.tuning.plots`); ``recordings/trial_NNNNN_SCENARIO.rrd`` with ``--record``;
- ``warnings.log``: the third-party warnings kept off the terminal, when there were any.

They are written as a set under the run folders' rules (:mod:`ikservo.sim.tuning.folder`): into a
staging folder, then each renamed into place and the manifest last.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from ikservo.controllers.gains import PIDGains
from ikservo.sim.metrics.schema import strict_json
from ikservo.sim.planning.plan import Plan
from ikservo.sim.scenario.gains_file import gains_file_text, gains_table
from ikservo.sim.tuning import plots
from ikservo.sim.tuning.folder import Outputs
from ikservo.sim.tuning.kept_warnings import LOG, KeptWarnings
from ikservo.sim.tuning.margins import MARGIN_COLUMNS, MARGINS, MarginLimits
from ikservo.sim.tuning.objective import term_label
from ikservo.sim.tuning.recordings import TrialRecorder, record
from ikservo.sim.tuning.space import Candidate
from ikservo.sim.tuning.storage import dashboard_command, stored_trials
from ikservo.sim.tuning.study import FAIL_REASON, Context, Say
from ikservo.sim.tuning.summary import compare, holdout_plan
from ikservo.sim.tuning.worker import Progress

__all__ = ["TrialRecorder", "dashboard", "holdout_plan", "write_all"]


def dashboard(ctx: Context) -> str:
    """The optuna-dashboard command for this study's storage."""
    return dashboard_command(ctx.storage_name)


def write_all(
    ctx: Context,
    holdout: Plan | None,
    progress: Progress,
    say: Say,
    kept: KeptWarnings,
    drawer: plots.Drawer,
) -> tuple[dict[str, Any], dict[str, Path]]:
    """Compare, write every output, print the summary; return the summary and the files.

    The PNGs are drawn by ``drawer`` (started before the search) while the rest is computed.
    """
    with Outputs(ctx.folder) as staged:
        summary, complete, paths = _write(ctx, holdout, progress, staged, drawer)
        if kept.counts:
            paths[LOG] = staged.write_text(LOG, "\n".join(kept.lines()) + "\n")
    _print_summary(ctx, summary, complete, say)
    return summary, paths


def _write(
    ctx: Context, holdout: Plan | None, progress: Progress, staged: Outputs, drawer: plots.Drawer
) -> tuple[dict[str, Any], list[FrozenTrial], dict[str, Path]]:
    study, folder = ctx.study, ctx.folder
    trials = study.get_trials(deepcopy=False)  # the search is over: the pictures' trials
    plots.send_study_plots(ctx, drawer, staged.folder, trials)  # drawn during the comparison
    stored = ctx.baseline_outcomes
    if stored is not None:
        lines = _lines({name: o.values for name, o in stored.items()})
        plots.send_history(ctx, drawer, staged.folder, trials, lines)
    summary, best = compare(ctx, holdout)
    rows = summary["candidates"]
    if stored is None:  # a study made before the baselines' outcomes were stored
        lines = _lines({name: r["objective"] for name, r in rows.items() if name != "tuned"})
        plots.send_history(ctx, drawer, staged.folder, trials, lines)
    if best is not None:
        plots.send_step_plot(ctx, best, drawer, staged.folder)
    summary["trials"] = stored_trials(study)
    summary["this_run"] = {
        "trials": progress.told,
        "failed": progress.failed,
        "stopped_by": progress.stopped_by,
        "physics_steps": progress.physics_steps,
        "physics_steps_per_second": progress.steps_per_second if progress.told else None,
    }
    summary["dashboard"] = dashboard(ctx)
    paths: dict[str, Path] = {}

    def text(name: str, body: str) -> None:
        paths[name] = staged.write_text(name, body)

    for name, row in rows.items():
        file = "best_gains.toml" if name == "tuned" else f"{name}_gains.toml"
        cand = Candidate(
            PIDGains(**row["gains"]), row["filter_tau_s"], row["anti_windup"],
            row.get("observer_hz"),
        )  # fmt: skip
        label = (
            f"trial {best.number} of study {study.study_name}" if best and name == "tuned" else name
        )
        text(file, gains_toml(ctx, cand, label, folder / file))
    complete = _ranked(study)
    text("top_trials.csv", _trials_csv(complete, ctx))
    failed = [t for t in trials if t.state == TrialState.FAIL]
    text("failed_trials.csv", _failed_csv(failed))
    text("manual_tuning.csv", _manual_csv(ctx.baselines.manual_trials))
    text("summary.json", json.dumps(strict_json(summary), indent=2) + "\n")
    if ctx.settings.record == "best" and best is not None:
        cand = ctx.space.candidate(best.params)
        plans = ctx.plans + ([holdout] if holdout is not None else [])
        for rel in record(staged.folder, plans, ctx, [best.number], [cand]):
            staged.names.append(rel)
            paths[rel] = folder / rel
    for name, path in drawer.finish().items():
        staged.names.append(name)
        paths[name] = folder / path.name
    return summary, complete, paths


def _lines(objectives: dict[str, Any]) -> dict[str, float]:
    """The history's lines: each baseline's first objective, by its name in words."""
    return {name.replace("_", " "): v[0] for name, v in objectives.items() if v}


def gains_toml(ctx: Context, c: Candidate, label: str, path: Path) -> str:
    """A gains file: the command that reproduces a run with it, [servo] options, [servo.gains]."""
    first = ctx.plans[0].scenario.name
    sets = " ".join(f"--set {s}" for s in ctx.settings.overrides)
    command = f"ikservo run {first} --gains {path}" + (f" {sets}" if sets else "")
    objectives = "; ".join(o.text for o in ctx.objectives)
    header = (
        f"# {label}: the servo of ikservo tune\n# objectives: {objectives}\n"
        f"# `--gains` takes the whole [servo] below; reproduce the tuned run with:\n#   {command}\n"
    )
    servo: dict[str, Any] = {
        "anti_windup": c.anti_windup,
        "filter_tau": c.filter_tau,
        "gains": gains_table(c.gains),
    }
    if c.observer_hz is not None:  # searched: the file says which observer the servo had
        on = c.observer_hz > 0
        servo["observer"] = (
            {"type": "momentum", "bandwidth": c.observer_hz} if on else {"type": "none"}
        )
    return gains_file_text(ctx.plans[0].scenario.model.name, servo, header)  # names the model


def _ranked(study: optuna.Study) -> list[FrozenTrial]:
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if len(study.directions) == 1:
        return sorted(complete, key=lambda t: (t.value, t.number))
    front = {t.number for t in study.best_trials}
    return sorted(complete, key=lambda t: (t.number not in front, t.values[0], t.number))


def _trials_csv(trials: list[FrozenTrial], ctx: Context) -> str:
    """The complete trials: values, parameters, per-scenario values, terms, margins, feasible."""
    params = list(ctx.space.distributions())
    scenarios = [p.scenario.name for p in ctx.plans]
    terms = list(dict.fromkeys(term_label(t) for o in ctx.objectives for t in o.terms))
    joints = [p.joint for p in ctx.plants]
    limits = MarginLimits.of(ctx.settings)
    k = len(ctx.objectives)
    out = io.StringIO()
    w = csv.writer(out)
    w.writerow(
        [
            "trial",
            *(f"objective_{i}" for i in range(k)),
            *params,
            *(f"{s}_objective_{i}" for s in scenarios for i in range(k)),
            *terms,
            *(f"{j}_{m}" for j in joints for m in MARGIN_COLUMNS),
            "margins_met",
        ]
    )
    for t in trials:
        per = t.user_attrs.get("scenarios", {})
        figures = t.user_attrs.get("terms", {})
        margins = t.user_attrs.get(MARGINS, {})
        w.writerow(
            [
                t.number,
                *t.values,
                *(t.params.get(p, "") for p in params),
                *(v for s in scenarios for v in per.get(s, [""] * k)),
                *(figures.get(term, "") for term in terms),
                *(v for j in joints for v in margins.get(j, [""] * len(MARGIN_COLUMNS))),
                limits.met(margins),
            ]
        )
    return out.getvalue()


def _failed_csv(trials: list[FrozenTrial]) -> str:
    out = io.StringIO()
    w = csv.writer(out)
    w.writerow(["trial", "reason", "params"])
    for t in trials:
        reason = t.user_attrs.get(FAIL_REASON) or "its worker died (stale heartbeat): queued again"
        w.writerow([t.number, reason, json.dumps(t.params)])
    return out.getvalue()


def _manual_csv(trials: dict[str, list[dict[str, Any]]]) -> str:
    out = io.StringIO()
    w = csv.writer(out)
    keys = [
        "stage",
        "kp",
        "ki",
        "kd",
        "accepted",
        "peak",
        "overshoot_pct",
        "settling_time_s",
        "steady_state_error_rad",
    ]
    w.writerow(["joint", *keys])
    for joint, rows in trials.items():
        for row in rows:
            w.writerow([joint, *(row[k] for k in keys)])
    return out.getvalue()


def _fmt(values: list[float] | None, failure: str) -> str:
    if values is None:
        return "failed" if failure else "-"
    return " / ".join(f"{v:.5g}" for v in values)


def _print_summary(ctx: Context, s: dict[str, Any], ranked: list[FrozenTrial], say: Say) -> None:
    t = s["trials"]
    say(
        f"study {s['study']}: {t['complete']} complete, {t['fail']} failed, "
        f"{t['running']} running, {t['waiting']} waiting; objective(s): "
        + "; ".join(s["objectives"])
    )
    rows = s["candidates"]
    names = list(rows)
    heads = {
        "tuned": f"tuned (trial {s['best_trial']})",
        "pole_placement": "pole placement",
        "manual": "manual procedure",
    }
    say(f"{'':<28}" + "".join(f"{heads[n]:>22}" for n in names))
    for scen in s["scenarios"]:
        say(
            f"{scen:<28}"
            + "".join(f"{_fmt(rows[n]['scenarios'].get(scen), ''):>22}" for n in names)
        )
    say(
        f"{'mean over the scenarios':<28}"
        + "".join(f"{_fmt(rows[n]['objective'], rows[n]['failure']):>22}" for n in names)
    )
    if s["holdout"]:
        label = f"held out: {s['holdout']}"
        say(
            f"{label:<28}"
            + "".join(f"{_fmt(rows[n]['holdout'], rows[n]['holdout_failure']):>22}" for n in names)
        )
    else:
        say("no held-out scenario for this arm (give --holdout)")
    for n in names:
        for key in ("failure", "holdout_failure"):
            if rows[n][key]:
                say(f"  {heads[n]}: {rows[n][key]}")
    if ranked:
        say(
            "top trials: "
            + ", ".join(f"{tr.number} ({_fmt(list(tr.values), '')})" for tr in ranked[:5])
        )
    run = s["this_run"]
    if run["trials"]:
        say(
            f"this run: {run['trials']} trials, {run['failed']} failed, "
            f"{run['physics_steps_per_second']:,.0f} physics steps/s (sampler and storage included)"
            + (f"; stopped: {run['stopped_by']}" if run["stopped_by"] else "")
        )
    say(f"wrote {ctx.folder}/ (best_gains.toml, top_trials.csv, summary.json, PNGs)")
    say(f"open the study: {s['dashboard']}")
