"""The closed forms' typed records, built in one step from the numbers a kernel returned.

A closed form finds up to 8 solutions a call. Their records used to cost several times the
compiled solve: a frozen dataclass per solution, filled field by field from numpy scalars. Here each
:class:`ikservo.ik.result.Solution` is a named tuple made by ``tuple.__new__`` (no Python-level
constructor) from a row view of the kernel's q, a label looked up by branch code and two errors that
arrive as Python numbers (a tuple the kernel returned, or one ``tolist``). The PUMA-type, Stanford-
type and 4-DOF closed forms all build theirs here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from ikservo.ik.result import Solution

Array = npt.NDArray[np.float64]


def label_table(label: Callable[[int], str], count: int) -> tuple[str, ...]:
    """Return the labels of the branch codes 0 … count − 1, indexed by code."""
    return tuple(label(code) for code in range(count))


def solutions(
    q: Array,
    codes: Sequence[int],
    position_error: Sequence[float],
    rotation_error: Sequence[float],
    labels: Sequence[str],
) -> tuple[Solution, ...]:
    """Return the records of the k = len(q) solutions in q.

    Args:
        q: the solutions, shape (k, n) [rad or m]; each record's q is a view of one row, so q
            must be an array nobody writes into afterwards (a kernel's fresh output, or a copy).
        codes: their branch codes, ints; entries past the k-th are ignored.
        position_error: ‖p(q) − p_d‖ of each [m], floats; entries past the k-th are ignored.
        rotation_error: the rotation angle error of each [rad], floats; as position_error.
        labels: the label of each branch code, indexed by code (:func:`label_table`).
    """
    new = tuple.__new__
    return tuple(
        [
            new(Solution, (q[i], labels[codes[i]], position_error[i], rotation_error[i]))
            for i in range(len(q))
        ]
    )
