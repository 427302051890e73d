"""``ikservo gains design`` and ``ikservo gains step``: gain design from the shell.

``design`` prints a table per joint and writes a TOML snippet (``[servo.gains]``) that a scenario
file accepts; ``step`` runs one joint's step in MuJoCo and prints predicted against simulated
metrics, with a PNG plot. Hinge positions are typed in deg; a slide's (the Stanford arm's boom) in
m, and its inertia and gains are in kg, N/m, N/(m·s) and N·s/m. This module declares the options
only (``ikservo --help`` reads it); :mod:`ikservo.sim.cli.gains_commands` runs them, on the work
in :mod:`ikservo.sim.gains`.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from ikservo.controllers.step_size import STEP_DEG, STEP_M
from ikservo.sim.cli.args import finite_float

if TYPE_CHECKING:
    _SubParsers = argparse._SubParsersAction[Any]
else:
    _SubParsers = argparse._SubParsersAction


def _cmd_design(args: argparse.Namespace) -> int:
    from ikservo.sim.cli.gains_commands import design

    return design(args)


def _cmd_step(args: argparse.Namespace) -> int:
    from ikservo.sim.cli.gains_commands import step

    return step(args)


def add_gains(sub: _SubParsers) -> None:
    """Register ``ikservo gains design`` and ``ikservo gains step``."""
    gains = sub.add_parser("gains", help="design PID gains and check them in MuJoCo")
    inner = gains.add_subparsers(dest="gains_command", metavar="ACTION", required=True)
    d = inner.add_parser("design", help="pole placement per joint; writes a TOML snippet")
    d.add_argument("model", help="model name or MJCF path")
    d.add_argument(
        "--bandwidth",
        type=finite_float,
        nargs="+",
        required=True,
        help="closed-loop bandwidth [Hz]",
    )
    d.add_argument(
        "--damping", type=finite_float, nargs="+", required=True, help="damping ratio zeta"
    )
    d.add_argument(
        "--q",
        type=finite_float,
        nargs="+",
        help="configuration [deg; m for slides] (default: home)",
    )
    d.add_argument(
        "--dt", type=finite_float, help="servo period [s] (default: the physics timestep)"
    )
    d.add_argument(
        "--filter-tau", type=finite_float, default=0.0, help="derivative filter [s] (default 0)"
    )
    d.add_argument("--out", default="gains.toml", help="TOML file to write (default gains.toml)")
    d.set_defaults(func=_cmd_design)
    s = inner.add_parser("step", help="one joint's step in MuJoCo: predicted vs simulated")
    s.add_argument("model", help="model name or MJCF path")
    s.add_argument("--joint", required=True, help="joint name")
    s.add_argument(
        "--gains", required=True, help="a gains file for MODEL (as `ikservo gains design` writes)"
    )
    s.add_argument(
        "--size",
        type=finite_float,
        help=f"step [deg; m for a slide] (default {STEP_DEG} deg, {STEP_M} m)",
    )
    s.add_argument(
        "--duration", type=finite_float, default=1.0, help="simulated time [s] (default 1)"
    )
    s.add_argument(
        "--q",
        type=finite_float,
        nargs="+",
        help="configuration [deg; m for slides] (default: home)",
    )
    s.add_argument("--png", help="plot file (default step_JOINT.png)")
    s.set_defaults(func=_cmd_step)
