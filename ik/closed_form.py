"""Pick the closed-form solver a chain admits: PUMA-type 6R, planar 2R, or none."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from ik.chain import Chain
from ik.planar2r import Planar2R
from ik.puma import PumaIK
from ik.result import ClosedFormResult, Solution, pose_errors
from models.errors import ConfigError

Array = npt.NDArray[np.float64]
ClosedForm = Callable[[Array, Array], ClosedFormResult]


def closed_form_solver(chain: Chain) -> ClosedForm | None:
    """Return ``solve(T_sd (4, 4), q_prev (n,)) -> ClosedFormResult`` for the chain, or None.

    For the planar 2R arm only the position of T_sd is a target; each solution's rotation error is
    still measured against T_sd's orientation, so an unreachable orientation shows.
    """
    try:
        return PumaIK.from_chain(chain).solve
    except ConfigError:
        pass
    try:
        planar = Planar2R.from_chain(chain)
    except ConfigError:
        return None

    def solve(T_sd: Array, q_prev: Array) -> ClosedFormResult:
        result = planar.solve(T_sd[:3, 3], q_prev)
        solutions = tuple(
            Solution(s.q, s.branch, *pose_errors(chain, s.q, T_sd)) for s in result.solutions
        )
        return ClosedFormResult(
            solutions, result.dropped_outside_limits, result.reason, result.singular
        )

    return solve
