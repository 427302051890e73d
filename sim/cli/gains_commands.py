"""``ikservo gains design`` and ``gains step``: their options checked, their results printed.

:mod:`ikservo.sim.cli.gains` declares the options. ``design`` prints a table per joint and writes a
TOML snippet (``[servo.gains]``) that a scenario file accepts; ``step`` runs one joint's step in
MuJoCo (:func:`ikservo.sim.gains.check_step`) and prints predicted against simulated metrics, with
a PNG plot. Hinge positions are typed in deg; a slide's (the Stanford arm's boom) in m, and its
inertia and gains are in kg, N/m, N/(m·s) and N·s/m.
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ikservo.controllers.placement import joint_plants
from ikservo.controllers.step_size import default_step
from ikservo.ik.chain import Chain
from ikservo.models.errors import ConfigError, UnknownNameError
from ikservo.models.loader import load
from ikservo.sim.cli.args import require
from ikservo.sim.gains import check_step, home_q, plot_step, read_gains
from ikservo.sim.planning.timeline import whole_multiple
from ikservo.sim.runs.files import output_file, write_text_atomic
from ikservo.sim.scenario.gains_file import gains_file_text, gains_table
from ikservo.sim.scenario.typed_q import q_from_typed, typed_from_q, value_from_typed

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
        return home_q(model, chain)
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
    if whole_multiple(dt, model.opt.timestep) is None:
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
    header = (
        f"# ikservo gains design {loaded.name} --bandwidth {' '.join(map(str, args.bandwidth))}"
        f" --damping {' '.join(map(str, args.damping))}"
    )
    write_text_atomic(out, gains_file_text(args.model, {"gains": gains_table(gains)}, header))
    print(
        f"wrote {out} (gains for {loaded.name}: `ikservo run --gains` and `ikservo gains step` "
        "take it)"
    )
    return 0


def step(args: argparse.Namespace) -> int:
    """``gains step``: one joint's step, predicted against simulated; return 0."""
    png = output_file(args.png or f"step_{args.joint}.png", "--png")
    require("--duration", args.duration, gt=0.0)
    if args.size == 0:
        raise ConfigError("--size: must be a non-zero step [deg, or m for a slide], got 0")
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
    read = read_gains(args.gains, args.model, chain.n)
    gains = read.gains
    q = _configuration(args, model, chain)
    typed = args.size if args.size is not None else default_step(hinge)
    size, unit = value_from_typed(typed, hinge), "deg" if hinge else "m"
    check = check_step(model, chain, gains, k, size, args.duration, q)
    predicted, sim = check.predicted, check.simulated
    print(f"{loaded.name} {args.joint}: {typed:g} {unit} step, others held, gravity compensated")
    if read.options:
        unused = ", ".join(f"servo.{k}" for k in read.options)
        print(f"the step test runs the servo's default options, not the file's {unused}")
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
    plot_step(png, check, gains, k, hinge)
    print(f"wrote {png}")
    return 0
