"""Closed-form IK of 4-DOF pick-and-place arms: base yaw and three parallel pitch joints.

Applies to any chain of four revolute joints whose axes 2-4 are parallel (either sense) and normal
to axis 1, with the tool point and its approach direction in the arm's plane (the plane through
axis 1 normal to axes 2-4). Link offsets such as OpenMANIPULATOR-X's bent link 2 are read from the
chain's screw axes, as is everything else. The task is a position p and an approach angle φ:
the approach direction (the tool site's z axis) is a = cos φ·r̂ − sin φ·ω1, with ω1 axis 1's
direction ("up") and r̂ the unit vector normal to ω1 from axis 1 towards p (the arm's forward
direction when p is on axis 1): φ = 0 points the tool outwards, φ = +90° along −ω1 (down).
1. θ1 = atan2 of p about axis 1 ("front"), and θ1 + π where the limits allow ("over": the arm
   reaches back over axis 1);
2. in the arm's plane, with the pitch sum ψ = θ2 + s3·θ3 + s4·θ4 fixed by φ (s_i = ±1 the sense of
   axis i against axis 2; ψ = φ − φ0 in front, π − φ − φ0 over, φ0 the approach angle at q = 0),
   the wrist point (axis 4) is p minus the tool offset turned by ψ;
3. θ3 by the law of cosines on the shoulder-wrist distance, θ2 for elbow up and down, and
   θ4 = s4·(ψ − θ2 − s3·θ3).

Branch labels (functions of q and the chain only, :meth:`Arm4DofIK.branch_label`):
- ``reach=over`` when the tool point lies behind axis 1 in the arm's own forward direction
  f(θ1) = e^[ω1]θ1 x0 (x0 = ω2 × ω1), (p(q) − c1)·f(θ1) < 0; ``front`` otherwise.
- ``elbow=up`` when the elbow (axis 3) lies above the line from the shoulder (axis 2) to the wrist
  (axis 4), seen in the arm's plane with the outward direction r̂ to the right:
  (W − S) × (E − S) > 0 in (r̂, ω1) coordinates; ``down`` otherwise.
:meth:`Arm4DofIK.solve_pose` takes a full pose T_sd instead, extracts p and φ, and fails with a
reason when a 4-DOF arm cannot take the orientation (its pitch axis must stay normal to axis 1).
The arithmetic is compiled (:mod:`ikservo.ik.closed_form._arm4dof_kernel`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form import _arm4dof_kernel as kernel
from ikservo.ik.closed_form._closed_form_kernel import vec
from ikservo.ik.closed_form.axes import point_on_axis
from ikservo.ik.closed_form.records import label_table, solutions
from ikservo.ik.result import ClosedFormResult, Solution, check_pose, check_q
from ikservo.ik.subproblems import rotate, sp1
from ikservo.ik.tolerances import CLOSED_FORM_ROTATION, GEOMETRY, PARALLEL
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
_NO_POSE = np.zeros((0, 0))


@dataclass(frozen=True)
class ApproachInterval:
    """A range of reachable approach angles on one branch.

    Attributes:
        branch: the branch label, e.g. ``"reach=front elbow=up"``.
        lower: smallest reachable φ [rad], ≥ −π.
        upper: largest reachable φ [rad], ≤ π (a range through ±π is reported as two intervals).
    """

    branch: str
    lower: float
    upper: float


def label(code: int) -> str:
    """Return the label of a branch code (bits ``kernel.OVER``, ``kernel.DOWN``)."""
    reach = "over" if code & kernel.OVER else "front"
    return f"reach={reach} elbow={'down' if code & kernel.DOWN else 'up'}"


_LABELS = label_table(label, kernel.MAX_SOLUTIONS)  # the label of each branch code


@dataclass(frozen=True)
class Arm4DofIK:
    """The closed-form solver of one yaw-pitch-pitch-pitch chain.

    Attributes:
        chain: the kinematic chain.
        geometry: axes, plane coordinates, tool data and limits for the kernel.
    """

    chain: Chain
    geometry: kernel.Arm4DofGeometry

    @classmethod
    def from_chain(cls, chain: Chain) -> Arm4DofIK:
        """Derive the geometry from the screw axes and check that the arm is of this family.

        Raises:
            ConfigError: not four revolute joints with axes 2-4 parallel and normal to axis 1, or
                the tool point or approach direction out of the arm's plane.
        """
        what = "4-DOF (yaw + 3 pitch) closed-form IK needs"
        if chain.n != 4 or not chain.revolute.all():
            raise ConfigError(f"{what} four revolute joints")
        S = chain.S_space
        w1, w2 = S[:3, 0].copy(), S[:3, 1].copy()
        sense = np.array([S[:3, 2] @ w2, S[:3, 3] @ w2])
        if np.any(np.abs(np.abs(sense) - 1) > PARALLEL) or abs(w1 @ w2) > PARALLEL:
            raise ConfigError(f"{what} axes 2, 3 and 4 parallel and normal to axis 1")
        x0, c1 = np.cross(w2, w1), point_on_axis(S[:, 0])
        points = [point_on_axis(S[:, i]) for i in (1, 2, 3)] + [chain.M[:3, 3]]
        plane = np.array([[(p - c1) @ x0, (p - c1) @ w1] for p in points])
        lateral, a0 = (chain.M[:3, 3] - c1) @ w2, chain.M[:3, 2]
        if abs(lateral) > GEOMETRY or abs(a0 @ w2) > PARALLEL:
            raise ConfigError(
                f"{what} the tool point and its z axis in the arm's plane "
                f"(tool point {lateral:.3g} m off it, z axis {np.degrees(np.arcsin(a0 @ w2)):.3g}°)"
            )
        if np.any(np.linalg.norm(np.diff(plane[:3], axis=0), axis=1) < GEOMETRY):
            raise ConfigError(f"{what} non-zero link lengths between axes 2, 3 and 4")
        geometry = kernel.Arm4DofGeometry(
            w1, w2, x0, c1, plane, np.sign(sense), S.copy(), chain.M.copy(),
            chain.q_lower.copy(), chain.q_upper.copy(), chain.revolute.copy(),
            float(np.arctan2(-(a0 @ w1), a0 @ x0)),
        )  # fmt: skip
        return cls(chain, geometry)

    def branch_label(self, q: npt.ArrayLike) -> str:
        """Return the label of a configuration q, shape (4,) [rad] (see the module docstring)."""
        return label(kernel.label_code(self.geometry, check_q(q, 4, "q")))

    def approach(self, q: npt.ArrayLike) -> float:
        """Return the approach angle φ [rad] of a configuration q, shape (4,), in [−π, π)."""
        return float(kernel.approach_of(self.geometry, check_q(q, 4, "q")))

    def solve(
        self,
        p_target: npt.ArrayLike,
        approach: float | None = None,
        q_prev: npt.ArrayLike | None = None,
    ) -> ClosedFormResult:
        """Return every solution that puts the tool point at p with the approach angle φ.

        Args:
            p_target: the tool point's target position in the world frame [m], shape (3,).
            approach: the approach angle φ [rad] (see the module docstring); None to leave it
                free: the solutions are then those at φ(q_prev) when it is reachable, else at the
                middle of the reachable interval nearest to it, and the reason lists the
                reachable range (:meth:`approach_range`).
            q_prev: the previous configuration, shape (4,) [rad]: θ1 keeps its value when p is
                on axis 1, and angles wrap nearest to it. Default zeros.

        Returns:
            Up to 4 solutions (``reach`` × ``elbow``); rotation_error is the angle [rad] between
            the reached and the desired approach direction (NaN when φ was left free).

        Raises:
            ConfigError: a non-finite or malformed p, φ or q_prev.
        """
        p, prev = check_q(p_target, 3, "p_target"), check_q(q_prev, 4)
        if approach is not None:
            return self._solve_at(p, float(check_q([approach], 1, "approach")[0]), prev)
        intervals = self.approach_range(p, prev)
        if not intervals:
            return ClosedFormResult((), 0, "outside the workspace: no approach angle reaches p")
        phi = self.approach(prev)
        if not any(i.lower <= phi <= i.upper for i in intervals):
            best = min(intervals, key=lambda i: min(abs(phi - i.lower), abs(phi - i.upper)))
            phi = 0.5 * (best.lower + best.upper)
        result = self._solve_at(p, phi, prev)
        ranges = ", ".join(
            f"[{np.degrees(i.lower):.2f}°, {np.degrees(i.upper):.2f}°] ({i.branch})"
            for i in intervals
        )
        reason = f"approach free: solved at φ = {np.degrees(phi):.2f}°; reachable φ: {ranges}"
        solutions = tuple(
            Solution(s.q, s.branch, s.position_error, np.nan) for s in result.solutions
        )
        return ClosedFormResult(
            solutions, result.dropped_outside_limits, f"{result.reason}; {reason}", result.singular
        )

    def solve_pose(
        self, T_sd: npt.ArrayLike, q_prev: npt.ArrayLike | None = None
    ) -> ClosedFormResult:
        """Return every solution for a full tool pose, shape (4, 4), or the reason there is none.

        The orientation must be one the arm can take: e^[ω1]θ1 e^[ω2]ψ R_M for some θ1 and ψ. It
        fixes θ1 (and so the branch) and φ; the position is then solved as by :meth:`solve`.
        rotation_error is the full rotation angle of R(q)ᵀ R_d [rad].

        Raises:
            ConfigError: a non-finite or malformed pose or q_prev.
        """
        T, prev = check_pose(T_sd), check_q(q_prev, 4)
        g = self.geometry
        w1, w2, x0 = vec(g.w1), vec(g.w2), vec(g.x0)
        R_G = T[:3, :3] @ g.M[:3, :3].T
        pitch_axis = R_G @ g.w2
        if abs(pitch_axis @ g.w1) > CLOSED_FORM_ROTATION:  # sin of the tilt
            tilt = np.degrees(np.arcsin(np.clip(pitch_axis @ g.w1, -1, 1)))
            return ClosedFormResult(
                (), 0, f"orientation not reachable: it tilts the pitch axis {tilt:.3g}° out of "
                "the plane normal to axis 1 (a 4-DOF arm sets only θ1 and the pitch)",
            )  # fmt: skip
        t1 = sp1(w1, w2, vec(pitch_axis))
        psi = sp1(w2, w1, rotate(w1, -t1, vec(R_G @ g.w1)))
        rel = T[:3, 3] - g.c1
        off = rel @ rotate(w1, t1, w2)
        if abs(off) > GEOMETRY:
            return ClosedFormResult(
                (), 0, f"position not reachable with this orientation: {off:.3g} m off the "
                "arm's plane that the orientation sets",
            )  # fmt: skip
        over = bool(rel @ rotate(w1, t1, x0) < -GEOMETRY)
        phi = np.pi - psi - g.phi0 if over else psi + g.phi0
        return self._solve_at(T[:3, 3].copy(), float(phi), prev, (t1, over), T)

    def nearest(
        self, p_target: npt.ArrayLike, approach: float, q_prev: npt.ArrayLike
    ) -> Solution | None:
        """Return the solution of (p, φ) nearest to ``q_prev`` (4,) (Euclidean), or None.

        The tracking path: compiled, no record is built for the other solutions.
        """
        p, prev = check_q(p_target, 3, "p_target"), check_q(q_prev, 4)
        phi = float(check_q([approach], 1, "approach")[0])
        q = np.empty(4)
        found, code, position, rotation = kernel.nearest_kernel(self.geometry, p, phi, prev, q)
        return Solution(q, label(code), position, rotation) if found else None

    def direction_approach(
        self, a: npt.ArrayLike, p: npt.ArrayLike, q_near: npt.ArrayLike
    ) -> float:
        """Return the approach angle φ [rad] of a tool direction a (3,) at the tool point p [m].

        The angle of a below the plane normal to axis 1, seen from p's side of axis 1 (the
        module's φ for a direction in the arm's plane; the elevation of any other, so that an
        orientation held in the world frame keeps its φ along a path). When p is on axis 1 the
        side is that of θ1 = q_near[0] (q_near: shape (4,) [rad]).
        """
        g = self.geometry
        forward = rotate(vec(g.w1), float(check_q(q_near, 4, "q_near")[0]), vec(g.x0))
        direction = check_q(a, 3, "a")
        length = float(np.linalg.norm(direction))
        if not length > 0:
            raise ConfigError("a must be a non-zero direction")
        phi, _ = kernel.direction_approach(
            vec(g.w1), vec(g.c1), vec(direction / length), vec(check_q(p, 3, "p")), forward
        )
        return phi

    def approach_range(
        self, p_target: npt.ArrayLike, q_prev: npt.ArrayLike | None = None
    ) -> tuple[ApproachInterval, ...]:
        """Return the approach angles φ at which some solution inside the joint ranges reaches p.

        φ is sampled every 0.25° over [−π, π] and each edge of the reachable set is bisected to
        float precision, so a reachable sliver narrower than 0.25° can be missed.

        Args:
            p_target: the tool point's position in the world frame [m], shape (3,).
            q_prev: the previous configuration (its θ1 is used when p is on axis 1), shape (4,).
        """
        p, prev = check_q(p_target, 3, "p_target"), check_q(q_prev, 4)
        out = np.zeros((kernel.MAX_INTERVALS, 3))
        n = kernel.range_kernel(self.geometry, p, float(prev[0]), out)
        return tuple(ApproachInterval(label(int(c)), float(a), float(b)) for c, a, b in out[:n])

    def _solve_at(
        self,
        p: Array,
        phi: float,
        prev: Array,
        fixed: tuple[float, bool] | None = None,
        T: Array = _NO_POSE,
    ) -> ClosedFormResult:
        """Solve at one approach angle φ [rad]; ``fixed`` = (θ1, over) restricts the branch."""
        n_branch, t1, on_axis = kernel.branches(self.geometry, p, float(prev[0]))
        if fixed is not None:
            t1s, overs = np.array([fixed[0]]), np.array([fixed[1]])
        else:
            t1s, overs = np.array([t1, t1 + np.pi][:n_branch]), np.array([False, True][:n_branch])
        q = np.zeros((kernel.MAX_SOLUTIONS, 4))
        codes = np.zeros(kernel.MAX_SOLUTIONS, dtype=np.int64)
        err = np.zeros((kernel.MAX_SOLUTIONS, 2))
        count, dropped, reached, flags = kernel.solve_at_kernel(
            self.geometry, p, phi, prev, t1s, overs, T, q, codes, err
        )
        if not reached:
            return ClosedFormResult(
                (), 0, f"outside the workspace: at φ = {np.degrees(phi):.2f}° the wrist (axis 4) "
                "is out of the elbow's reach",
            )  # fmt: skip
        if count == 0:
            return ClosedFormResult(
                (), dropped, f"every solution is outside the joint ranges ({dropped} dropped)"
            )
        source = "kept from the previous q" if fixed is None else "set by the orientation"
        notes = [f"singular: p on axis 1 (θ1 {source})"] if on_axis else []
        if flags & kernel.ELBOW_COINCIDE:
            notes.append("singular: elbow stretched or folded (elbow branches coincide)")
        position, rotation = err[:count].T.tolist()
        found = solutions(q[:count], codes[:count].tolist(), position, rotation, _LABELS)
        return ClosedFormResult(
            found, dropped, "; ".join(notes) or "inside the workspace", bool(notes)
        )
