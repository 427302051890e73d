"""Closed-form IK of PUMA-type 6R arms: every solution, up to 8, each labelled with its branch.

Applies to any chain whose axes 1 and 2 intersect, axes 2 and 3 are parallel, and axes 4, 5, 6
meet in one point (a spherical wrist); shoulder and elbow offsets are allowed. All geometry is read
from the chain's screw axes (nothing is typed in). The solution uses Paden-Kahan subproblems:
1. the target's wrist centre p_w follows from T_sd (the wrist centre is fixed in the tool frame);
2. θ3 from the distance ‖p_w − p_12‖ (p_12: where axes 1 and 2 meet) — subproblem 3, elbow up/down;
3. (θ1, θ2) carrying the rotated wrist centre to p_w — subproblem 2, shoulder right/left;
4. (θ4, θ5) aligning axis 6 — subproblem 2, wrist noflip/flip; θ6 by subproblem 1.
Singularities: wrist centre on axis 1 (θ1 free: the previous value is kept), θ5 at axes 4 ∥ 6 (only
θ4 ± θ6 is determined: split evenly from the previous q), elbow stretched (the branches coincide).

Branch labels are geometric functions of a configuration q and the chain (:meth:`PumaIK.label`),
computed from each solution's own angles, with ω_i the joint axes and every point at q:
- a: the direction of axes 2 and 3 (ω2 turned by θ1); the arm's plane is normal to a.
- d = p_w − p_12, the wrist centre seen from the shoulder (it includes the shoulder offset, the
  component of d along a, which every other definition below ignores).
- shoulder: ``right`` when (ω1 × a)·d > 0 — the wrist centre is in front of the plane holding
  axes 1 and 2 — else ``left``. The two θ1 of a wrist centre give opposite signs; they coincide
  where the sign is 0 (the shoulder singularity).
- elbow: ``up`` when the elbow (axis 3) and +ω1 are on the same side of the shoulder-wrist line in
  the arm's plane: (e·n)·(ω1·n) > 0 with n = a × d and e a point of axis 3 minus p_12 (ω1·n equals
  (ω1 × a)·d). The two θ3 mirror the elbow across that line; they coincide when stretched.
- wrist: ``flip`` when det[ω4, ω5, ω6] > 0, else ``noflip``. The two wrist solutions mirror ω5
  across the plane of ω4 and ω6, so the sign differs; it is 0 where axes 4 and 6 align. On the
  PUMA 560 this is θ5 < 0.
So the distinct solutions of one pose carry distinct labels, and a solution equal to q carries
``label(q)``.

The arithmetic is compiled (:mod:`ikservo.ik.closed_form._puma_kernel`); :meth:`PumaIK.solve_batch`
solves many poses in one call, and :meth:`PumaIK.nearest` is the tracking path (no records built).
:meth:`PumaIK.solve` builds its records straight from one compiled call's numbers, as
:meth:`PumaIK.solve_arrays` does its rows (:mod:`ikservo.ik.closed_form.puma_records`).
Non-finite inputs (NaN or ±inf in the pose or the previous q) are refused with a
:class:`ConfigError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import use_threads
from ikservo.ik.chain import Chain
from ikservo.ik.closed_form import _puma_batch as batch
from ikservo.ik.closed_form import _puma_kernel as kernel
from ikservo.ik.closed_form.axes import nearest_point, point_on_axis
from ikservo.ik.closed_form.puma_records import LABELS, result_of
from ikservo.ik.closed_form.puma_records import PumaArrays as PumaArrays
from ikservo.ik.closed_form.puma_records import PumaBatch as PumaBatch
from ikservo.ik.closed_form.puma_records import branch_label as branch_label
from ikservo.ik.closed_form.puma_records import describe as describe
from ikservo.ik.result import ClosedFormResult, Solution
from ikservo.ik.tolerances import GEOMETRY, PARALLEL
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
THREADED_FROM = 64  # poses per batch from which threads pay for their start-up
_ZEROS = np.zeros(6)  # the default previous q (the kernels only read it)
_F64 = np.dtype(np.float64)


@dataclass(frozen=True)
class PumaIK:
    """The closed-form solver of one PUMA-type chain.

    Attributes:
        chain: the kinematic chain.
        geometry: axes, points and tool data packed for the kernel, shape (ROWS, 3) (rows in
            :mod:`ikservo.ik.closed_form._puma_kernel`).
    """

    chain: Chain
    geometry: Array

    @classmethod
    def from_chain(cls, chain: Chain) -> PumaIK:
        """Derive the geometry from the screw axes and check that the arm is PUMA-type.

        Raises:
            ConfigError: the chain is not six revolute joints of the PUMA type.
        """
        if chain.n != 6 or not chain.revolute.all():
            raise ConfigError("PUMA-type closed-form IK needs six revolute joints")
        S = chain.S_space
        w = S[:3].T.copy()
        r = np.array([point_on_axis(S[:, i]) for i in range(6)])
        p_12, d12 = nearest_point([w[0], w[1]], [r[0], r[1]])
        if d12 > GEOMETRY or abs(abs(w[0] @ w[1]) - 1) < PARALLEL:
            raise ConfigError("PUMA-type closed-form IK needs axes 1 and 2 to intersect")
        if abs(abs(w[1] @ w[2]) - 1) > PARALLEL:
            raise ConfigError("PUMA-type closed-form IK needs axes 2 and 3 parallel")
        c_w, dw = nearest_point([w[3], w[4], w[5]], [r[3], r[4], r[5]])
        if dw > GEOMETRY:
            raise ConfigError("PUMA-type closed-form IK needs a spherical wrist (axes 4-6 meet)")
        R_M, p_M = chain.M[:3, :3], chain.M[:3, 3]
        perp = np.cross(w[5], w[4] if abs(w[4] @ w[5]) < 0.9 else w[3])
        perp /= np.linalg.norm(perp)
        G = np.zeros((kernel.ROWS, 3))
        G[kernel.W0 : kernel.W0 + 6], G[kernel.R0 : kernel.R0 + 6] = w, r
        G[kernel.P12], G[kernel.CW], G[kernel.CW_TOOL] = p_12, c_w, R_M.T @ (c_w - p_M)
        G[kernel.ELBOW] = r[2] + w[2] * (w[2] @ (p_12 - r[2])) - p_12
        G[kernel.B6], G[kernel.BX], G[kernel.XP] = R_M.T @ w[5], R_M.T @ perp, perp
        G[kernel.RM : kernel.RM + 3], G[kernel.PM] = R_M, p_M
        G[kernel.LOWER : kernel.LOWER + 2] = chain.q_lower.reshape(2, 3)
        G[kernel.UPPER : kernel.UPPER + 2] = chain.q_upper.reshape(2, 3)
        # 4 ⟂ 5, 5 ⟂ 6 and 4 ∥ 6 at q = 0: Rot(ω4, π) Rot(ω5, −θ5) Rot(ω6, π) = Rot(ω5, θ5)
        ortho = abs(w[3] @ w[4]) < 1e-12 and abs(w[4] @ w[5]) < 1e-12
        G[kernel.FLIP, 0] = float(ortho and abs(abs(w[3] @ w[5]) - 1) < 1e-12)
        return cls(chain, G)

    def solve_batch(
        self, T_sd: npt.ArrayLike, q_prev: npt.ArrayLike | None = None, residuals: bool = True
    ) -> PumaBatch:
        """Solve N poses in one compiled call.

        Args:
            T_sd: desired tool poses in the world frame, shape (N, 4, 4).
            q_prev: previous configurations, shape (N, 6) (default zeros): free joints at
                singularities keep their values and angles wrap nearest to them.
            residuals: compute each solution's FK residual (about a sixth of the cost); without,
                the errors are NaN.

        Raises:
            ConfigError: a pose or a previous q holds NaN or inf (the message names the first).
        """
        T = np.ascontiguousarray(T_sd, dtype=np.float64)
        prev = (
            np.zeros((T.shape[0], 6))
            if q_prev is None
            else np.ascontiguousarray(q_prev, dtype=np.float64)
        )
        solve = batch.solve_many_kernel
        if len(T) >= THREADED_FROM and use_threads():
            solve = batch.solve_batch_kernel
        (q, branch, err, info), bad = solve(T, prev, self.geometry, residuals)
        if bad:
            k = int(np.argmax(info[:, 2] == kernel.NOT_FINITE))
            _refuse_non_finite(T[k], prev[k], f"[{k}]")
        return PumaBatch(
            q, info[:, 0], branch, err[..., 0], err[..., 1], info[:, 1], info[:, 2], info[:, 3]
        )

    def solve(self, T_sd: npt.ArrayLike, q_prev: npt.ArrayLike | None = None) -> ClosedFormResult:
        """Return every solution for the tool pose ``T_sd`` (4, 4) inside the joint ranges.

        One compiled call returns the records' numbers (:func:`batch.solve_records_kernel`), and
        :func:`result_of` makes the records: each q is a view of one row of the kernel's output.

        Args:
            T_sd: the desired pose of the tool site in the world frame, shape (4, 4).
            q_prev: the previous configuration, shape (6,) [rad]: free joints at singularities
                keep its values and angles wrap nearest to it. Default zeros.

        Raises:
            ConfigError: T_sd or q_prev of the wrong shape, or holding NaN or inf.
        """
        T = np.ascontiguousarray(T_sd, dtype=_F64)
        prev = _ZEROS if q_prev is None else np.ascontiguousarray(q_prev, dtype=_F64)
        if T.shape != (4, 4) or prev.shape != (6,):
            raise ConfigError(f"T_sd must be (4, 4) and q_prev (6,), got {T.shape}, {prev.shape}")
        q, codes, position, rotation, dropped, status, flags = batch.solve_records_kernel(
            T, prev, self.geometry
        )
        if status == kernel.NOT_FINITE:
            _refuse_non_finite(T, prev)
        return result_of(q, codes, position, rotation, dropped, status, flags)

    def solve_arrays(self, T_sd: Array, q_prev: Array, residuals: bool = True) -> PumaArrays:
        """Every solution of one pose as arrays: the fast single-pose call (no records).

        Args:
            T_sd: the desired tool pose, shape (4, 4), float64.
            q_prev: the previous configuration, shape (6,), float64.
            residuals: compute each solution's FK residual; without, the errors are NaN.
        """
        found = PumaArrays._make(batch.solve_one_kernel(T_sd, q_prev, self.geometry, residuals))
        if found.status == kernel.NOT_FINITE:
            _refuse_non_finite(T_sd, q_prev)
        return found

    def nearest(self, T_sd: Array, q_prev: Array) -> Solution | None:
        """Return the solution nearest to ``q_prev`` (Euclidean, wrapped angles), or None.

        Raises:
            ConfigError: T_sd or q_prev holds NaN or inf.
        """
        T, prev = np.asarray(T_sd, dtype=np.float64), np.asarray(q_prev, dtype=np.float64)
        q, code, position, rotation, found = batch.nearest_kernel(T, prev, self.geometry)
        if not found:
            _refuse_non_finite(T, prev)  # only the failure path pays for the check
            return None
        return Solution(q, LABELS[code], position, rotation)

    def label(self, q: npt.ArrayLike) -> str:
        """Return the branch label of a configuration q (6,) [rad] (definitions: module docstring).

        Raises:
            ConfigError: q is not six finite numbers.
        """
        angles = np.asarray(q, dtype=np.float64)
        if angles.shape != (6,) or not np.isfinite(angles).all():
            raise ConfigError(f"q must be 6 finite angles [rad], got {angles.tolist()}")
        return branch_label(kernel.branch_code(self.geometry, angles))


def _refuse_non_finite(T_sd: Array, q_prev: Array, index: str = "") -> None:
    """Raise a ConfigError naming the argument (``index``: which pose) that holds NaN or inf."""
    for name, value in (("T_sd", T_sd), ("q_prev", q_prev)):
        if not np.isfinite(value).all():
            raise ConfigError(f"{name}{index} holds a non-finite number (NaN or inf)")
