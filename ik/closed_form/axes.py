"""Points on a chain's screw axes: the geometry the closed forms read from a model.

A revolute screw axis S = (ω, v) with ‖ω‖ = 1 passes through r = ω × v (its point nearest the
origin); several axes meet where the least-squares point nearest to all of them is at distance
zero from each. :mod:`ikservo.ik.closed_form.puma`, :mod:`ikservo.ik.closed_form.stanford` and
:mod:`ikservo.ik.closed_form.arm4dof` check their families' intersections and parallels with these.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


def point_on_axis(S: Array) -> Array:
    """Return the point of a revolute screw axis S (6,) nearest the origin, r = ω × v [m]."""
    return np.asarray(np.cross(S[:3], S[3:]), dtype=np.float64)


def nearest_point(ws: Sequence[Array], rs: Sequence[Array]) -> tuple[Array, float]:
    """Return the least-squares point nearest to several lines and its largest distance to one.

    Args:
        ws: the lines' unit directions, each (3,); at least two of them not parallel.
        rs: a point on each line [m], each (3,).

    Returns:
        (the point (3,) [m], its largest distance to a line [m]).
    """
    A = sum(np.eye(3) - np.outer(w, w) for w in ws)
    b = sum((np.eye(3) - np.outer(w, w)) @ r for w, r in zip(ws, rs, strict=True))
    x: Array = np.linalg.solve(A, b).astype(np.float64)
    dist = max(
        float(np.linalg.norm((np.eye(3) - np.outer(w, w)) @ (x - r)))
        for w, r in zip(ws, rs, strict=True)
    )
    return x, dist
