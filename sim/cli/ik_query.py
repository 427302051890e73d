"""What ``ikservo ik`` does: one IK solve from the shell.

:mod:`ikservo.sim.cli.ik` declares the options and says what they mean: the targets, units, exit
codes.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.closed_form.dispatch import (
    POSITION_TOLERANCE,
    ROTATION_TOLERANCE,
    closed_form_family,
    closed_form_solver,
)
from ikservo.ik.kinematics import fk
from ikservo.ik.numerical.dls import DLSOptions, solve_dls
from ikservo.ik.numerical.newton import newton_body, newton_position
from ikservo.ik.result import IKResult, Iterate, Solution, TargetKind, enforce_limits
from ikservo.ik.tolerances import STRICT
from ikservo.models.errors import ConfigError, UnknownNameError
from ikservo.models.loader import keyframe_qpos, load
from ikservo.sim.planning.trajectory import rpy_pose
from ikservo.sim.scenario.typed_q import q_from_typed, typed_from_q

Array = npt.NDArray[np.float64]
EXIT_OK, EXIT_NONE = 0, 1
NR_TOLERANCE, NR_MAX_ITERATIONS = STRICT, 50
ROTATION_CHECK = 1e-6  # largest |RᵀR − I| entry a --matrix rotation may have (printed digits)
_DLS = DLSOptions()  # its tolerances are the dls defaults


@dataclass(frozen=True)
class Target:
    """What the command solves for.

    Attributes:
        T_sd: the desired tool pose, shape (4, 4); for a position target only its translation
            counts.
        kind: ``"pose"`` or ``"position"``.
        approach: the approach angle φ of a position target [rad] (4-DOF arms), or None.
    """

    T_sd: Array
    kind: TargetKind
    approach: float | None = None


def _rigid(values: list[float]) -> Array:
    """Return --matrix as a rigid transform; its rotation block is re-orthonormalized."""
    T = np.array(values, dtype=np.float64).reshape(4, 4)
    if np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-9:
        raise ConfigError(f"--matrix: the last row must be 0 0 0 1, got {T[3].tolist()}")
    R = T[:3, :3]
    off = float(np.abs(R.T @ R - np.eye(3)).max())
    if off > ROTATION_CHECK:
        raise ConfigError(
            f"--matrix: the top-left 3x3 block must be a rotation (RᵀR = I): "
            f"|RᵀR - I| reaches {off:.3g}, allowed {ROTATION_CHECK:g}"
        )
    if np.linalg.det(R) < 0:
        raise ConfigError("--matrix: the top-left 3x3 block is a reflection (det R = -1)")
    U, _, Vt = np.linalg.svd(R)
    T[:3, :3] = U @ Vt  # the nearest rotation, so the solvers see an exact one
    return T


def _target(args: argparse.Namespace) -> Target:
    if args.approach is not None and args.position is None:
        raise ConfigError("--approach: only with --position X Y Z (a position and its approach)")
    if args.matrix is not None:
        return Target(_rigid(args.matrix), "pose")
    if args.position is not None:
        T = np.eye(4)
        T[:3, 3] = args.position
        approach = None
        if args.approach is not None:
            approach = float(args.approach if args.rad else np.deg2rad(args.approach))
        return Target(T, "position", approach)
    x, y, z, *angles = args.pose
    roll, pitch, yaw = angles if args.rad else np.deg2rad(angles)
    return Target(rpy_pose(x, y, z, float(roll), float(pitch), float(yaw)), "pose")


def _initial(args: argparse.Namespace, model: Any, chain: Chain) -> Array:
    if args.q0 is None:
        try:
            return keyframe_qpos(model)[chain.qpos_adr]
        except UnknownNameError:
            return np.zeros(chain.n)
    if len(args.q0) != chain.n:
        raise ConfigError(f"--q0: the model has {chain.n} joints, got {len(args.q0)} values")
    return q_from_typed(args.q0, chain.revolute, degrees=not args.rad)


def _tolerance(value: float | None, option: str, unit: str, default: float) -> float:
    if value is None:
        return default
    if not value > 0:
        raise ConfigError(f"{option}: must be a positive number [{unit}], got {value:g}")
    return value


def _json_number(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _iterates(history: tuple[Iterate, ...]) -> list[dict[str, Any]]:
    return [
        {
            "q": it.q.tolist(),
            "omega_b_norm": _json_number(it.omega_b_norm),
            "v_b_norm": _json_number(it.v_b_norm),
        }
        for it in history
    ]


def _numeric_out(result: IKResult, method: str) -> tuple[list[Solution], int, str, list[Iterate]]:
    found = [Solution(result.q, method, result.position_error, result.rotation_error)]
    return (found if result.success else []), 0, result.reason, list(result.history)


def _solve_approach(
    args: argparse.Namespace, arm: Arm4DofIK | None, target: Target, q0: Array, name: str
) -> tuple[list[Solution], int, str, list[Iterate]]:
    """The 4-DOF closed form at (p, φ); return (solutions, dropped, reason, no iterates)."""
    if arm is None:
        raise ConfigError(
            f"--approach: model {name!r} has no approach angle (a 4-DOF arm of base yaw and "
            "three pitch joints has)"
        )
    if args.method not in (None, "analytic"):
        raise ConfigError("--approach: solved by the closed form only (--method analytic)")
    eps_v = _tolerance(args.eps_v, "--eps-v", "m", POSITION_TOLERANCE)
    eps_omega = _tolerance(args.eps_omega, "--eps-omega", "rad", ROTATION_TOLERANCE)
    result = arm.solve(target.T_sd[:3, 3], target.approach, q0)
    solutions = [
        s for s in result.solutions if s.position_error <= eps_v and s.rotation_error <= eps_omega
    ]
    if not args.all and solutions:
        solutions = [min(solutions, key=lambda s: float(np.linalg.norm(s.q - q0)))]
    return solutions, result.dropped_outside_limits, result.reason, []


def _solve(
    args: argparse.Namespace, chain: Chain, target: Target, q0: Array, name: str
) -> tuple[list[Solution], int, str, list[Iterate]]:
    """Run the chosen method; return (solutions, dropped, reason, iterates)."""
    if target.approach is not None:
        family = closed_form_family(chain)
        arm = family if isinstance(family, Arm4DofIK) else None
        return _solve_approach(args, arm, target, q0, name)
    has_closed_form = closed_form_solver(chain, target.kind) is not None
    method = args.method or ("analytic" if has_closed_form else "dls")
    default_v, default_omega = {
        "analytic": (POSITION_TOLERANCE, ROTATION_TOLERANCE),
        "nr": (NR_TOLERANCE, NR_TOLERANCE),
        "dls": (_DLS.position_tolerance, _DLS.rotation_tolerance),
    }[method]
    eps_v = _tolerance(args.eps_v, "--eps-v", "m", default_v)
    eps_omega = _tolerance(args.eps_omega, "--eps-omega", "rad", default_omega)
    if method == "analytic":
        closed = closed_form_solver(chain, target.kind, eps_v, eps_omega)
        if closed is None:
            raise ConfigError(f"--method analytic: model {name!r} has no closed form")
        result = closed(target.T_sd, q0)
        solutions = list(result.solutions)
        if not args.all and solutions:
            solutions = [min(solutions, key=lambda s: float(np.linalg.norm(s.q - q0)))]
        return solutions, result.dropped_outside_limits, result.reason, []
    if method == "nr":
        if target.kind == "position":
            nr = newton_position(
                chain, target.T_sd[:3, 3], q0, eps_v, NR_MAX_ITERATIONS, record=args.trace
            )
        else:
            nr = newton_body(
                chain, target.T_sd, q0, eps_omega, eps_v, NR_MAX_ITERATIONS, record=args.trace
            )
        return _numeric_out(enforce_limits(chain, nr, q0), "nr")
    options = DLSOptions(position_tolerance=eps_v, rotation_tolerance=eps_omega)
    dls = solve_dls(chain, target.T_sd, q0, options, record=args.trace, target=target.kind)
    return _numeric_out(dls, "dls")


def _position_reachable(chain: Chain, target: Target, q0: Array) -> bool:
    """Whether a closed form reaches the target's position, whatever the orientation."""
    closed = closed_form_solver(chain, "position")
    return closed is not None and closed(target.T_sd, q0).success


