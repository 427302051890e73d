"""Joint values as a user types them: hinges in deg, slides in m.

A scenario's ``initial.q``, ``ikservo gains --q`` and ``ikservo ik --q0`` take one number per joint
of the chain, a hinge's angle in deg (in rad with ``ikservo ik --rad``) and a slide's travel in m;
the simulation works in rad and m. :func:`q_from_typed` converts what was typed,
:func:`typed_from_q` converts back for showing. ``revolute`` is the chain's mask of hinges
(:attr:`ikservo.ik.chain.Chain.revolute`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


def q_from_typed(values: npt.ArrayLike, revolute: npt.ArrayLike, degrees: bool = True) -> Array:
    """Return typed joint values in rad (hinges) and m (slides), as a new array.

    Args:
        values: one per joint: hinges in deg (in rad when ``degrees`` is False), slides in m.
        revolute: True for each hinge, shape (n,).
        degrees: the hinges were typed in deg.
    """
    q = np.array(values, dtype=np.float64)
    if degrees:
        hinge = np.asarray(revolute, dtype=bool)
        q[hinge] = np.deg2rad(q[hinge])
    return q


def typed_from_q(q: npt.ArrayLike, revolute: npt.ArrayLike, degrees: bool = True) -> Array:
    """Return joint values as a user types them: hinges in deg (or rad), slides in m.

    Args:
        q: one per joint [rad for hinges, m for slides].
        revolute: True for each hinge, shape (n,).
        degrees: show the hinges in deg.
    """
    values = np.array(q, dtype=np.float64)
    return (
        np.where(np.asarray(revolute, dtype=bool), np.rad2deg(values), values)
        if degrees
        else values
    )


def value_from_typed(value: float, hinge: bool) -> float:
    """One joint's typed value (deg for a hinge, m for a slide) in rad or m."""
    return float(q_from_typed([value], [hinge])[0])
