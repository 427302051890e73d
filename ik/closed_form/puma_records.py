"""The PUMA-type closed form's outcomes: one pose's arrays, a batch's, and their typed records.

:class:`PumaArrays` (one pose, :meth:`ikservo.ik.closed_form.puma.PumaIK.solve_arrays`) and
:class:`PumaBatch` (N poses, ``solve_batch``) hold what the kernel returned. :func:`result_of`
builds the :class:`ikservo.ik.result.ClosedFormResult` of one pose from a kernel's numbers
(:func:`ikservo.ik.closed_form.records.solutions`): ``PumaIK.solve`` calls it on its one compiled
call's output, :meth:`PumaBatch.result` on a batch's row. Branch codes and labels are defined in
:mod:`ikservo.ik.closed_form.puma`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.ik.closed_form import _puma_kernel as kernel
from ikservo.ik.closed_form.records import label_table, solutions
from ikservo.ik.result import ClosedFormResult

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

_NOTES = (
    (kernel.STRETCHED, "singular: arm fully stretched or folded (elbow branches coincide)"),
    (kernel.ON_AXIS_1, "singular: wrist centre on axis 1 (θ1 kept from the previous q)"),
    (kernel.SHOULDER_COINCIDE, "singular: shoulder branches coincide"),
    (
        kernel.WRIST_ALIGNED,
        "singular: wrist axes 4 and 6 aligned (θ4 ± θ6 split from the previous q)",
    ),
)


def branch_label(code: int) -> str:
    """Return the label of a branch code: 4·(shoulder left) + 2·(elbow down) + (wrist flip).

    The definitions are in :mod:`ikservo.ik.closed_form.puma`'s docstring;
    :meth:`ikservo.ik.closed_form.puma.PumaIK.label` labels a configuration.
    """
    shoulder = "left" if code & 4 else "right"
    elbow = "down" if code & 2 else "up"
    wrist = "flip" if code & 1 else "noflip"
    return f"shoulder={shoulder} elbow={elbow} wrist={wrist}"


LABELS = label_table(branch_label, kernel.MAX_SOLUTIONS)  # the label of each branch code


def _notes(flags: int) -> str:
    """The reason of a reachable pose with solutions, from its singularity bits."""
    notes = [text for bit, text in _NOTES if flags & bit]
    return "; ".join(notes) if notes else "inside the workspace"


_REACHED = tuple(_notes(flags) for flags in range(16))  # the reason of each combination of bits


def describe(count: int, dropped: int, status: int, flags: int) -> str:
    """Return the reason, in words, for one pose's kernel outcome."""
    if status == kernel.OK and count:
        return _REACHED[flags]
    if status == kernel.WRIST_OUT_OF_REACH:
        return "outside the workspace: wrist centre out of reach"
    if status == kernel.NO_SHOULDER:
        return "outside the workspace: no shoulder solution"
    if status == kernel.NOT_FINITE:
        return "the target or the previous q holds a non-finite number"
    return f"every solution is outside the joint ranges ({dropped} dropped)"


@dataclass(frozen=True)
class PumaBatch:
    """The closed-form solutions of N poses (from :meth:`PumaIK.solve_batch`).

    Attributes:
        q: solutions, shape (N, 8, 6) [rad]; rows past ``count[n]`` are unused.
        count: solutions found inside the joint ranges per pose, shape (N,).
        branch: branch codes (see :func:`branch_label`), shape (N, 8).
        position_error: ‖p(q) − p_d‖ per solution [m], shape (N, 8).
        rotation_error: rotation angle error per solution [rad], shape (N, 8).
        dropped_outside_limits: solutions with no representative inside the ranges, shape (N,).
        status: 0 reachable, 1 wrist centre out of reach, 2 no shoulder solution, shape (N,).
        flags: singularity bits (``ikservo.ik.closed_form._puma_kernel.STRETCHED`` …), shape (N,).
    """

    q: Array
    count: IntArray
    branch: IntArray
    position_error: Array
    rotation_error: Array
    dropped_outside_limits: IntArray
    status: IntArray
    flags: IntArray

    def result(self, n: int) -> ClosedFormResult:
        """Return pose n's outcome as a :class:`ClosedFormResult` (q copied from the batch)."""
        c = int(self.count[n])
        return result_of(
            self.q[n, :c].copy(),
            self.branch[n, :c].tolist(),
            self.position_error[n, :c].tolist(),
            self.rotation_error[n, :c].tolist(),
            int(self.dropped_outside_limits[n]),
            int(self.status[n]),
            int(self.flags[n]),
        )


class PumaArrays(NamedTuple):
    """The k solutions of one pose (from :meth:`PumaIK.solve_arrays`).

    A named tuple, so that the kernel's result becomes the record without a Python-level
    constructor (a frozen dataclass took 0.6 µs of a 3 µs call).

    Attributes:
        rows: one row per solution inside the joint ranges, shape (k, 9): q (6) [rad], branch
            code (see :func:`branch_label`), position error [m], rotation error [rad].
        dropped_outside_limits: solutions with no representative inside the ranges.
        status: 0 reachable, 1 wrist centre out of reach, 2 no shoulder solution.
        flags: singularity bits (see :func:`describe`).
    """

    rows: Array
    dropped_outside_limits: int
    status: int
    flags: int

    @property
    def q(self) -> Array:
        """The solutions, shape (k, 6) [rad]."""
        return self.rows[:, :6]

    @property
    def reason(self) -> str:
        """Why, in words (as :attr:`ClosedFormResult.reason`)."""
        return describe(len(self.rows), self.dropped_outside_limits, self.status, self.flags)


def result_of(
    q: Array,
    codes: Sequence[int],
    position_error: Sequence[float],
    rotation_error: Sequence[float],
    dropped: int,
    status: int,
    flags: int,
) -> ClosedFormResult:
    """Return one pose's typed record from the kernel's outcome.

    Args:
        q: the k solutions, shape (k, 6) [rad]; each record's q is a view of one row.
        codes: their branch codes (see :func:`branch_label`), ints; entries past k are ignored.
        position_error: their position errors [m], floats; entries past k are ignored.
        rotation_error: their rotation errors [rad], floats; entries past k are ignored.
        dropped: solutions with no representative inside the ranges.
        status: the kernel's status (``kernel.OK`` …).
        flags: the singularity bits.
    """
    found = solutions(q, codes, position_error, rotation_error, LABELS)
    if status == kernel.OK and found:  # the common case, without a constructor call
        return tuple.__new__(ClosedFormResult, (found, dropped, _REACHED[flags], flags != 0))
    reason = describe(len(found), dropped, status, flags)
    return ClosedFormResult(found, dropped, reason, bool(flags) and status == kernel.OK)
