"""The tuning run's PNGs, drawn from plain records, in a child process or in this one.

matplotlib's import and its drawing were a third of a 5 s study, all after the search. So
:class:`ikservo.sim.tuning.plots.Drawer` starts :func:`main` in two child processes
(:data:`CHILD`) as the search starts: each imports matplotlib and Optuna's plots
(:func:`prepare`) on the CPU the search leaves idle between its batches, then reads pictures
(:class:`StudyPicture`, :class:`StepPicture`: plain records, pickled) on its stdin and draws each
while the parent chooses on the held-out scenario and writes its files, answering a line on
stdout per picture: the PNG's name, or an empty line for a plot Optuna cannot draw yet
(:func:`draw` gives None). End of its stdin (the parent is done, or died): it exits. Ctrl-C is
left to the parent, which stops its search and still writes every output.

Each PNG is written whole (a temporary file, then renamed). The margins are fixed, in inches, for
the figures' fixed sizes and fonts (:func:`margins`), not fitted by ``tight_layout``: fitting laid
out every label twice (0.8-1.1 s of a study).

This module imports numpy and, when drawing, matplotlib and Optuna, nothing of ikservo's
simulation, so that a child starts in about half a second.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

# A child's program (python -c): the module imported, so its classes are those the pickles name
# (under python -m they would be __main__'s)
CHILD = "from ikservo.sim.tuning.drawing import main; main()"
NICE = 19  # the children's niceness: they must not slow the search they overlap
STUDY_PLOTS = ("history.png", "importances.png", "pareto_front.png")


@dataclass(frozen=True)
class StudyPicture:
    """One of Optuna's plots of the study.

    Attributes:
        name: ``history.png`` (the optimization history of objective 0 with ``lines``),
            ``importances.png`` (fANOVA) or ``pareto_front.png``.
        directions: the study's directions (``optuna.study.StudyDirection``).
        trials: its trials (``optuna.trial.FrozenTrial``).
        lines: the history's horizontal lines by label (the baselines' objective 0).
    """

    name: str
    directions: list[Any]
    trials: list[Any]
    lines: dict[str, float]


@dataclass(frozen=True)
class StepCurve:
    """A joint's step, predicted and simulated, as drawn (deg for a hinge, mm for a slide).

    Attributes:
        t: time (K,) [s].
        predicted: the linear model's response (K,).
        simulated: MuJoCo's (K,).
        target: the step's size.
        ylabel: the axis label, with the unit.
    """

    t: Array
    predicted: Array
    simulated: Array
    target: float
    ylabel: str


@dataclass(frozen=True)
class StepPicture:
    """``step_response.png``: one panel per joint, up to three columns.

    Attributes:
        curves: per joint.
        titles: per joint.
        suptitle: the figure's title.
    """

    curves: list[StepCurve]
    titles: list[str]
    suptitle: str


Picture = StudyPicture | StepPicture


def draw(picture: Picture, folder: Path) -> str | None:
    """Draw ``picture`` into ``folder``; its file name, or None if Optuna cannot draw it yet."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # titles at a fixed height: placing each above its axes' ticklabels measured them all again
    with warnings.catch_warnings(), matplotlib.rc_context({"axes.titley": 1.0}):
        warnings.simplefilter("ignore")
        try:
            fig, name = _figure(picture)
        except (ValueError, RuntimeError, ZeroDivisionError):  # e.g. no variance yet
            plt.close("all")
            return None
        tmp = folder / f".{name}.{os.getpid()}.tmp.png"
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, folder / name)
        plt.close(fig)
    return name


