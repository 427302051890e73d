"""What ``ikservo gains design`` and ``gains step`` do (:mod:`sim.cli.gains` declares options).

``design`` prints a table per joint and writes a TOML snippet (``[servo.gains]``) that a scenario
file accepts; ``step`` runs one joint's step in MuJoCo and prints predicted against simulated
metrics, with a PNG plot. Hinge positions are typed in deg; a slide's (the Stanford arm's boom) in
m, and its inertia and gains are in kg, N/m, N/(m·s) and N·s/m.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ikservo.controllers.gains import PIDGains
from ikservo.controllers.placement import joint_plants
from ikservo.ik.chain import Chain
from ikservo.models.errors import ConfigError, UnknownNameError, shown_path
from ikservo.models.loader import keyframe_qpos, load
from ikservo.sim.cli.args import require
from ikservo.sim.cli.gains import STEP_DEG, STEP_M
from ikservo.sim.runs.files import output_file, write_text_atomic
from ikservo.sim.scenario.typed_q import q_from_typed, typed_from_q

if TYPE_CHECKING:
    import mujoco

Array = npt.NDArray[np.float64]
MAX_STEP_TEST_STEPS = 1_000_000  # a step test is a Python loop of ~20 µs per physics step
UNITS = {  # joint kind -> inertia, Kp, Ki, Kd
    True: ("kg·m²", "N·m/rad", "N·m/(rad·s)", "N·m·s/rad"),
    False: ("kg", "N/m", "N/(m·s)", "N·s/m"),
}


def _configuration(args: argparse.Namespace, model: mujoco.MjModel, chain: Chain) -> Array:
    if args.q is None:
        try:
            return keyframe_qpos(model)[chain.qpos_adr]
        except UnknownNameError:
            return np.asarray(model.qpos0[chain.qpos_adr], dtype=np.float64)
    if len(args.q) != chain.n:
        raise ConfigError(f"--q: the model has {chain.n} joints, got {len(args.q)} values")
    return q_from_typed(args.q, chain.revolute)


def shown_q(q: Array, chain: Chain) -> str:
    """A configuration as the user types it: hinges in deg, slides in m (``[0.00, 90.00, 0.7]``)."""
    parts = [
        f"{v:.2f}" if hinge else f"{v:.4g}"
        for v, hinge in zip(typed_from_q(q, chain.revolute), chain.revolute, strict=True)
    ]
    return "[" + ", ".join(parts) + "]"


def _period(args: argparse.Namespace, model: mujoco.MjModel) -> float:
    dt = float(model.opt.timestep) if args.dt is None else args.dt
    steps = dt / model.opt.timestep
    if dt <= 0 or abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise ConfigError(
            f"--dt {dt}: the servo period must be a whole multiple of the physics timestep "
            f"{model.opt.timestep} s"
        )
    return dt


def _fmt(x: float, spec: str) -> str:
    return format(x, spec) if math.isfinite(x) else "inf" if x > 0 else "nan"


def design(args: argparse.Namespace) -> int:
    """``gains design``: place the poles, print the table, write the TOML; return 0."""
    out = output_file(args.out, "--out")  # before the work, so that a bad --out costs nothing
    for name, values in (("--bandwidth", args.bandwidth), ("--damping", args.damping)):
        for value in values:
            require(name, value, gt=0.0)
    require("--filter-tau", args.filter_tau, ge=0.0)
    from ikservo.controllers.design import design  # python-control: ~1.7 s, only for these commands

    loaded = load(args.model)
    chain = Chain.from_model(loaded.model)
    q = _configuration(args, loaded.model, chain)
    dt = _period(args, loaded.model)
    for name, values in (("--bandwidth", args.bandwidth), ("--damping", args.damping)):
        if len(values) not in (1, chain.n):
            raise ConfigError(
                f"{name}: give 1 value or {chain.n} (one per joint), got {len(values)}"
            )
    plants = joint_plants(loaded.model, chain, q, dt)
    gains, predictions = design(plants, args.bandwidth, args.damping, args.filter_tau)
    slides = not chain.revolute.all()
    where = "q [deg, slides in m]" if slides else "q [deg]"
    print(f"{loaded.name}: pole placement at the configuration {where} = {shown_q(q, chain)}")
    print(
        f"{'joint':<6} {'J' if slides else 'J kg.m2':>8} {'Kp':>10} {'Ki':>11} {'Kd':>9} "
        f"{'overshoot%':>10} {'settle s':>8} {'GM':>7} {'PM deg':>7} {'disk a':>7} {'DGM':>6} "
        f"{'DPM deg':>7}"
    )
    for plant, p in zip(plants, predictions, strict=True):
        print(
            f"{p.joint:<6} {plant.inertia:8.4f} {p.kp:10.2f} {p.ki:11.2f} {p.kd:9.3f} "
            f"{_fmt(p.overshoot, '10.1f')} {_fmt(p.settling_time, '8.3f')} "
            f"{_fmt(p.gain_margin, '7.2f')} {_fmt(p.phase_margin, '7.1f')} "
            f"{_fmt(p.disk_margin, '7.2f')} {_fmt(p.disk_gain_margin, '6.2f')} "
            f"{_fmt(p.disk_phase_margin, '7.1f')}"
        )
    if slides:
        names = ", ".join(
            n for n, r in zip(chain.joint_names, chain.revolute, strict=True) if not r
        )
        hinge, slide = (", ".join(UNITS[kind]) for kind in (True, False))
        print(f"units (J, Kp, Ki, Kd): hinges {hinge}; slides ({names}) {slide}")
    print("GM < 1 is a gain-reduction margin (the loop is only conditionally stable).")
    text = (
        f"# ikservo gains design {loaded.name} --bandwidth {' '.join(map(str, args.bandwidth))}"
        f" --damping {' '.join(map(str, args.damping))}\n" + gains.to_toml()
    )
    write_text_atomic(out, text)
    print(f"wrote {out} ([servo.gains], accepted by scenario files and `ikservo gains step`)")
    return 0


def read_gains(path: str, n: int) -> PIDGains:
    """Read a gains file (see :func:`~.scenario.read_gains_table`) for a chain of n joints.

    Raises:
        ConfigError: the file is unreadable, or its gains are not n numbers ≥ 0 each.
    """
    from ikservo.sim.scenario.scenario import read_gains_table

    return PIDGains.from_mapping(
        read_gains_table(path), n, where=f"{shown_path(path)}: servo.gains"
    )


def step(args: argparse.Namespace) -> int:
    """``gains step``: one joint's step, predicted against simulated; return 0."""
    png = output_file(args.png or f"step_{args.joint}.png", "--png")
    require("--duration", args.duration, gt=0.0)
    if args.size == 0:
        raise ConfigError("--size: must be a non-zero step [deg, or m for a slide], got 0")
    from ikservo.controllers.design import predict
    from ikservo.controllers.step_test import simulate_joint_step

    loaded = load(args.model)
    model = loaded.model
    steps = args.duration / model.opt.timestep
    if steps > MAX_STEP_TEST_STEPS:
        longest = MAX_STEP_TEST_STEPS * model.opt.timestep
        raise ConfigError(
            f"--duration: at most {longest:g} s ({MAX_STEP_TEST_STEPS:.0e} physics steps of "
            f"{model.opt.timestep:g} s), got {args.duration:g}"
        )
    chain = Chain.from_model(model)
    if args.joint not in chain.joint_names:
        raise UnknownNameError("joint", args.joint, list(chain.joint_names))
    k = chain.joint_names.index(args.joint)
    hinge = bool(chain.revolute[k])
    gains = read_gains(args.gains, chain.n)
    q = _configuration(args, model, chain)
    typed = args.size if args.size is not None else STEP_DEG if hinge else STEP_M
    size, unit = (math.radians(typed), "deg") if hinge else (typed, "m")
    plant = joint_plants(model, chain, q, float(model.opt.timestep))[k]
    predicted = predict(plant, float(gains.kp[k]), float(gains.ki[k]), float(gains.kd[k]))
    sim = simulate_joint_step(model, chain, gains, args.joint, size, args.duration, q)
    print(f"{loaded.name} {args.joint}: {typed:g} {unit} step, others held, gravity compensated")
    print(f"{'metric':<22} {'predicted':>10} {'simulated':>10}")
    for label, a, b in (
        ("rise time [s]", predicted.rise_time, sim.rise_time),
        ("settling time [s]", predicted.settling_time, sim.settling_time),
        ("overshoot [%]", predicted.overshoot, sim.overshoot),
    ):
        print(f"{label:<22} {_fmt(a, '10.4f')} {_fmt(b, '10.4f')}")
    error_unit = "rad" if hinge else "m"
    print(f"{'steady-state error':<22} {'':>10} {sim.steady_state_error:10.2e} {error_unit}")
    if sim.saturation_fraction > 0:
        print(
            f"the torque saturated in {sim.saturation_fraction:.1%} of the steps: the linear "
            "prediction does not hold there (try a smaller --size)"
        )
    _plot(png, plant, gains, k, sim.t, sim.y, size, hinge)
    print(f"wrote {png}")
    return 0


def draw_step(
    ax: Any, plant: Any, gains: PIDGains, k: int, t: Array, y: Array, size: float, hinge: bool
) -> None:
    """Draw joint k's step response on ``ax``, in deg (hinge) or mm (slide).

    The linear prediction at the plant's period, the simulated response y (t) [rad or m] and
    the step ``size`` [rad or m].
    """
    import control

    from ikservo.controllers.design import loops

    _, T = loops(plant, float(gains.kp[k]), float(gains.ki[k]), float(gains.kd[k]))
    response = control.step_response(T, timepts=t)
    shown, unit = (np.degrees, "deg") if hinge else (lambda x: 1e3 * np.asarray(x), "mm")
    ax.plot(t, shown(np.squeeze(response.outputs) * size), label="predicted (python-control)")
    ax.plot(t, shown(y), "--", label="simulated (MuJoCo)")
    ax.axhline(float(shown(size)), color="grey", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{plant.joint} displacement [{unit}]")


def _plot(
    png: Path, plant: Any, gains: PIDGains, k: int, t: Array, y: Array, size: float, hinge: bool
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    draw_step(ax, plant, gains, k, t, y, size, hinge)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)
