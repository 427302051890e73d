"""The work behind ``ikservo gains``: gains files, one joint's step checked, and its plot.

:func:`read_gains` reads a gains file for a model; :func:`check_step` steps one joint in MuJoCo
(the others held, gravity compensated) and predicts the same step from the linear model;
:func:`step_curve` gives the two as drawn (the tuning run's ``step_response.png`` draws one per
joint, with :mod:`ikservo.sim.tuning.drawing`, which keeps the drawing free of the simulation's
imports), :func:`draw_step` draws them on a matplotlib axis and :func:`plot_step` writes one
joint's PNG. Positions are in rad for a hinge and in m for a slide; the command line
(:mod:`ikservo.sim.cli.gains_commands`) converts what is typed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ikservo.controllers.gains import PIDGains
from ikservo.controllers.placement import JointPlant, joint_plants
from ikservo.ik.chain import Chain
from ikservo.models.errors import UnknownNameError, shown_path
from ikservo.models.loader import keyframe_qpos
from ikservo.sim.scenario.gains_file import read_gains_file
from ikservo.sim.scenario.schema import prefix
from ikservo.sim.tuning.drawing import StepCurve, draw_step_curve

if TYPE_CHECKING:
    import mujoco

    from ikservo.controllers.design import LoopPrediction
    from ikservo.controllers.step_test import StepResponse

Array = npt.NDArray[np.float64]


def home_q(model: mujoco.MjModel, chain: Chain) -> Array:
    """The chain's configuration at the model's ``home`` keyframe, else at qpos0 [rad, m]."""
    try:
        return keyframe_qpos(model)[chain.qpos_adr]
    except UnknownNameError:
        return np.asarray(model.qpos0[chain.qpos_adr], dtype=np.float64)


@dataclass(frozen=True)
class FileGains:
    """The gains of a gains file, checked for a model.

    Attributes:
        gains: kp, ki, kd, n each [N·m/rad, N·m/(rad·s), N·m·s/rad; slides N/m, ...].
        options: the other ``[servo]`` keys the file sets (``anti_windup``, ...), dotted
            within ``servo``; the step test runs the servo's defaults, not these.
    """

    gains: PIDGains
    options: tuple[str, ...]


def read_gains(path: str, model: str, n: int) -> FileGains:
    """Read a gains file (:mod:`~ikservo.sim.scenario.gains_file`) for ``model``'s n joints.

    Args:
        path: the gains file.
        model: the model the gains are for, as the command line names it (``MODEL``).
        n: the model's joint count.

    Raises:
        ConfigError: ``file: key: what is allowed``: the file is unreadable or not a gains file,
            it was made for another model, or its gains are not n numbers ≥ 0 each.
    """
    found = read_gains_file(path)
    found.check_model(shown_path(path), model, "the MODEL argument")
    assert found.servo.gains is not None  # GainsFile.check
    where = prefix(shown_path(path), "servo.gains")
    gains = PIDGains.from_mapping(found.servo.gains, n, where=where)
    return FileGains(gains, tuple(k for k in found.present if k != "gains"))


@dataclass(frozen=True)
class StepCheck:
    """One joint's step, predicted by the linear model and simulated in MuJoCo.

    Attributes:
        plant: the joint's linear plant at the physics step.
        predicted: the linear prediction (python-control's ``step_info`` and the margins).
        simulated: the MuJoCo step (the others held, gravity compensated).
    """

    plant: JointPlant
    predicted: LoopPrediction
    simulated: StepResponse


def check_step(
    model: mujoco.MjModel, chain: Chain, gains: PIDGains, k: int, size: float, duration: float,
    q: Array,
) -> StepCheck:  # fmt: skip
    """Step joint k by ``size`` [rad, or m for a slide] from q (n,) for ``duration`` [s].

    The prediction is at the physics step, as the step test's servo runs.
    """
    from ikservo.controllers.design import predict  # python-control: ~1.7 s, only for this
    from ikservo.controllers.step_test import simulate_joint_step

    joint = chain.joint_names[k]
    plant = joint_plants(model, chain, q, float(model.opt.timestep))[k]
    predicted = predict(plant, float(gains.kp[k]), float(gains.ki[k]), float(gains.kd[k]))
    simulated = simulate_joint_step(model, chain, gains, joint, size, duration, q)
    return StepCheck(plant, predicted, simulated)


def step_curve(
    plant: Any, gains: PIDGains, k: int, t: Array, y: Array, size: float, hinge: bool
) -> StepCurve:
    """Joint k's step as drawn, in deg (hinge) or mm (slide).

    The linear prediction at the plant's period, the simulated response y (t) [rad or m] and
    the step ``size`` [rad or m].
    """
    from ikservo.controllers.design import loop_model, step_response

    m = loop_model(plant, float(gains.kp[k]), float(gains.ki[k]), float(gains.kd[k]))
    predicted = step_response(m.A, m.B_r, m.C, len(t))  # t: from 0 at the plant's period
    scale, unit = (np.degrees(1.0), "deg") if hinge else (1e3, "mm")
    return StepCurve(
        np.asarray(t, dtype=np.float64), scale * predicted * size, scale * np.asarray(y),
        float(scale * size), f"{plant.joint} displacement [{unit}]",
    )  # fmt: skip


def draw_step(
    ax: Any, plant: Any, gains: PIDGains, k: int, t: Array, y: Array, size: float, hinge: bool
) -> None:
    """Draw joint k's step (:func:`step_curve`) on the matplotlib axis ``ax``."""
    draw_step_curve(ax, step_curve(plant, gains, k, t, y, size, hinge))


def plot_step(png: Path, check: StepCheck, gains: PIDGains, k: int, hinge: bool) -> None:
    """Write joint k's step (:func:`draw_step`) as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sim = check.simulated
    fig, ax = plt.subplots(figsize=(7, 4))
    draw_step(ax, check.plant, gains, k, sim.t, sim.y, sim.size, hinge)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)
