"""Closed-form 4-DOF IK: position + approach, full poses, the reachable approach range."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.kinematics import fk
from ikservo.models.errors import ConfigError
from ikservo.models.loader import load
from tests.ik.closed_form.test_stanford import mujoco_site_pose

MODEL = load("arm4dof").model
DATA = mujoco.MjData(MODEL)
CHAIN = Chain.from_model(MODEL)
SOLVER = Arm4DofIK.from_chain(CHAIN)
OPEN = replace(CHAIN, q_lower=np.full(4, -np.inf), q_upper=np.full(4, np.inf))
OPEN_SOLVER = Arm4DofIK.from_chain(OPEN)


def _random_q(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(CHAIN.q_lower, CHAIN.q_upper)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))


@given(st.integers(0, 2**32 - 1))
def test_position_and_approach_round_trip_through_mujoco(seed: int) -> None:
    q = _random_q(seed)
    T = mujoco_site_pose(MODEL, DATA, CHAIN, q)
    phi = SOLVER.approach(q)
    result = SOLVER.solve(T[:3, 3], phi, q)
    assert result.success and len(result.solutions) <= 4
    for s in result.solutions:
        T_s = mujoco_site_pose(MODEL, DATA, CHAIN, s.q)
        assert np.linalg.norm(T_s[:3, 3] - T[:3, 3]) < 1e-12
        assert _angle(T_s[:3, 2], T[:3, 2]) < 1e-12  # the same approach direction
        assert s.position_error < 1e-12 and s.rotation_error < 1e-12
        assert CHAIN.within_limits(s.q) and s.branch == SOLVER.branch_label(s.q)
        assert abs(np.angle(np.exp(1j * (SOLVER.approach(s.q) - phi)))) < 1e-12
    assert len({s.branch for s in result.solutions}) == len(result.solutions)
    generating = min(result.solutions, key=lambda s: np.abs(s.q - q).max())
    np.testing.assert_allclose(generating.q, q, atol=1e-8)
    assert generating.branch == SOLVER.branch_label(q)


@given(st.integers(0, 2**32 - 1))
def test_full_pose_round_trip_through_mujoco(seed: int) -> None:
    q = _random_q(seed)
    T = mujoco_site_pose(MODEL, DATA, CHAIN, q)
    result = SOLVER.solve_pose(T, q)
    assert result.success and len(result.solutions) <= 2  # the orientation fixes the reach
    for s in result.solutions:
        T_s = mujoco_site_pose(MODEL, DATA, CHAIN, s.q)
        assert np.linalg.norm(T_s[:3, 3] - T[:3, 3]) < 1e-12
        assert s.rotation_error < 1e-12 and s.position_error < 1e-12
    assert min(np.abs(s.q - q).max() for s in result.solutions) < 1e-8


def test_four_labelled_solutions_without_limits() -> None:
    q = np.array([0.3, -0.5, 0.6, 0.4])
    result = OPEN_SOLVER.solve(fk(OPEN, q)[:3, 3], OPEN_SOLVER.approach(q), q)
    assert sorted(s.branch for s in result.solutions) == [
        "reach=front elbow=down", "reach=front elbow=up",
        "reach=over elbow=down", "reach=over elbow=up",
    ]  # fmt: skip
    assert result.reason == "inside the workspace" and not result.singular
    over = [s for s in result.solutions if "over" in s.branch]
    assert all(abs(np.angle(np.exp(1j * (s.q[0] - q[0] - np.pi)))) < 1e-12 for s in over)


def test_theta4_is_phi_minus_theta2_minus_theta3() -> None:
    q = np.array([0.1, -0.4, 0.7, 0.2])
    phi = SOLVER.approach(q)
    assert phi == pytest.approx(q[1] + q[2] + q[3])  # this model: φ0 = 0, every pitch axis +y
    result = SOLVER.solve(fk(CHAIN, q)[:3, 3], phi, q)
    for s in result.solutions:
        if "front" in s.branch:
            assert s.q[3] == pytest.approx(phi - s.q[1] - s.q[2], abs=1e-12)


def test_free_approach_reports_the_reachable_range() -> None:
    q = _random_q(3)
    p = fk(CHAIN, q)[:3, 3]
    intervals = SOLVER.approach_range(p)
    phi = SOLVER.approach(q)
    assert any(i.lower - 1e-12 <= phi <= i.upper + 1e-12 for i in intervals)
    for i in intervals:
        inside = SOLVER.solve(p, 0.5 * (i.lower + i.upper), q)
        assert i.branch in {s.branch for s in inside.solutions}
        for edge, step in ((i.lower, -1e-6), (i.upper, 1e-6)):
            if abs(edge) < np.pi - 1e-6:  # just past an edge that branch has no solution
                beyond = SOLVER.solve(p, edge + step, q)
                assert i.branch not in {s.branch for s in beyond.solutions}
    free = SOLVER.solve(p, None, q)
    assert "reachable φ:" in free.reason and free.success
    assert all(np.isnan(s.rotation_error) and s.position_error < 1e-12 for s in free.solutions)


@given(st.floats(0.45, 3.0), st.floats(-np.pi, np.pi), st.floats(-1.0, 1.0), st.floats(-3, 3))
def test_unreachable_targets_have_a_reason_and_no_nan(
    r: float, yaw: float, z: float, phi: float
) -> None:
    p = np.array([r * np.cos(yaw), r * np.sin(yaw), z])  # beyond the 0.38 m reach
    for result in (SOLVER.solve(p, phi), SOLVER.solve(p)):
        assert not result.success and result.reason.startswith("outside the workspace")
    assert SOLVER.approach_range(p) == ()


def test_orientations_the_arm_cannot_take_fail_with_a_reason() -> None:
    T = fk(CHAIN, np.array([0.3, -0.5, 0.6, 0.4]))
    roll = np.eye(4)
    roll[:3, :3] = [[1, 0, 0], [0, np.cos(0.2), -np.sin(0.2)], [0, np.sin(0.2), np.cos(0.2)]]
    tilted = SOLVER.solve_pose(T @ roll)  # a roll about the approach axis tilts the pitch axis
    assert not tilted.success and tilted.reason.startswith("orientation not reachable")
    shifted = T.copy()
    shifted[:3, 3] += 0.01 * T[:3, 1]  # 1 cm along the pitch axis: off the arm's plane
    off = SOLVER.solve_pose(shifted)
    assert not off.success and "off the arm's plane" in off.reason


def test_target_on_axis_1_keeps_theta1() -> None:
    p = np.array([SOLVER.geometry.c1[0], 0.0, 0.05])  # straight below the wrist, tool pointing down
    q_prev = np.array([0.7, 0.0, 0.0, 0.0])
    result = SOLVER.solve(p, np.pi / 2, q_prev)
    assert result.success and result.singular and "p on axis 1" in result.reason
    assert all(s.q[0] == q_prev[0] and s.position_error < 1e-12 for s in result.solutions)
    assert len({s.branch for s in result.solutions}) == len(result.solutions)


def test_stretched_elbow_is_singular() -> None:
    shoulder, elbow, wrist, _ = SOLVER.geometry.plane
    l2, l3 = elbow - shoulder, wrist - elbow
    q = np.zeros(4)  # θ3 lines link 3 up with link 2 (the offset included): the elbow stretched
    q[2] = -(np.arctan2(l2[1], l2[0]) - np.arctan2(l3[1], l3[0]))
    result = OPEN_SOLVER.solve(fk(OPEN, q)[:3, 3], OPEN_SOLVER.approach(q), q)
    assert result.singular and "elbow stretched" in result.reason
    assert all(s.position_error < 1e-12 for s in result.solutions)
    assert len({s.branch for s in result.solutions}) == len(result.solutions)


@pytest.mark.parametrize("name", ["puma560", "planar_2r", "stanford"])
def test_other_families_are_config_errors(name: str) -> None:
    with pytest.raises(ConfigError, match="4-DOF"):
        Arm4DofIK.from_chain(Chain.from_model(load(name).model))


def test_non_finite_inputs_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="p_target"):
        SOLVER.solve([0.2, np.nan, 0.1], 0.0)
    with pytest.raises(ConfigError, match="approach"):
        SOLVER.solve([0.2, 0.0, 0.1], np.inf)
    with pytest.raises(ConfigError, match="q_prev"):
        SOLVER.solve([0.2, 0.0, 0.1], 0.0, [0, 0, 0])
    with pytest.raises(ConfigError, match="T_sd"):
        SOLVER.solve_pose(np.full((4, 4), np.nan))


def test_a_tool_from_compose_extends_the_approach_axis() -> None:
    chain = Chain.from_model(load("arm4dof", tool_length=0.05).model)
    solver = Arm4DofIK.from_chain(chain)
    q = np.array([0.2, -0.6, 0.9, 0.3])
    assert solver.approach(q) == pytest.approx(SOLVER.approach(q))
    result = solver.solve(fk(chain, q)[:3, 3], solver.approach(q), q)
    assert min(np.abs(s.q - q).max() for s in result.solutions) < 1e-9


def test_nearest_picks_the_tracking_branch() -> None:
    q = _random_q(11)
    best = SOLVER.nearest(fk(CHAIN, q)[:3, 3], SOLVER.approach(q), q + 0.01)
    assert best is not None
    np.testing.assert_allclose(best.q, q, atol=1e-9)
