"""Closed-form Stanford IK: all solutions, exact against MuJoCo, labelled; limits, singularities."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.stanford import StanfordIK
from ikservo.ik.kinematics import fk
from ikservo.ik.lie import rotation_angle
from ikservo.models.errors import ConfigError
from ikservo.models.loader import load, model_path

MODEL = load("stanford").model
DATA = mujoco.MjData(MODEL)
CHAIN = Chain.from_model(MODEL)
SOLVER = StanfordIK.from_chain(CHAIN)
# The same arm with every joint unlimited: the boom may pass back through the shoulder (d3 < 0).
OPEN = replace(CHAIN, q_lower=np.full(6, -np.inf), q_upper=np.full(6, np.inf))
OPEN_SOLVER = StanfordIK.from_chain(OPEN)


def mujoco_site_pose(
    model: mujoco.MjModel, data: mujoco.MjData, chain: Chain, q: np.ndarray
) -> np.ndarray:
    """T_world_ee from MuJoCo's own forward kinematics (mj_kinematics), shape (4, 4)."""
    data.qpos[chain.qpos_adr] = q
    mujoco.mj_kinematics(model, data)
    T = np.eye(4)
    T[:3, :3] = data.site_xmat[chain.site_id].reshape(3, 3)
    T[:3, 3] = data.site_xpos[chain.site_id]
    return T


def _errors(T: np.ndarray, T_d: np.ndarray) -> tuple[float, float]:
    position = float(np.linalg.norm(T[:3, 3] - T_d[:3, 3]))
    return position, rotation_angle(np.ascontiguousarray(T[:3, :3].T @ T_d[:3, :3]))


