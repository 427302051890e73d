"""Closed-form IK of the planar 2R arm: both branches, boundary, outside, folded, labels."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.planar2r import Planar2R
from ikservo.ik.kinematics import fk
from ikservo.models.errors import ConfigError
from ikservo.models.loader import load

CHAIN = Chain.from_model(load("planar_2r").model)
SOLVER = Planar2R.from_chain(CHAIN)


def test_textbook_target_has_both_branches() -> None:
    result = SOLVER.solve(fk(CHAIN, np.deg2rad([30, 90]))[:3, 3])
    assert result.reason == "inside the workspace"
    assert [s.branch for s in result.solutions] == ["righty", "lefty"]
    np.testing.assert_allclose(result.solutions[0].q, np.deg2rad([30, 90]), atol=1e-12)
    np.testing.assert_allclose(result.solutions[1].q, np.deg2rad([120, -90]), atol=1e-12)


@given(st.floats(-np.pi, np.pi), st.floats(0.05, np.pi - 0.05), st.booleans())
def test_round_trip(t1: float, t2: float, flip: bool) -> None:
    q = np.array([t1, -t2 if flip else t2])
    result = SOLVER.solve(fk(CHAIN, q)[:3, 3], q_near=q)
    assert len(result.solutions) == 2
    for s in result.solutions:
        assert s.position_error < 1e-12
    assert min(np.abs(s.q - q).max() for s in result.solutions) < 1e-9


@given(st.floats(-np.pi, np.pi), st.floats(-7.0, -1.0), st.booleans(), st.booleans())
def test_next_to_the_boundary_both_branches_stay_exact(
    t1: float, log_phi: float, flip: bool, folded: bool
) -> None:
    # θ2 within 1e-7..1e-1 rad of stretched (0) or folded (π): two exact solutions, labelled by
    # the side of the elbow, the generating q among them
    phi = 10.0**log_phi * (2.0 if log_phi < -6.8 else 1.0)  # keep clear of the rounding band
    t2 = (np.pi - phi if folded else phi) * (-1 if flip else 1)
    q = np.array([t1, t2])
    result = SOLVER.solve(fk(CHAIN, q)[:3, 3], q_near=q)
    assert len(result.solutions) == 2, result.reason
    assert max(s.position_error for s in result.solutions) < 1e-14
    assert sorted(s.branch for s in result.solutions) == ["lefty", "righty"]
    own = min(result.solutions, key=lambda s: np.abs(s.q - q).max())
    assert np.abs(own.q - q).max() < max(1e-9, 1e-15 / phi)
    assert own.branch == SOLVER.label(q) == ("lefty" if flip else "righty")


def test_boundary_outside_and_base() -> None:
    boundary = SOLVER.solve(np.array([0.0, 2.0, 0.0]))
    assert len(boundary.solutions) == 1 and boundary.reason == "on the workspace boundary"
    assert boundary.solutions[0].branch == "stretched" and boundary.singular
    np.testing.assert_allclose(boundary.solutions[0].q, [np.pi / 2, 0.0], atol=1e-7)
    outside = SOLVER.solve(np.array([2.5, 0.0, 0.0]))
    assert not outside.success and outside.reason.startswith("outside the workspace")


def test_folded_at_the_base_is_one_solution_with_theta1_free() -> None:
    # issue 11: 0 solutions came back, though the folded arm reaches the base with any θ1
    base = SOLVER.solve(np.zeros(3), q_near=np.array([0.7, 0.0]))
    assert base.singular and "θ1 is free" in base.reason
    (s,) = base.solutions
    assert s.branch == "folded" and s.position_error < 1e-15
    assert s.q[0] == pytest.approx(0.7) and abs(abs(s.q[1]) - np.pi) < 1e-12


@pytest.mark.parametrize("beyond", [1e-13, 1e-12, 5e-12, 1e-9])
def test_just_beyond_the_reach_is_never_two_identical_solutions(beyond: float) -> None:
    # issue 11: 1e-12 m beyond reach gave "righty" and "lefty", identical, "inside the workspace"
    result = SOLVER.solve(np.array([2.0 + beyond, 0.0, 0.0]))
    assert len(result.solutions) <= 1 and result.reason != "inside the workspace"
    if result.solutions:
        assert result.solutions[0].branch == "stretched"
        assert result.solutions[0].position_error <= 1e-12 + 1e-16
    else:
        assert result.reason.startswith("outside the workspace")


def test_off_the_plane_is_out_of_reach() -> None:
    result = SOLVER.solve(np.array([1.0, 0.8, 1.0]))
    assert not result.success and "1 m off the arm's plane" in result.reason
    # within the tolerance it is reached, and the residual says by how much
    near = SOLVER.solve(np.array([1.0, 0.8, 1e-6]), tolerance=1e-5)
    assert len(near.solutions) == 2
    assert all(abs(s.position_error - 1e-6) < 1e-12 for s in near.solutions)


def test_labels_are_the_side_of_the_elbow() -> None:
    # ω = +z: righty when the elbow is right of the line from the base to the tool point
    assert SOLVER.label([0.3, 1.0]) == "righty" and SOLVER.label([0.3, -1.0]) == "lefty"
    assert SOLVER.label([0.3, 0.0]) == "stretched" and SOLVER.label([0.3, np.pi]) == "folded"
    elbow = fk(CHAIN, [0.3, 0.0])[:3, 3] / 2
    tool = fk(CHAIN, [0.3, 1.0])[:3, 3]
    assert np.cross(elbow, tool)[2] > 0  # the definition, for the righty configuration


@pytest.mark.parametrize(
    ("argument", "p", "q_near"),
    [("p_target", [np.nan, 0.0, 0.0], [0.0, 0.0]), ("q_near", [1.0, 0.5, 0.0], [0.0, np.inf])],
)
def test_non_finite_input_is_a_config_error(
    argument: str, p: list[float], q_near: list[float]
) -> None:
    with pytest.raises(ConfigError, match=argument):
        SOLVER.solve(np.array(p), q_near=np.array(q_near))
