"""Closed-form IK of the planar two-link arm (Modern Robotics §6.1.1).

With L1, L2 the link lengths (L2 up to the tool point), (x, y) the target in the arm's plane and
φ = θ2 + (the tool point's angle off link 2's line), the law of cosines gives
cos φ = (x² + y² − L1² − L2²) / (2 L1 L2) and sin φ = ±√(1 − cos² φ); then
θ1 = atan2(y, x) − atan2(L2 sin φ, L1 + L2 cos φ), from the elbow actually built, so the residual
stays at rounding level however close the target is to the boundary. The link lengths and the
arm's plane are read from the chain, not typed in.

Labels are geometric (:meth:`Planar2R.label`): seen with the joint axis ω pointing at the viewer,
``righty`` when the elbow (axis 2) is right of the line from axis 1 to the tool point,
ω·((a2 − a1) × (p − a1)) > 0, which is sin φ > 0; ``lefty`` when it is left (sin φ < 0); and when
the three are in line (cos φ = ±1 to rounding, on the workspace boundary, one solution)
``stretched`` (cos φ = 1) or ``folded`` (cos φ = −1). The two solutions inside the workspace are
righty and lefty.

Only the tool point is a target here: :func:`ikservo.ik.closed_form.dispatch.closed_form_solver`
decides what a pose's orientation requires.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk
from ikservo.ik.result import (
    ClosedFormResult,
    Solution,
    pose_errors,
    require_finite,
    wrap_into_limits,
)
from ikservo.ik.subproblems import COS_ROUNDING
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
TOLERANCE = 1e-12  # [m] default distance from the reachable set that still counts as on it


@dataclass(frozen=True)
class Planar2R:
    """A planar 2R chain: both axes parallel, the tool in the plane normal to them.

    Attributes:
        chain: the kinematic chain.
        L1: distance from axis 1 to axis 2 [m].
        L2: distance from axis 2 to the tool point [m].
        origin: the point of axis 1 in the arm's plane [m], shape (3,).
        x_axis: unit vector from axis 1 to axis 2 at q = 0, shape (3,).
        y_axis: ω1 × x_axis, shape (3,).
        tool_angle: angle [rad] of the tool point from the link 2 direction at q = 0.
    """

    chain: Chain
    L1: float
    L2: float
    origin: Array
    x_axis: Array
    y_axis: Array
    tool_angle: float

    @classmethod
    def from_chain(cls, chain: Chain) -> Planar2R:
        """Derive the link lengths from the screw axes.

        Raises:
            ConfigError: the chain is not two parallel revolute axes.
        """
        S = chain.S_space
        if chain.n != 2 or not chain.revolute.all() or not np.allclose(S[:3, 0], S[:3, 1]):
            raise ConfigError("planar 2R IK needs two revolute joints with parallel axes")
        w = S[:3, 0]
        p_tool = chain.M[:3, 3]
        # points on each axis in the plane through the tool point, normal to ω
        a1 = np.cross(w, S[3:, 0])
        a2 = np.cross(w, S[3:, 1])
        a1 = a1 + w * (w @ (p_tool - a1))
        a2 = a2 + w * (w @ (p_tool - a2))
        L1, L2 = float(np.linalg.norm(a2 - a1)), float(np.linalg.norm(p_tool - a2))
        if L1 < TOLERANCE or L2 < TOLERANCE:
            raise ConfigError("planar 2R IK needs non-zero link lengths")
        x_axis = (a2 - a1) / L1
        y_axis = np.cross(w, x_axis)
        d = p_tool - a2
        tool_angle = float(np.arctan2(d @ y_axis, d @ x_axis))
        return cls(chain, L1, L2, a1, x_axis, y_axis, tool_angle)

    def label(self, q: npt.ArrayLike) -> str:
        """Return the branch label of q (2,) [rad] (the definitions are in the module docstring)."""
        phi = float(np.asarray(q, dtype=np.float64)[1]) + self.tool_angle
        c = math.cos(phi)
        if 1.0 - abs(c) <= COS_ROUNDING:
            return "stretched" if c > 0 else "folded"
        return "righty" if math.sin(phi) > 0 else "lefty"

    def solve(
        self,
        p_target: npt.ArrayLike,
        q_near: npt.ArrayLike | None = None,
        tolerance: float = TOLERANCE,
        R_target: Array | None = None,
    ) -> ClosedFormResult:
        """Return both branches that put the tool point at ``p_target``.

        Args:
            p_target: target position [m], shape (3,) (or (2,) in the arm's plane coordinates).
            q_near: wrap angles nearest to this, shape (2,); default zeros. At the folded
                singularity (the target at the base, L1 = L2) θ1 is free and keeps q_near's.
            tolerance: how far [m] a target may lie off the reachable set (off the plane, or
                beyond the boundary) and still get the nearest solution, with that residual.
            R_target: a desired tool orientation (3, 3): where θ1 is free it is chosen to take
                it (as nearly as a rotation about the axis can); otherwise unused.

        Returns:
            2 solutions inside the workspace (``righty``, ``lefty``); 1 on the boundary
            (``stretched`` or ``folded``; singular), also at the base when L1 = L2 (θ1 free);
            0 outside the workspace, with the reason.

        Raises:
            ConfigError: p_target or q_near is not finite.
        """
        p = require_finite("p_target", p_target)
        near = np.zeros(2) if q_near is None else require_finite("q_near", q_near)
        if p.shape == (3,):
            d = p - self.origin
            x, y = float(d @ self.x_axis), float(d @ self.y_axis)
            off_plane = float(np.linalg.norm(d - x * self.x_axis - y * self.y_axis))
            target = p
        else:
            x, y, off_plane = float(p[0]), float(p[1]), 0.0
            target = self.origin + x * self.x_axis + y * self.y_axis
        if off_plane > tolerance:
            return ClosedFormResult(
                (), 0, f"outside the workspace: {off_plane:.3g} m off the arm's plane"
            )
        L1, L2 = self.L1, self.L2
        r = math.hypot(x, y)
        if r > L1 + L2 + tolerance or r < abs(L1 - L2) - tolerance:
            where = "beyond the reach" if r > L1 + L2 else "inside the inner radius"
            return ClosedFormResult((), 0, f"outside the workspace: {where} (r = {r:.6g} m)")
        if r <= tolerance and abs(L1 - L2) <= tolerance:  # folded onto the base: θ1 is free
            q = np.array([near[0], np.pi - self.tool_angle])
            reason = "singular: target at the base, θ1 is free (kept from q_near)"
            if R_target is not None:
                q[0] += self._turn_onto(q, R_target)
                reason = "singular: target at the base, θ1 is free (set by the orientation)"
            q[0] = np.clip(q[0], self.chain.q_lower[0], self.chain.q_upper[0])
            return self._result([q], near, target, reason, singular=True)
        # 1 − cos φ and 1 + cos φ as products, free of cancellation next to either boundary
        one_minus = (L1 + L2 - r) * (L1 + L2 + r) / (2.0 * L1 * L2)
        one_plus = (r - abs(L1 - L2)) * (r + abs(L1 - L2)) / (2.0 * L1 * L2)
        on_boundary = min(one_minus, one_plus) <= COS_ROUNDING
        if on_boundary:
            pairs = [(0.0, 1.0 if one_minus < one_plus else -1.0)]  # stretched or folded
        else:
            s = math.sqrt(one_minus * one_plus)
            c = 0.5 * (one_plus - one_minus)
            pairs = [(s, c), (-s, c)]  # righty, lefty
        gamma = math.atan2(y, x)
        raw = [
            np.array(
                [
                    gamma - math.atan2(L2 * sin_phi, L1 + L2 * cos_phi),
                    math.atan2(sin_phi, cos_phi) - self.tool_angle,
                ]
            )
            for sin_phi, cos_phi in pairs
        ]
        reason = "on the workspace boundary" if on_boundary else "inside the workspace"
        return self._result(raw, near, target, reason, on_boundary)

    def _turn_onto(self, q: Array, R_target: Array) -> float:
        """The angle [rad] about the axis turning the tool orientation at q nearest R_target."""
        w = np.cross(self.x_axis, self.y_axis)
        a = self.x_axis
        u = R_target @ fk(self.chain, q)[:3, :3].T @ a
        return float(np.arctan2(w @ np.cross(a, u), a @ u))

    def _result(
        self, raw: list[Array], near: Array, target: Array, reason: str, singular: bool
    ) -> ClosedFormResult:
        """Wrap each q into the joint ranges, label it and measure its position error."""
        chain = self.chain
        T_target = np.eye(4)
        T_target[:3, 3] = target
        solutions, dropped = [], 0
        for q in raw:
            wrapped = wrap_into_limits(q, chain.q_lower, chain.q_upper, chain.revolute, near)
            if wrapped is None:
                dropped += 1
                continue
            position_error, _ = pose_errors(chain, wrapped, T_target)
            solutions.append(Solution(wrapped, self.label(wrapped), position_error, float("nan")))
        return ClosedFormResult(tuple(solutions), dropped, reason, singular)
