"""Pick the closed-form solver a chain admits, for a target kind.

The families (:func:`closed_form_family`): PUMA-type 6R (:mod:`ikservo.ik.closed_form.puma`),
Stanford-type RRP + spherical wrist (:mod:`ikservo.ik.closed_form.stanford`), 4-DOF yaw + three
pitch joints (:mod:`ikservo.ik.closed_form.arm4dof`), the planar 2R arm
(:mod:`ikservo.ik.closed_form.planar2r`), or none. A target is the whole pose T_sd unless the caller
asks for its position only (``target``):
- ``"pose"``: a solution must reach both the position and the orientation of T_sd within the
  tolerances. An arm with fewer than six joints takes only some orientations at a position (the
  planar 2R arm only rotations about its axis, by θ1 + θ2; the 4-DOF arm those whose pitch axis
  is normal to axis 1), so a pose it cannot take fails with the reason and how far the closest
  solution is.
- ``"position"``: only T_sd's translation is a target (its rotation is ignored; rotation errors
  are NaN). A six-joint arm keeps the orientation it has at ``q_prev``; the 4-DOF arm keeps the
  approach angle it has at ``q_prev`` where that angle reaches the point (else the middle of the
  nearest reachable range), and the reason lists the reachable approach angles.
Both still fail a position the arm cannot reach (off its plane, beyond its reach). The 4-DOF
arm's position + approach-angle target is :meth:`ikservo.ik.closed_form.arm4dof.Arm4DofIK.solve`
itself.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.closed_form.planar2r import Planar2R
from ikservo.ik.closed_form.puma import PumaIK
from ikservo.ik.closed_form.stanford import StanfordIK
from ikservo.ik.kinematics import fk
from ikservo.ik.result import (
    ClosedFormResult,
    Solution,
    TargetKind,
    closest,
    pose_errors,
    require_finite,
    require_target_kind,
)
from ikservo.ik.tolerances import CLOSED_FORM_ROTATION, GEOMETRY
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
ClosedForm = Callable[[Array, Array], ClosedFormResult]
Family = PumaIK | StanfordIK | Arm4DofIK | Planar2R
_FAMILIES: tuple[type[Family], ...] = (PumaIK, StanfordIK, Arm4DofIK, Planar2R)
FAMILY_NAMES: dict[type[Family], str] = {  # in words, for listings
    PumaIK: "PUMA-type 6R",
    StanfordIK: "Stanford-type RRP + spherical wrist",
    Arm4DofIK: "4-DOF base yaw + 3 pitch",
    Planar2R: "planar 2R",
}
POSITION_TOLERANCE = GEOMETRY  # [m] default: the closed forms' own reach tolerance
ROTATION_TOLERANCE = CLOSED_FORM_ROTATION  # [rad] orientations an arm can take only in part


def closed_form_family(chain: Chain) -> Family | None:
    """Return the closed-form solver of the chain's family (geometry read from it), or None."""
    for family in _FAMILIES:
        try:
            return family.from_chain(chain)
        except ConfigError:
            continue
    return None


def closed_form_solver(
    chain: Chain,
    target: TargetKind | None = None,
    position_tolerance: float = POSITION_TOLERANCE,
    rotation_tolerance: float = ROTATION_TOLERANCE,
) -> ClosedForm | None:
    """Return ``solve(T_sd (4, 4), q_prev (n,)) -> ClosedFormResult`` for the chain, or None.

    Args:
        chain: the kinematic chain.
        target: ``"pose"`` or ``"position"`` (module docstring). None, for callers written
            before this argument, keeps their behaviour (the pose for a six-joint arm, the
            position for the smaller arms, with rotation errors still measured against T_sd for
            the planar one) and warns for the smaller arms.
        position_tolerance: largest position error [m] of a solution.
        rotation_tolerance: largest rotation error [rad] of a solution to a pose target.

    Raises:
        ConfigError: an unknown target kind, or a tolerance that is not a positive number.
    """
    kind = None if target is None else require_target_kind(target)
    for name, value in (
        ("position_tolerance", position_tolerance),
        ("rotation_tolerance", rotation_tolerance),
    ):
        if not (np.isfinite(value) and value > 0):
            raise ConfigError(f"closed_form_solver: {name} must be a positive number, got {value}")
    family = closed_form_family(chain)
    if isinstance(family, PumaIK | StanfordIK):
        return _six_joint_solver(family, kind or "pose", position_tolerance)
    if family is None:
        return None
    if kind is None:
        warnings.warn(
            f"closed_form_solver(chain) without target= solves this {chain.n}-joint arm for the "
            "position only; pass target='position' or target='pose'",
            DeprecationWarning,
            stacklevel=2,
        )
    if isinstance(family, Arm4DofIK):
        return _arm4dof_solver(family, kind or "position", position_tolerance, rotation_tolerance)
    return _planar_solver(family, kind, position_tolerance, rotation_tolerance)


