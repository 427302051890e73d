"""The step test's default step sizes, as a user types them (``ikservo gains step --size``).

One step per joint kind: a hinge's in deg, a slide's in m. ``ikservo gains step`` steps a joint by
this much unless told otherwise, and a tuning run's ``step_response.png`` steps every joint by it
(:func:`ikservo.controllers.step_test.simulate_joint_step` itself takes the step in rad or m).
Standard library only: ``ikservo --help`` shows them without importing the simulation.
"""

from __future__ import annotations

STEP_DEG = 0.5  # a hinge's default step [deg]
STEP_M = 0.005  # a slide's default step [m]


def default_step(hinge: bool) -> float:
    """The default step of a joint as typed: [deg] for a hinge, [m] for a slide."""
    return STEP_DEG if hinge else STEP_M
