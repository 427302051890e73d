"""``ikservo ik MODEL --pose X Y Z ROLL PITCH YAW``: solve the IK of one target from the shell.

The target is a pose (``--pose`` or ``--matrix``) or, asked for explicitly, a position only
(``--position``); a pose the arm cannot take is a failure with the reason, whatever the method.
A 4-DOF yaw + pitch arm also takes the approach angle of its tool with the position
(``--approach``, :mod:`ikservo.ik.closed_form.arm4dof`); for its position targets the JSON reports
the reachable approach angles (``approach_range``) and the one solved at (``approach``), in rad as
``q``. Hinges are in deg (rad with ``--rad``), slides in m. Exit 0 when a solution was found, 1 when
none exists, 2 for bad input. This module declares the options only (``ikservo --help`` reads it);
:mod:`ikservo.sim.cli.ik_query` solves.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING, Any

from ikservo.ik.tolerances import CLOSED_FORM_ROTATION, GEOMETRY, STRICT
from ikservo.sim.cli.args import finite_float

if TYPE_CHECKING:
    _SubParsers = argparse._SubParsersAction[Any]
else:
    _SubParsers = argparse._SubParsersAction


def _cmd_ik(args: argparse.Namespace) -> int:
    if "ikservo.ik._jit" not in sys.modules:  # nothing compiled in this process yet: one solve is
        os.environ["IKSERVO_JIT"] = "0"  # quicker in Python than numba's start-up (ikservo.ik._jit)
    from ikservo.sim.cli.ik_query import run

    return run(args)


def add_ik(sub: _SubParsers) -> None:
    """Register ``ikservo ik``."""
    p = sub.add_parser("ik", help="solve the inverse kinematics of one pose of site 'ee'")
    p.add_argument("model", help="model name (e.g. puma560) or MJCF path")
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument(
        "--pose",
        nargs=6,
        type=finite_float,
        metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
        help="position [m] and R = Rz(yaw)·Ry(pitch)·Rx(roll) [deg, or rad with --rad]",
    )
    target.add_argument(
        "--matrix",
        nargs=16,
        type=finite_float,
        metavar="T",
        help="the 4x4 pose, 16 numbers row-major (its rotation block checked and "
        "re-orthonormalized)",
    )
    target.add_argument(
        "--position",
        nargs=3,
        type=finite_float,
        metavar=("X", "Y", "Z"),
        help="the tool point's position only [m]: any orientation will do (or the approach "
        "angle given by --approach, on a 4-DOF arm)",
    )
    p.add_argument(
        "--approach",
        type=finite_float,
        metavar="DEG",
        help="with --position, on a 4-DOF arm: the tool's approach angle [deg, or rad with --rad] "
        "below the horizontal, seen from the point's side of the base axis (0 outwards, 90 "
        "down); without it the reachable range is reported",
    )
    p.add_argument("--rad", action="store_true", help="angles in radians (default degrees)")
    p.add_argument(
        "--method",
        choices=("analytic", "nr", "dls"),
        help="analytic (default where the model has a closed form), nr (Newton-Raphson) or dls",
    )
    p.add_argument(
        "--q0", nargs="+", type=finite_float, help="initial guess (same angle unit; slides in m)"
    )
    p.add_argument(
        "--eps-omega",
        type=finite_float,
        metavar="RAD",
        help="rotation tolerance ε_ω [rad]: ‖ω_b‖ for nr, the rotation error for dls and the "
        f"closed forms (defaults: nr/dls {STRICT:g}, analytic {CLOSED_FORM_ROTATION:g})",
    )
    p.add_argument(
        "--eps-v",
        type=finite_float,
        metavar="M",
        help="position tolerance ε_v [m]: ‖v_b‖ for nr, the position error for dls and the "
        f"closed forms (defaults: nr/dls {STRICT:g}, analytic {GEOMETRY:g})",
    )
    p.add_argument("--all", action="store_true", help="print every closed-form solution")
    p.add_argument("--trace", action="store_true", help="print every iterate")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_ik)