def draw_step_curve(ax: Any, curve: StepCurve) -> None:
    """Draw a joint's step on the matplotlib axis ``ax``."""
    ax.plot(curve.t, curve.predicted, label="predicted (linear model)")
    ax.plot(curve.t, curve.simulated, "--", label="simulated (MuJoCo)")
    ax.axhline(curve.target, color="grey", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(curve.ylabel)


def history_axes(study: Any, lines: dict[str, float]) -> Any:
    """Optuna's optimization history (objective 0) with each of ``lines`` horizontal.

    Args:
        study: the ``optuna.Study``.
        lines: by label, the value of each line (the baselines' objective 0).

    Returns:
        the matplotlib Axes.
    """
    import optuna
    from optuna.visualization import matplotlib as ovm

    target, label = _target(study)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        ax = ovm.plot_optimization_history(study, target=target, target_name=label)
    for (name, value), style in zip(lines.items(), ("--", ":", "-."), strict=False):
        ax.axhline(value, color="k", linestyle=style, linewidth=1.2, label=name)
    if lines:
        ax.legend(fontsize=8)
        complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        if min([*(t.values[0] for t in complete), *lines.values()]) > 0:
            ax.set_yscale("log")  # the baselines can lie decades above the trials
    return ax


def margins(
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


def _target(study: Any) -> tuple[Any, str]:
    """Optuna's ``target`` and its label: objective 0 of a multi-objective study."""
    if len(study.directions) > 1:
        return (lambda t: t.values[0]), "objective 0"
    return None, "Objective Value"


def _figure(picture: Picture) -> tuple[Any, str]:
    if isinstance(picture, StepPicture):
        return _step_figure(picture), "step_response.png"
    import optuna
    from optuna.visualization import matplotlib as ovm

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(directions=picture.directions)  # in memory, for the plots
    study.add_trials(picture.trials)
    target, label = _target(study)
    if picture.name == "history.png":
        ax = history_axes(study, picture.lines)
    elif picture.name == "importances.png":
        ax = ovm.plot_param_importances(study, target=target, target_name=label)
    elif picture.name == "pareto_front.png":
        ax = ovm.plot_pareto_front(study)
    else:
        raise KeyError(f"no plot named {picture.name!r}: {', '.join(STUDY_PLOTS)}")
    fig = np.ravel(np.asarray(ax, dtype=object))[0].figure
    fig.set_size_inches(8, 5)
    left = 0.8  # [in]; the importances' labels are the parameters' names
    if picture.name == "importances.png":
        left = 0.35 + 0.075 * max((len(k) for t in picture.trials for k in t.params), default=6)
    margins(fig, left=left, right=0.25, bottom=0.55, top=0.45)
    return fig, picture.name


def _step_figure(picture: StepPicture) -> Any:
    import matplotlib.pyplot as plt

    n = len(picture.curves)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.8 * rows), squeeze=False)
    for ax, curve, title in zip(axes.ravel(), picture.curves, picture.titles, strict=False):
        draw_step_curve(ax, curve)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        ax.locator_params(nbins=4)  # small panels: four ticks read as well, and draw faster
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(picture.suptitle, fontsize=9)
    margins(fig, left=0.75, right=0.2, bottom=0.55, top=0.75, wspace=0.85, hspace=1.05)
    return fig


def prepare() -> threading.Thread:
    """A drawing child's start: Ctrl-C left to the parent, the imports begun at low priority.

    matplotlib's and Optuna's plots are imported by a thread at niceness :data:`NICE` while the
    parent searches; on Linux niceness is a thread's, so the pictures, drawn after the search by
    the main thread, run at the parent's priority (elsewhere the whole child stays at ``NICE``).

    Returns:
        the importing thread (join it before drawing).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it stops the search
    importer = threading.Thread(target=_import_quietly, daemon=True)
    importer.start()
    return importer


def _import_quietly() -> None:
    os.nice(NICE)  # the search's idle CPU only
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # imported now, while the parent searches
    import optuna.visualization.matplotlib  # noqa: F401


def main() -> None:
    """The child: prepare, then draw each picture of stdin into its folder, answering its name."""
    importer = prepare()
    pictures, answers = sys.stdin.buffer, sys.stdout
    while True:
        try:
            picture, folder = pickle.load(pictures)
        except EOFError:
            return
        importer.join()
        answers.write((draw(picture, Path(folder)) or "") + "\n")
        answers.flush()
