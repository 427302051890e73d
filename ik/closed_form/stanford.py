"""Closed-form IK of Stanford-type arms (RRP + spherical wrist): every solution, each labelled.

Applies to any chain of two revolute joints whose axes meet (at p_12), a prismatic joint, and a
spherical wrist whose centre the slide carries; the slide line may pass beside p_12 (the Stanford
arm's shoulder offset d2). All geometry is read from the chain's screw axes (nothing is typed in):
1. the wrist centre p_w follows from T_sd (it is fixed in the tool frame);
2. d3 from the distance: at θ1 = θ2 = 0 the slide puts the wrist centre at p_12 + u(d3),
   u(d3) = u0 + d3·v3, and rotations about axes 1 and 2 keep distances to p_12, so
   ‖u(d3)‖ = ‖p_w − p_12‖: d3 = d* ± √(‖p_w − p_12‖² − h²), with d* = −u0·v3 and h the distance
   from p_12 to the slide line (h = d2 for the Stanford arm);
3. (θ1, θ2) carrying u(d3) to p_w − p_12 — Paden-Kahan subproblem 2, two solutions: for the
   Stanford arm θ1 = atan2(y, x) − atan2(d2, ±√(x² + y² − d2²)), θ2 = atan2(r, s) and its mirror;
4. (θ4, θ5) aligning axis 6 — subproblem 2, two solutions; θ6 by subproblem 1.

Branch labels (functions of q and the chain only, :meth:`StanfordIK.branch_label`), so distinct
solutions carry distinct labels:
- ``shoulder=left`` when the wrist centre lies behind the plane of axes 1 and 2(q),
  (p_w(q) − p_12)·(ω1 × ω2(q)) < 0; ``right`` otherwise (the sign of subproblem 2's γ).
- ``boom=back`` when q3 < d*, the wrist centre on the far side of the slide line's point nearest
  p_12; ``out`` otherwise. The Stanford arm has d* = 0, so its slide range (d3 > 0) admits ``out``
  only: up to 4 solutions, and the ``back`` ones count as dropped outside the limits.
- ``wrist=flip`` when (e^[ω5]θ5 ω6)·(ω4 × ω5) > 0, with the axes at q = 0; ``noflip`` otherwise.
  For the Stanford (and PUMA) wrist, ω4 ∥ ω6 ⟂ ω5 at q = 0, this is θ5 < 0.

Singularities: wrist centre on axis 1 (θ1 kept from q_prev), axes 4 and 6 aligned (θ5 = 0 for the
Stanford arm: θ4 kept from q_prev), the two shoulder or boom branches coinciding; d3 at a limit of
its range is reported in the reason too. The arithmetic is compiled
(:mod:`ikservo.ik.closed_form._stanford_kernel`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form import _stanford_kernel as kernel
from ikservo.ik.closed_form._closed_form_kernel import nearest_row
from ikservo.ik.closed_form.axes import nearest_point, point_on_axis
from ikservo.ik.closed_form.records import label_table, solutions
from ikservo.ik.result import ClosedFormResult, Solution, check_pose, check_q
from ikservo.ik.tolerances import GEOMETRY, LIMIT, PARALLEL
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
_KINDS = (True, True, False, True, True, True)  # revolute, revolute, prismatic, spherical wrist
_NOTES = (
    (kernel.BOOM_COINCIDE, "singular: boom branches coincide (wrist centre at the boom's base)"),
    (kernel.ON_AXIS_1, "singular: wrist centre on axis 1 (θ1 kept from the previous q)"),
    (kernel.SHOULDER_COINCIDE, "singular: shoulder branches coincide"),
    (kernel.WRIST_ALIGNED, "singular: wrist axes 4 and 6 aligned (θ4 kept from the previous q)"),
    (kernel.D3_LOWER, "on the workspace boundary: d3 at its lower limit"),
    (kernel.D3_UPPER, "on the workspace boundary: d3 at its upper limit"),
)
_SINGULAR = (
    kernel.BOOM_COINCIDE | kernel.ON_AXIS_1 | kernel.SHOULDER_COINCIDE | kernel.WRIST_ALIGNED
)


def label(code: int) -> str:
    """Return the label of a branch code (bits ``kernel.LEFT``, ``BACK``, ``FLIP``)."""
    shoulder = "left" if code & kernel.LEFT else "right"
    boom = "back" if code & kernel.BACK else "out"
    wrist = "flip" if code & kernel.FLIP else "noflip"
    return f"shoulder={shoulder} boom={boom} wrist={wrist}"


_LABELS = label_table(label, kernel.MAX_SOLUTIONS)  # the label of each branch code


class KernelOutput(NamedTuple):
    """One pose's kernel outcome.

    Attributes:
        q: solutions, shape (8, 6) [rad, m]; rows past ``found`` are unused.
        codes: branch codes (see :func:`label`), shape (8,).
        err: position [m] and rotation [rad] errors per solution, shape (8, 2).
        found: solutions found inside the joint ranges.
        dropped: solutions with no representative inside the ranges.
        status: ``kernel.OK``, ``TOO_NEAR`` or ``NO_SHOULDER``.
        flags: singularity and boundary bits (``kernel.BOOM_COINCIDE`` …).
    """

    q: Array
    codes: npt.NDArray[np.int64]
    err: Array
    found: int
    dropped: int
    status: int
    flags: int


@dataclass(frozen=True)
class StanfordIK:
    """The closed-form solver of one Stanford-type chain.

    Attributes:
        chain: the kinematic chain.
        geometry: axes, points, tool data and limits for the kernel.
    """

    chain: Chain
    geometry: kernel.StanfordGeometry

    @classmethod
    def from_chain(cls, chain: Chain) -> StanfordIK:
        """Derive the geometry from the screw axes and check that the arm is Stanford-type.

        Raises:
            ConfigError: the chain is not RRP with intersecting axes 1, 2 and a spherical wrist.
        """
        if chain.n != 6 or tuple(bool(r) for r in chain.revolute) != _KINDS:
            raise ConfigError(
                "Stanford-type closed-form IK needs joints revolute, revolute, prismatic, "
                "then three revolute"
            )
        S = chain.S_space
        w = S[:3, [0, 1, 3, 4, 5]].T.copy()
        r = [point_on_axis(S[:, i]) for i in (0, 1, 3, 4, 5)]
        p12, d12 = nearest_point([w[0], w[1]], [r[0], r[1]])
        if d12 > GEOMETRY or abs(abs(w[0] @ w[1]) - 1) < PARALLEL:
            raise ConfigError("Stanford-type closed-form IK needs axes 1 and 2 to intersect")
        c_w, dw = nearest_point([w[2], w[3], w[4]], r[2:])
        if dw > GEOMETRY:
            raise ConfigError(
                "Stanford-type closed-form IK needs a spherical wrist (axes 4-6 meet in a point)"
            )
        v3, u0 = S[3:, 2].copy(), c_w - p12
        d_star = -float(u0 @ v3)
        x6 = np.cross(w[4], w[3] if abs(w[3] @ w[4]) < 0.9 else w[2])
        x6 /= np.linalg.norm(x6)
        R_M, p_M = chain.M[:3, :3], chain.M[:3, 3]
        geometry = kernel.StanfordGeometry(
            w, np.cross(w[0], w[1]), np.cross(w[2], w[3]), p12, v3, u0, R_M.T @ (c_w - p_M),
            R_M.T @ w[4], R_M.T @ x6, x6, S.copy(), chain.M.copy(), chain.q_lower.copy(),
            chain.q_upper.copy(), chain.revolute.copy(), d_star, float(u0 @ u0) - d_star**2,
        )  # fmt: skip
        return cls(chain, geometry)

    def branch_label(self, q: npt.ArrayLike) -> str:
        """Return the label of a configuration q, shape (6,) [rad, m] (see the module docstring)."""
        return label(kernel.label_code(self.geometry, check_q(q, 6, "q")))

    def solve(self, T_sd: npt.ArrayLike, q_prev: npt.ArrayLike | None = None) -> ClosedFormResult:
        """Return every solution for the tool pose ``T_sd`` inside the joint ranges.

        Args:
            T_sd: the desired pose of the tool site in the world frame, shape (4, 4).
            q_prev: the previous configuration, shape (6,) [rad, m]: free joints at singularities
                keep its values and angles wrap nearest to it. Default zeros.

        Raises:
            ConfigError: a non-finite or malformed pose or q_prev.
        """
        T, prev = check_pose(T_sd), check_q(q_prev, 6)
        q, codes, err, count, dropped, status, flags = self._arrays(T, prev)
        if status == kernel.TOO_NEAR:
            reason = "outside the workspace: wrist centre nearer the shoulder than the boom line"
            return ClosedFormResult((), 0, reason)
        if status == kernel.NO_SHOULDER:
            return ClosedFormResult((), 0, "outside the workspace: no shoulder solution")
        if count == 0:
            return ClosedFormResult((), dropped, self._all_dropped(T, dropped))
        position, rotation = err[:count].T.tolist()
        found = solutions(q[:count], codes[:count].tolist(), position, rotation, _LABELS)
        notes = [text for bit, text in _NOTES if flags & bit]
        reason = "; ".join(notes) or "inside the workspace"
        return ClosedFormResult(found, dropped, reason, bool(flags & _SINGULAR))

    def nearest(self, T_sd: npt.ArrayLike, q_prev: npt.ArrayLike) -> Solution | None:
        """Return the solution nearest to ``q_prev`` (6,) (Euclidean, wrapped angles), or None.

        The tracking path: no record is built for the other solutions.
        """
        prev = check_q(q_prev, 6)
        q, codes, err, count, *_ = self._arrays(check_pose(T_sd), prev)
        i = nearest_row(q, count, prev)
        if i < 0:
            return None
        return Solution(q[i].copy(), _LABELS[codes[i]], float(err[i, 0]), float(err[i, 1]))

    def _arrays(self, T: Array, prev: Array) -> KernelOutput:
        """Run the kernel on one pose T (4, 4) near prev (6,)."""
        q = np.zeros((kernel.MAX_SOLUTIONS, 6))
        codes = np.zeros(kernel.MAX_SOLUTIONS, dtype=np.int64)
        err = np.zeros((kernel.MAX_SOLUTIONS, 2))
        return KernelOutput(
            q, codes, err, *kernel.solve_kernel(T, prev, self.geometry, q, codes, err)
        )

    def _all_dropped(self, T: Array, dropped: int) -> str:
        """The reason when every solution lies outside the ranges, with the d3 it would need."""
        g = self.geometry
        rel = T[:3, :3] @ g.c_tool + T[:3, 3] - g.p12
        root = float(np.sqrt(max(float(rel @ rel) - g.h2, 0.0)))
        d3 = [g.d_star + s * root for s in (1, -1)]
        lo, hi = g.lower[2], g.upper[2]
        text = (
            f"every solution is outside the joint ranges ({dropped} dropped; "
            f"d3 = {', '.join(f'{d:.6g}' for d in d3)} m needed, range {lo:.6g} … {hi:.6g} m)"
        )
        if not any(lo - LIMIT <= d <= hi + LIMIT for d in d3):  # the boom cannot reach it at all
            return f"outside the workspace: {text}"
        return text