def run(args: argparse.Namespace) -> int:
    """Solve the target the options give; print it; return the exit code."""
    loaded = load(args.model)
    chain = Chain.from_model(loaded.model)
    target = _target(args)
    q0 = _initial(args, loaded.model, chain)
    solutions, dropped, reason, history = _solve(args, chain, target, q0, loaded.name)
    if not solutions and target.kind == "pose" and _position_reachable(chain, target, q0):
        reason += "; its position alone is reachable: --position X Y Z asks for that only"
    out: dict[str, Any] = {
        "solutions": [
            {
                "q": s.q.tolist(),
                "branch": s.branch,
                "position_error": _json_number(s.position_error),
                "rotation_error": _json_number(s.rotation_error),
            }
            for s in solutions
        ],
        "dropped_outside_limits": dropped,
        "reason": reason,
    }
    family = closed_form_family(chain) if target.kind == "position" else None
    if isinstance(family, Arm4DofIK):
        out.update(_approaches(family, target, solutions, q0))
    if args.trace:
        out["iterations"] = _iterates(tuple(history))
    if args.json:
        print(json.dumps(out))
    else:
        _print_human(out, chain, args.rad)
    return EXIT_OK if solutions else EXIT_NONE


def _approaches(
    arm: Arm4DofIK, target: Target, solutions: list[Solution], q0: Array
) -> dict[str, Any]:
    """The approach angle solved at and the reachable ones at p, [rad] (JSON keys)."""
    p = target.T_sd[:3, 3]
    solved = arm.approach(solutions[0].q) if solutions else target.approach
    ranges = [
        {"branch": i.branch, "lower": i.lower, "upper": i.upper} for i in arm.approach_range(p, q0)
    ]
    return {"approach": solved, "approach_range": ranges}


