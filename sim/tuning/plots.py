"""The PNGs of a tuning run: Optuna's plots and the best servo's predicted and simulated steps.

- ``history.png``: ``optuna.visualization.matplotlib.plot_optimization_history`` (the first
  objective when there are several), with the baselines' values on the tuning scenarios as
  horizontal lines (pole placement, the manual procedure);
- ``importances.png``: ``plot_param_importances`` (fANOVA), once two trials are complete;
- ``pareto_front.png``: ``plot_pareto_front``, for a multi-objective study;
- ``step_response.png``: a step of each joint (the default of ``ikservo gains step``,
  :mod:`ikservo.controllers.step_size`) with the best gains, the others held and gravity
  compensated: predicted by the linear model (:func:`ikservo.controllers.design.loop_model`, the
  step test's servo: at the physics step, no derivative filter) against simulated in MuJoCo
  (:func:`ikservo.controllers.step_test.simulate_joint_step`), as ``ikservo gains step`` shows one
  joint.

Each is written whole (a temporary file, then renamed); a plot Optuna cannot draw yet (too few
trials) is left out. The margins are fixed, in inches, for the figures' fixed sizes and fonts
(:func:`_margins`), not fitted by ``tight_layout``: fitting laid out every label twice and was
0.8-1.1 s of a 5 s study.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import optuna

from ikservo.controllers.step_size import STEP_DEG, STEP_M, default_step
from ikservo.sim.scenario.typed_q import value_from_typed
from ikservo.sim.tuning.study import Context

STEP_SECONDS = 0.5


def write(
    ctx: Context,
    best: optuna.trial.FrozenTrial | None,
    folder: Path,
    baselines: dict[str, float] | None = None,
) -> dict[str, Path]:
    """Write the PNGs that can be drawn into ``folder``; return them by name.

    Args:
        ctx: the study's context.
        best: the chosen trial (its step responses), or None.
        folder: where to write.
        baselines: by name, each baseline's (first) objective on the tuning scenarios: the
            history's horizontal lines.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.visualization import matplotlib as ovm

    study, out = ctx.study, {}
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    multi = len(study.directions) > 1
    target = (lambda t: t.values[0]) if multi else None
    label = "objective 0" if multi else "Objective Value"

    def history() -> Any:
        return history_axes(study, baselines or {})

    def importances() -> Any:
        return ovm.plot_param_importances(study, target=target, target_name=label)

    names = ctx.space.distributions()
    left = 0.35 + 0.075 * max(map(len, names), default=0)  # the importances' name labels [in]
    drawings: list[tuple[str, Callable[[], Any], int, float]] = [("history.png", history, 1, 0.8)]
    if names:
        drawings.append(("importances.png", importances, 2, left))
    if multi:
        drawings.append(("pareto_front.png", lambda: ovm.plot_pareto_front(study), 1, 0.8))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, draw, needed, left_in in drawings:
            if len(complete) < needed:
                continue
            try:
                ax = draw()
            except (ValueError, RuntimeError, ZeroDivisionError):  # e.g. no variance yet
                plt.close("all")
                continue
            fig = np.ravel(np.asarray(ax, dtype=object))[0].figure
            fig.set_size_inches(8, 5)
            _margins(fig, left=left_in, right=0.25, bottom=0.55, top=0.45)
            out[name] = _save(fig, folder / name)
            plt.close(fig)
    if best is not None:
        out["step_response.png"] = _step_plot(ctx, best, folder)
    return out


def history_axes(study: optuna.Study, baselines: dict[str, float]) -> Any:
    """Optuna's optimization history (objective 0) with each baseline as a horizontal line.

    Args:
        study: the study.
        baselines: by label, the value of each line (the baselines' objective 0).

    Returns:
        the matplotlib Axes.
    """
    from optuna.visualization import matplotlib as ovm

    multi = len(study.directions) > 1
    target = (lambda t: t.values[0]) if multi else None
    label = "objective 0" if multi else "Objective Value"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        ax = ovm.plot_optimization_history(study, target=target, target_name=label)
    for (name, value), style in zip(baselines.items(), ("--", ":", "-."), strict=False):
        ax.axhline(value, color="k", linestyle=style, linewidth=1.2, label=name)
    if baselines:
        ax.legend(fontsize=8)
        values = [t.values[0] for t in study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))]
        if min([*values, *baselines.values()]) > 0:
            ax.set_yscale("log")  # the baselines can lie decades above the trials
    return ax


def _margins(
    fig: Any,
    left: float,
    right: float,
    bottom: float,
    top: float,
    wspace: float = 0.0,
    hspace: float = 0.0,
) -> None:
    """Place the axes of ``fig`` with fixed margins and gaps between them [in]."""
    fig.set_layout_engine("none")  # Optuna's history asks for tight_layout at every draw
    width, height = fig.get_size_inches()
    grid = fig.axes[0].get_subplotspec().get_gridspec() if fig.axes else None
    rows, cols = grid.get_geometry() if grid is not None else (1, 1)
    cell_w = (width - left - right - (cols - 1) * wspace) / cols
    cell_h = (height - bottom - top - (rows - 1) * hspace) / rows
    fig.subplots_adjust(
        left=left / width,
        right=1 - right / width,
        bottom=bottom / height,
        top=1 - top / height,
        wspace=wspace / cell_w,
        hspace=hspace / cell_h,
    )


def _save(fig: Any, path: Path) -> Path:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)
    return path


def _step_plot(ctx: Context, best: optuna.trial.FrozenTrial, folder: Path) -> Path:
    import matplotlib.pyplot as plt

    from ikservo.controllers.step_test import simulate_joint_steps
    from ikservo.sim.gains import draw_step

    cand = ctx.space.candidate(best.params)
    plan = ctx.plans[0]
    model, chain, g = plan.nominal, plan.chain, cand.gains
    n = chain.n
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.8 * rows), squeeze=False)
    dt = float(model.opt.timestep)  # the step test's servo runs at the physics step
    sizes = [value_from_typed(default_step(bool(h)), bool(h)) for h in chain.revolute[:n]]
    joints = [p.joint for p in ctx.plants]
    sims = simulate_joint_steps(model, chain, [g] * n, joints, sizes, STEP_SECONDS, plan.q0)
    for j, (ax, plant) in enumerate(zip(axes.ravel(), ctx.plants, strict=False)):
        hinge, size, sim = bool(chain.revolute[j]), sizes[j], sims[j]
        at_dt = dataclasses.replace(plant, dt=dt)
        draw_step(ax, at_dt, g, j, sim.t, sim.y, size, hinge)
        title = f"{plant.joint}: kp {g.kp[j]:.4g}, ki {g.ki[j]:.4g}, kd {g.kd[j]:.4g}"
        if sim.saturation_fraction > 0:  # the linear prediction does not hold there
            title += f"\ntorque saturated in {sim.saturation_fraction:.0%} of the steps"
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(
        f"trial {best.number}: a {STEP_DEG}° (hinge) or {STEP_M * 1e3:g} mm (slide) step per "
        "joint, others held, gravity compensated "
        "(both without the derivative filter: the step test's servo has none)",
        fontsize=9,
    )
    _margins(fig, left=0.75, right=0.2, bottom=0.55, top=0.75, wspace=0.85, hspace=1.05)
    path = _save(fig, folder / "step_response.png")
    plt.close(fig)
    return path
