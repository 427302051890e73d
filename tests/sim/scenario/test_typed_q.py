"""Joint values as typed (hinges in deg, slides in m), converted in one place."""

from __future__ import annotations

import math

import numpy as np

from ikservo.sim.scenario.typed_q import q_from_typed, typed_from_q, value_from_typed

REVOLUTE = np.array([True, True, False])  # the Stanford arm's first three: two hinges, the boom


def test_hinges_are_converted_and_slides_kept() -> None:
    typed = [90.0, -45.0, 0.7]
    q = q_from_typed(typed, REVOLUTE)
    assert q.tolist() == [math.pi / 2, -math.pi / 4, 0.7]
    assert typed_from_q(q, REVOLUTE).tolist() == typed
    assert q_from_typed(q, REVOLUTE, degrees=False).tolist() == q.tolist()  # ikservo ik --rad
    assert typed_from_q(q, REVOLUTE, degrees=False).tolist() == q.tolist()


def test_the_input_is_never_changed_and_one_value_converts_alike() -> None:
    typed = np.array([30.0, 60.0, 0.5])
    q = q_from_typed(typed, REVOLUTE)
    assert typed.tolist() == [30.0, 60.0, 0.5] and q is not typed
    assert value_from_typed(0.5, True) == math.radians(0.5)  # the default step, bit for bit
    assert value_from_typed(0.005, False) == 0.005