def _angles(q: Array, chain: Chain, rad: bool) -> str:
    return ", ".join(f"{v:.4f}" for v in typed_from_q(q, chain.revolute, degrees=not rad))


def _error_text(x: float | None) -> str:
    return "-" if x is None else f"{x:.2e}"


def _print_human(out: dict[str, Any], chain: Chain, rad: bool) -> None:
    unit = "rad" if rad else "deg"
    print(f"{len(out['solutions'])} solution(s); {out['reason']}")
    if out["dropped_outside_limits"]:
        print(f"{out['dropped_outside_limits']} dropped outside the joint limits")
    if "approach_range" in out:
        scale = 1.0 if rad else 180.0 / math.pi
        if out["approach"] is not None:
            print(f"approach angle φ = {scale * out['approach']:.4f} {unit}")
        ranges = "; ".join(
            f"[{scale * r['lower']:.4f}, {scale * r['upper']:.4f}] ({r['branch']})"
            for r in out["approach_range"]
        )
        print(f"reachable approach angles [{unit}]: {ranges or 'none'}")
    header = "  ".join(f"{n:>9}" for n in chain.joint_names)
    if out["solutions"]:
        print(f"{'branch':<40} {header}   pos err [m]  rot err [rad]")
    for s in out["solutions"]:
        shown = typed_from_q(s["q"], chain.revolute, degrees=not rad)
        cols = "  ".join(f"{v:9.4f}" for v in shown)
        print(
            f"{s['branch']:<40} {cols}   {_error_text(s['position_error']):>11}"
            f"  {_error_text(s['rotation_error']):>13}"
        )
    q_unit = unit if chain.revolute.all() else f"{unit}/m"
    for k, it in enumerate(out.get("iterations", [])):  # the textbook's table, row by row
        q = np.array(it["q"])
        x, y, z = fk(chain, q)[:3, 3]
        w = it["omega_b_norm"]
        w_text = "-" if w is None else f"{w:.3e}"
        print(
            f"iter {k:3d}: q = ({_angles(q, chain, rad)}) {q_unit}  "
            f"p = ({x:.3f}, {y:.3f}, {z:.3f}) m  |omega_b| = {w_text}  |v_b| = {it['v_b_norm']:.3e}"
        )
    if out["solutions"] or out.get("iterations"):
        slides = [n for n, r in zip(chain.joint_names, chain.revolute, strict=True) if not r]
        print(f"(angles in {unit}" + (f"; {', '.join(slides)} in m)" if slides else ")"))
