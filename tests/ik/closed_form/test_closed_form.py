"""Closed forms by target kind: a pose the arm cannot take fails with the reason; position only
is asked for explicitly."""

from __future__ import annotations

import numpy as np
import pytest

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.dispatch import closed_form_solver
from ikservo.ik.kinematics import fk
from ikservo.models.errors import ConfigError
from ikservo.sim.planning.trajectory import rpy_pose


def test_planar_pose_with_a_reachable_orientation_is_solved(planar_chain: Chain) -> None:
    solve = closed_form_solver(planar_chain, "pose")
    assert solve is not None
    T = fk(planar_chain, np.deg2rad([30.0, 90.0]))
    result = solve(T, np.zeros(2))
    (s,) = result.solutions  # lefty reaches the point with θ1 + θ2 = 30°, not 120°
    assert s.branch == "righty" and s.position_error < 1e-12 and s.rotation_error < 1e-12


@pytest.mark.parametrize(
    ("pose", "words"),
    [
        ((1.0, 0.8, 1.0, 0.0), "1 m off the arm's plane"),  # issue 11: was solved, 1.0 m off
        ((1.0, 0.8, 0.0, 0.0), "cannot take this orientation"),
        ((3.0, 0.0, 0.0, 0.0), "beyond the reach"),
    ],
)
def test_planar_pose_out_of_reach_fails_with_the_reason(
    planar_chain: Chain, pose: tuple[float, float, float, float], words: str
) -> None:
    x, y, z, yaw = pose
    solve = closed_form_solver(planar_chain, "pose")
    assert solve is not None
    result = solve(rpy_pose(x, y, z, 0.0, 0.0, yaw), np.zeros(2))
    assert not result.success and result.reason.startswith("outside the workspace")
    assert words in result.reason


def test_planar_position_only_ignores_the_orientation(planar_chain: Chain) -> None:
    solve = closed_form_solver(planar_chain, "position")
    assert solve is not None
    result = solve(rpy_pose(1.0, 0.8, 0.0, 0.3, 0.2, 0.1), np.zeros(2))
    assert [s.branch for s in result.solutions] == ["righty", "lefty"]
    assert all(np.isnan(s.rotation_error) for s in result.solutions)
    off = solve(rpy_pose(1.0, 0.8, 0.5, 0.0, 0.0, 0.0), np.zeros(2))
    assert not off.success and "off the arm's plane" in off.reason  # a position is still a target


def test_rotation_tolerance_admits_rounded_orientations(planar_chain: Chain) -> None:
    T = rpy_pose(0.366, 1.366, 0.0, 0.0, 0.0, np.deg2rad(120.0))  # the book's rounded numbers
    strict = closed_form_solver(planar_chain, "pose")
    loose = closed_form_solver(planar_chain, "pose", 1e-4, 1e-3)
    assert strict is not None and loose is not None
    assert not strict(T, np.zeros(2)).success
    assert "3.47e-05 rad" in strict(T, np.zeros(2)).reason
    assert [s.branch for s in loose(T, np.zeros(2)).solutions] == ["righty"]


def test_folded_base_takes_the_orientation_with_theta1(planar_chain: Chain) -> None:
    solve = closed_form_solver(planar_chain, "pose")
    assert solve is not None
    (s,) = solve(rpy_pose(0.0, 0.0, 0.0, 0.0, 0.0, 0.4), np.array([2.0, 0.0])).solutions
    assert s.branch == "folded" and s.rotation_error < 1e-12 and s.position_error < 1e-12


def test_puma_position_target_keeps_the_orientation_of_q_prev(puma_chain: Chain) -> None:
    q_prev = np.array([0.3, 0.5, -2.5, 0.2, 0.6, -0.4])
    solve = closed_form_solver(puma_chain, "position")
    assert solve is not None
    T = np.eye(4)
    T[:3, 3] = fk(puma_chain, q_prev + 0.05)[:3, 3]
    result = solve(T, q_prev)
    assert result.success and "orientation kept from q_prev" in result.reason
    for s in result.solutions:
        T_s = fk(puma_chain, s.q)
        assert np.linalg.norm(T_s[:3, 3] - T[:3, 3]) < 1e-12 and np.isnan(s.rotation_error)
        np.testing.assert_allclose(T_s[:3, :3], fk(puma_chain, q_prev)[:3, :3], atol=1e-12)


def test_puma_tolerance_below_the_reach_snap_drops_the_snapped_solutions(
    puma_chain: Chain,
) -> None:
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.7]  # far out of reach: nothing either way
    strict = closed_form_solver(puma_chain, "pose", position_tolerance=1e-12)
    assert strict is not None and not strict(T, np.zeros(6)).success
    q = np.array([0.3, 0.5, -2.5, 0.2, 0.6, -0.4])
    assert strict(fk(puma_chain, q), q).success  # exact solutions pass any tolerance


def test_bad_arguments_are_config_errors(planar_chain: Chain) -> None:
    with pytest.raises(ConfigError, match="allowed pose, position"):
        closed_form_solver(planar_chain, "orientation")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="position_tolerance"):
        closed_form_solver(planar_chain, "pose", position_tolerance=float("nan"))
    solve = closed_form_solver(planar_chain, "pose")
    assert solve is not None
    with pytest.raises(ConfigError, match="T_sd"):
        solve(np.full((4, 4), np.nan), np.zeros(2))


def test_the_call_without_a_target_keeps_its_old_meaning_and_warns(planar_chain: Chain) -> None:
    with pytest.warns(DeprecationWarning, match="target="):
        solve = closed_form_solver(planar_chain)
    assert solve is not None
    result = solve(rpy_pose(1.0, 0.8, 0.0, 0.0, 0.0, 0.0), np.zeros(2))
    assert len(result.solutions) == 2 and result.solutions[0].rotation_error > 0.1