def _six_joint_solver(
    arm: PumaIK | StanfordIK, kind: TargetKind, position_tolerance: float
) -> ClosedForm:
    """A six-joint closed form (exact to GEOMETRY); a position target keeps q_prev's orientation."""
    if kind == "pose" and position_tolerance >= GEOMETRY:
        return arm.solve  # every solution is within GEOMETRY by construction

    def solve(T_sd: Array, q_prev: Array) -> ClosedFormResult:
        prev = require_finite("q_prev", q_prev)
        T = require_finite("T_sd", T_sd)
        if kind == "position":
            T = T.copy()
            T[:3, :3] = fk(arm.chain, prev)[:3, :3]
        result = arm.solve(T, prev)
        kept = tuple(s for s in result.solutions if s.position_error <= position_tolerance)
        if kind == "position":
            kept = tuple(Solution(s.q, s.branch, s.position_error, np.nan) for s in kept)
        reason = result.reason
        if result.solutions and not kept:
            best = min(s.position_error for s in result.solutions)
            reason = f"outside the workspace: the closest solution is {best:.3g} m away"
        if kind == "position":
            reason += "; position only, the orientation kept from q_prev"
        return ClosedFormResult(kept, result.dropped_outside_limits, reason, result.singular)

    return solve


def _arm4dof_solver(
    arm: Arm4DofIK, kind: TargetKind, position_tolerance: float, rotation_tolerance: float
) -> ClosedForm:
    """The 4-DOF closed form: a pose fixes θ1 and φ; a position leaves φ free.

    A pose the arm cannot take exactly is solved at its position and approach angle
    (:meth:`ikservo.ik.closed_form.arm4dof.Arm4DofIK.direction_approach`): those solutions are kept
    when every error is within the tolerances (a rounded matrix), else the reason says how far the
    closest is.
    """

    def solve(T_sd: Array, q_prev: Array) -> ClosedFormResult:
        T, prev = require_finite("T_sd", T_sd), require_finite("q_prev", q_prev)
        if kind == "position":
            result = arm.solve(T[:3, 3], None, prev)
        else:
            result = arm.solve_pose(T, prev)
            if not result.solutions:
                result = _near_pose(arm, T, prev, result, position_tolerance, rotation_tolerance)
        kept = tuple(s for s in result.solutions if s.position_error <= position_tolerance)
        reason = result.reason
        if result.solutions and not kept:
            best = min(s.position_error for s in result.solutions)
            reason = f"outside the workspace: the closest solution is {best:.3g} m away"
        return ClosedFormResult(kept, result.dropped_outside_limits, reason, result.singular)

    return solve


def _near_pose(
    arm: Arm4DofIK, T: Array, prev: Array, exact: ClosedFormResult, position_tolerance: float,
    rotation_tolerance: float,
) -> ClosedFormResult:  # fmt: skip
    """The solutions at T's position and approach angle within the tolerances of its pose.

    ``exact`` is :meth:`ikservo.ik.closed_form.arm4dof.Arm4DofIK.solve_pose`'s empty result; without
    such solutions it is returned, its reason saying how far the closest solution at T's position
    is.
    """
    phi = arm.direction_approach(T[:3, 2], T[:3, 3], prev)
    result = arm.solve(T[:3, 3], phi, prev)
    measured = [Solution(s.q, s.branch, *pose_errors(arm.chain, s.q, T)) for s in result.solutions]
    kept = tuple(
        s
        for s in measured
        if s.position_error <= position_tolerance and s.rotation_error <= rotation_tolerance
    )
    if kept:
        return ClosedFormResult(kept, result.dropped_outside_limits, result.reason, result.singular)
    if not measured:
        return exact
    best = min(measured, key=lambda s: s.rotation_error)
    where = closest(best.position_error, best.rotation_error, "the closest at its approach angle")
    return ClosedFormResult((), exact.dropped_outside_limits, f"{exact.reason}; {where}")


def _planar_solver(
    planar: Planar2R,
    kind: TargetKind | None,
    position_tolerance: float,
    rotation_tolerance: float,
) -> ClosedForm:
    """The planar 2R closed form; a pose target keeps the solutions with its orientation."""
    chain = planar.chain

    def solve(T_sd: Array, q_prev: Array) -> ClosedFormResult:
        T = require_finite("T_sd", T_sd)
        rotation = None if kind == "position" else T[:3, :3]
        result = planar.solve(T[:3, 3], q_prev, position_tolerance, rotation)
        if kind == "position":
            return result
        measured = tuple(
            Solution(s.q, s.branch, *pose_errors(chain, s.q, T)) for s in result.solutions
        )
        if kind is None:  # the behaviour of callers written before the target kind
            return ClosedFormResult(
                measured, result.dropped_outside_limits, result.reason, result.singular
            )
        kept = tuple(s for s in measured if s.rotation_error <= rotation_tolerance)
        reason = result.reason
        if measured and not kept:
            best = min(s.rotation_error for s in measured)
            reason = (
                "outside the workspace: the arm cannot take this orientation here (the closest "
                f"solution for this position is {best:.3g} rad from it)"
            )
        return ClosedFormResult(kept, result.dropped_outside_limits, reason, result.singular)

    return solve
