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
  (:func:`ikservo.controllers.step_test.simulate_joint_steps`), as ``ikservo gains step`` shows one
  joint.

This module prepares them as records (:mod:`ikservo.sim.tuning.drawing`) and hands them to a
:class:`Drawer`, whose child processes draw them while this one goes on; a plot Optuna cannot draw
yet (too few trials) is left out.
"""

from __future__ import annotations

import contextlib
import dataclasses
import pickle
import queue
import subprocess
import sys
import threading
from pathlib import Path
from types import TracebackType

import optuna

from ikservo.controllers.step_size import STEP_DEG, STEP_M, default_step
from ikservo.sim.scenario.typed_q import value_from_typed
from ikservo.sim.tuning import drawing
from ikservo.sim.tuning.drawing import Picture, StepPicture, StudyPicture
from ikservo.sim.tuning.study import Context

STEP_SECONDS = 0.5
CHILDREN = 2  # drawing processes


class _Child:
    """A drawing process (``python -c`` :data:`~ikservo.sim.tuning.drawing.CHILD`) and its feeder.

    A step plot's pickle is larger than a pipe holds: written from the caller's thread, it would
    wait for the child to finish the picture it is drawing.
    """

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", drawing.CHILD],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
        )
        self.handed = 0
        self._queue: queue.SimpleQueue[bytes | None] = queue.SimpleQueue()
        self._writer = threading.Thread(target=self._write, daemon=True)
        self._writer.start()

    def hand(self, picture: Picture, folder: Path) -> None:
        """Queue ``picture`` for the child."""
        self.handed += 1
        self._queue.put(pickle.dumps((picture, str(folder)), pickle.HIGHEST_PROTOCOL))

    def answers(self) -> list[str]:
        """Its answers in order, once it has drawn all it was handed and exited."""
        assert self.proc.stdout is not None
        self._queue.put(None)
        lines = self.proc.stdout.read().decode().split("\n")[: self.handed]
        self._writer.join()
        if self.proc.wait() != 0:
            lines = lines[:-1]  # it failed: the last line may be cut short
        return lines

    def stop(self) -> None:
        """End it now (it draws nothing more)."""
        if self.proc.poll() is None:
            self.proc.kill()
        self._queue.put(None)
        self.proc.wait()

    def _write(self) -> None:
        stdin = self.proc.stdin
        assert stdin is not None
        with contextlib.suppress(OSError):  # the child ended: finish() draws the rest here
            while (data := self._queue.get()) is not None:
                stdin.write(data)
                stdin.flush()
        with contextlib.suppress(OSError):
            stdin.close()


class Drawer:
    """Draws :mod:`~ikservo.sim.tuning.drawing`'s pictures in child processes, started at once.

    Start it before the search: each child imports matplotlib meanwhile, at the lowest priority
    (:func:`~ikservo.sim.tuning.drawing.prepare`). :meth:`draw` hands a picture to the child with
    the fewest so far and returns at once; :meth:`finish` waits for them all. Two children,
    because after the search this process mostly waits for them: the step plot (which waits for
    the held-out choice and its simulations) is drawn beside the history. A picture a child did
    not draw (it could not start, or failed) is drawn here instead, so the outputs never depend on
    the children. Leaving the ``with`` block stops them.

    The children are plain ``python -c`` processes, not a ``multiprocessing`` pool: its spawned
    workers run the caller's main script again (a user's script calling ``ikservo.tune`` at its top
    level would start a study in each), and forking would copy numba's running threads.

    Args:
        children: how many; 0: draw everything here, when :meth:`draw` is called.
    """

    def __init__(self, children: int = CHILDREN) -> None:
        """Start the children (none if they cannot start: then this process draws)."""
        self._sent: list[tuple[Picture, Path, _Child | None]] = []
        self._children: list[_Child] = []
        with contextlib.suppress(OSError):
            for _ in range(children):
                self._children.append(_Child())

    def __enter__(self) -> Drawer:
        """The drawer, its children started."""
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        """Stop the children that still run."""
        for child in self._children:
            child.stop()
        self._children = []

    def draw(self, picture: Picture, folder: Path) -> None:
        """Hand ``picture`` over, to be drawn into ``folder``."""
        child = min(self._children, key=lambda c: c.handed, default=None)
        self._sent.append((picture, folder, child))
        if child is not None:
            child.hand(picture, folder)

    @staticmethod
    def _draw_here(picture: Picture, folder: Path) -> str | None:
        return drawing.draw(picture, folder)

    def finish(self) -> dict[str, Path]:
        """Wait for every picture handed over; the PNGs written, by name."""
        answers = {id(c): c.answers() for c in self._children}
        written = {}
        for picture, folder, child in self._sent:
            told = answers[id(child)] if child is not None else []
            name = told.pop(0) if told else self._draw_here(picture, folder)
            if name:
                written[name] = folder / name
        self._sent = []
        return written


def send_study_plots(
    ctx: Context, drawer: Drawer, folder: Path, trials: list[optuna.trial.FrozenTrial]
) -> None:
    """Hand ``drawer`` Optuna's plots that need no baseline: the importances, the Pareto front.

    Args:
        ctx: the study's context.
        drawer: where they are drawn.
        folder: where they are written.
        trials: the study's trials (read once by the caller).
    """
    if ctx.space.distributions():
        _send(ctx, drawer, folder, trials, "importances.png", 2, {})
    if len(ctx.study.directions) > 1:
        _send(ctx, drawer, folder, trials, "pareto_front.png", 1, {})


def send_history(
    ctx: Context,
    drawer: Drawer,
    folder: Path,
    trials: list[optuna.trial.FrozenTrial],
    lines: dict[str, float],
) -> None:
    """Hand ``drawer`` the optimization history with ``lines``.

    Args:
        ctx: the study's context.
        drawer: where it is drawn.
        folder: where it is written.
        trials: the study's trials (read once by the caller).
        lines: by name, each baseline's (first) objective on the tuning scenarios.
    """
    _send(ctx, drawer, folder, trials, "history.png", 1, lines)


def _send(
    ctx: Context,
    drawer: Drawer,
    folder: Path,
    trials: list[optuna.trial.FrozenTrial],
    name: str,
    needed: int,
    lines: dict[str, float],
) -> None:
    """Hand over plot ``name`` if the study has the ``needed`` complete trials."""
    if sum(t.state == optuna.trial.TrialState.COMPLETE for t in trials) >= needed:
        drawer.draw(StudyPicture(name, list(ctx.study.directions), trials, lines), folder)


def send_step_plot(
    ctx: Context, best: optuna.trial.FrozenTrial, drawer: Drawer, folder: Path
) -> None:
    """Simulate each joint's step with the chosen trial's gains; hand the plot to ``drawer``."""
    from ikservo.controllers.step_test import simulate_joint_steps
    from ikservo.sim.gains import step_curve

    cand = ctx.space.candidate(best.params)
    plan = ctx.plans[0]
    model, chain, g = plan.nominal, plan.chain, cand.gains
    n = chain.n
    dt = float(model.opt.timestep)  # the step test's servo runs at the physics step
    sizes = [value_from_typed(default_step(bool(h)), bool(h)) for h in chain.revolute[:n]]
    joints = [p.joint for p in ctx.plants]
    sims = simulate_joint_steps(model, chain, [g] * n, joints, sizes, STEP_SECONDS, plan.q0)
    curves, titles = [], []
    for j, plant in enumerate(ctx.plants[:n]):
        sim, hinge = sims[j], bool(chain.revolute[j])
        at_dt = dataclasses.replace(plant, dt=dt)
        curves.append(step_curve(at_dt, g, j, sim.t, sim.y, sizes[j], hinge))
        title = f"{plant.joint}: kp {g.kp[j]:.4g}, ki {g.ki[j]:.4g}, kd {g.kd[j]:.4g}"
        if sim.saturation_fraction > 0:  # the linear prediction does not hold there
            title += f"\ntorque saturated in {sim.saturation_fraction:.0%} of the steps"
        titles.append(title)
    suptitle = (
        f"trial {best.number}: a {STEP_DEG}° (hinge) or {STEP_M * 1e3:g} mm (slide) step per "
        "joint, others held, gravity compensated "
        "(both without the derivative filter: the step test's servo has none)"
    )
    drawer.draw(StepPicture(curves, titles, suptitle), folder)