def _random_q(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(CHAIN.q_lower, CHAIN.q_upper)


@given(st.integers(0, 2**32 - 1))
def test_round_trip_through_mujoco_exact_distinct_and_inside_the_limits(seed: int) -> None:
    q = _random_q(seed)
    T = mujoco_site_pose(MODEL, DATA, CHAIN, q)
    result = SOLVER.solve(T, q)
    assert result.success and len(result.solutions) <= 4
    for s in result.solutions:
        assert _errors(mujoco_site_pose(MODEL, DATA, CHAIN, s.q), T) < (1e-12, 1e-12)
        assert s.position_error < 1e-12 and s.rotation_error < 1e-12
        assert CHAIN.within_limits(s.q)
        assert s.branch == SOLVER.branch_label(s.q)
    assert len({s.branch for s in result.solutions}) == len(result.solutions)
    generating = min(result.solutions, key=lambda s: np.abs(s.q - q).max())
    np.testing.assert_allclose(generating.q, q, atol=1e-8)
    assert generating.branch == SOLVER.branch_label(q)


def test_eight_labelled_solutions_without_limits() -> None:
    q = np.array([0.3, 1.0, 0.7, 0.4, 0.6, -0.2])
    result = OPEN_SOLVER.solve(fk(OPEN, q), q)
    assert len(result.solutions) == 8 and result.dropped_outside_limits == 0
    assert len({s.branch for s in result.solutions}) == 8
    assert sum(s.q[2] < 0 for s in result.solutions) == 4  # boom=back: through the shoulder
    assert all(s.position_error < 1e-12 and s.rotation_error < 1e-12 for s in result.solutions)
    assert result.reason == "inside the workspace" and not result.singular


def test_the_real_arm_drops_the_reversed_boom() -> None:
    q = np.array([0.3, 1.0, 0.7, 0.4, 0.6, -0.2])
    result = SOLVER.solve(fk(CHAIN, q), q)
    assert len(result.solutions) + result.dropped_outside_limits == 8
    assert result.dropped_outside_limits >= 4  # d3 < 0, and here some wrist angles too
    assert all("boom=out" in s.branch for s in result.solutions)


@given(st.floats(1.7, 5.0), st.floats(-np.pi, np.pi), st.floats(-2.0, 2.0))
def test_unreachable_targets_have_a_reason_and_no_nan(r: float, yaw: float, z: float) -> None:
    T = np.eye(4)
    T[:3, 3] = [r * np.cos(yaw), r * np.sin(yaw), z]  # beyond the boom's 1.27 m + wrist + tool
    result = SOLVER.solve(T)
    assert not result.success and result.reason
    assert "d3 =" in result.reason or result.reason.startswith("outside the workspace")
    assert np.isfinite(result.dropped_outside_limits)


def test_too_near_the_shoulder_for_the_boom_line() -> None:
    T = fk(CHAIN, np.array([0.0, 0.5, 0.4, 0.0, 0.5, 0.0]))
    g = SOLVER.geometry
    T[:3, 3] = g.p12 - T[:3, :3] @ g.c_tool  # the wrist centre on the shoulder point
    result = SOLVER.solve(T)
    assert not result.success and "nearer the shoulder" in result.reason


def test_boom_too_short_is_reported_with_the_extension_needed() -> None:
    q = np.array([0.2, 0.8, 0.1, 0.3, 0.5, 0.1])  # d3 = 0.1 m, under the 0.3048 m limit
    result = OPEN_SOLVER.solve(fk(OPEN, q), q)
    assert result.success
    limited = SOLVER.solve(fk(OPEN, q), q)
    assert not limited.success and "d3 = 0.1" in limited.reason and "0.3048" in limited.reason


@pytest.mark.parametrize(("index", "which"), [(0, "lower"), (1, "upper")])
def test_d3_at_a_limit_is_reported(index: int, which: str) -> None:
    q = np.array([0.2, 1.2, 0.0, 0.3, 0.5, 0.1])
    q[2] = (CHAIN.q_lower[2], CHAIN.q_upper[2])[index]
    result = SOLVER.solve(fk(CHAIN, q), q)
    assert f"d3 at its {which} limit" in result.reason
    assert any(np.abs(s.q - q).max() < 1e-9 for s in result.solutions)


def test_wrist_singularity_keeps_theta4_and_reports_it() -> None:
    q_prev = np.array([0.2, 1.1, 0.6, 0.3, 1e-3, 0.2])
    q_sing = q_prev.copy()
    q_sing[4] = 0.0
    result = SOLVER.solve(fk(CHAIN, q_sing), q_prev)
    assert result.singular and "axes 4 and 6 aligned" in result.reason
    best = min(result.solutions, key=lambda s: np.abs(s.q - q_prev).max())
    assert best.position_error < 1e-12 and best.rotation_error < 1e-12
    assert best.q[3] == q_prev[3]
    assert len({s.branch for s in result.solutions}) == len(result.solutions)


def _zero_offset_chain() -> Chain:
    """A Stanford arm without the shoulder offset (d2 = 0), whose wrist centre can reach axis 1."""
    xml = Path(model_path("stanford")).read_text()
    xml = xml.replace('<body name="link3" pos="0 0 0.154"', '<body name="link3" pos="0 0 0"')
    return Chain.from_model(mujoco.MjModel.from_xml_string(xml))


def test_wrist_centre_on_axis_1_keeps_theta1() -> None:
    chain = _zero_offset_chain()
    solver = StanfordIK.from_chain(chain)
    q = np.array([0.4, 0.0, 0.6, 0.3, 0.7, 0.2])  # boom straight up: the wrist centre on axis 1
    q_prev = q + 0.01
    result = solver.solve(fk(chain, q), q_prev)
    assert result.singular and "wrist centre on axis 1" in result.reason
    assert all(s.q[0] == pytest.approx(q_prev[0]) for s in result.solutions)
    assert all(s.position_error < 1e-12 and s.rotation_error < 1e-12 for s in result.solutions)


def test_nearest_picks_the_tracking_branch() -> None:
    q = _random_q(7)
    best = SOLVER.nearest(fk(CHAIN, q), q + 0.01)
    assert best is not None
    np.testing.assert_allclose(best.q, q, atol=1e-9)


@pytest.mark.parametrize("name", ["puma560", "planar_2r", "arm4dof"])
def test_other_families_are_config_errors(name: str) -> None:
    with pytest.raises(ConfigError, match="Stanford-type"):
        StanfordIK.from_chain(Chain.from_model(load(name).model))


@pytest.mark.parametrize(
    "T",
    [np.full((4, 4), np.nan), np.eye(3), np.diag([2.0, 1.0, 1.0, 1.0])],
    ids=["nan", "shape", "not-a-rotation"],
)
def test_malformed_poses_are_config_errors(T: np.ndarray) -> None:
    with pytest.raises(ConfigError, match="T_sd"):
        SOLVER.solve(T)


def test_non_finite_q_prev_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="q_prev"):
        SOLVER.solve(np.eye(4), [0, 0, np.inf, 0, 0, 0])
