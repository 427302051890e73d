"""Closed-form PUMA IK: every solution, distinct, exact; singular and unreachable targets."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ik.chain import Chain
from ik.kinematics import fk
from ik.puma import PumaIK, branch_label
from models.errors import ConfigError
from models.loader import keyframe_qpos, load

CHAIN = Chain.from_model(load("puma560").model)
SOLVER = PumaIK.from_chain(CHAIN)
# The same arm with every joint unlimited: all 8 solutions survive, so they can be counted.
OPEN = replace(CHAIN, q_lower=np.full(6, -np.inf), q_upper=np.full(6, np.inf))
OPEN_SOLVER = PumaIK.from_chain(OPEN)


def _random_q(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(CHAIN.q_lower, CHAIN.q_upper)


@given(st.integers(0, 2**32 - 1))
def test_round_trip_all_solutions_exact_and_distinct(seed: int) -> None:
    q = _random_q(seed)
    result = SOLVER.solve(fk(CHAIN, q), q)
    assert result.success
    assert len(result.solutions) + result.dropped_outside_limits <= 8
    for s in result.solutions:
        assert s.position_error < 1e-10 and s.rotation_error < 1e-10
        assert CHAIN.within_limits(s.q)
    assert min(np.abs(s.q - q).max() for s in result.solutions) < 1e-8
    for i, a in enumerate(result.solutions):
        for b in result.solutions[i + 1 :]:
            assert np.abs(a.q - b.q).max() > 1e-6


def test_eight_labelled_solutions_without_limits() -> None:
    q = np.array([0.4, 0.7, -2.6, 0.5, 0.8, -0.3])
    result = OPEN_SOLVER.solve(fk(OPEN, q), q)
    assert len(result.solutions) == 8 and result.dropped_outside_limits == 0
    assert len({s.branch for s in result.solutions}) == 8
    assert all(s.position_error < 1e-12 and s.rotation_error < 1e-12 for s in result.solutions)
    assert result.reason == "inside the workspace"


def test_joint_ranges_drop_and_count() -> None:
    q = keyframe_qpos(load("puma560").model)
    result = SOLVER.solve(fk(CHAIN, q), q)
    assert len(result.solutions) + result.dropped_outside_limits == 8
    assert result.dropped_outside_limits > 0


def test_unreachable_gives_no_solution_and_no_nan() -> None:
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.7]
    result = SOLVER.solve(T)
    assert not result.success and result.reason.startswith("outside the workspace")


def test_wrist_singularity_keeps_continuity() -> None:
    q_prev = np.array([0.2, 0.6, -2.8, 0.3, 1e-3, 0.2])
    q_sing = q_prev.copy()
    q_sing[4] = 0.0
    result = SOLVER.solve(fk(CHAIN, q_sing), q_prev)
    assert result.singular and "axes 4 and 6 aligned" in result.reason
    best = min(result.solutions, key=lambda s: np.abs(s.q - q_prev).max())
    assert best.position_error < 1e-10 and best.rotation_error < 1e-10
    assert abs(best.q[3] - q_prev[3]) < 1e-6 and abs(best.q[5] - q_prev[5]) < 1e-6


def test_stretched_elbow_is_singular() -> None:
    # j3 at the stretched angle: the wrist centre at the largest distance from the shoulder.
    qs = np.array([0.1, 0.3, 0.0, 0.2, 0.5, 0.1])
    qs[2] = -np.pi / 2 + np.arctan2(0.0203, 0.4318)  # forearm (a3, d4) in line with link 2
    result = OPEN_SOLVER.solve(fk(OPEN, qs), qs)
    assert result.singular and "stretched" in result.reason
    assert all(s.position_error < 1e-7 for s in result.solutions)


def test_nearest_picks_the_tracking_branch() -> None:
    q = _random_q(3)
    best = SOLVER.nearest(fk(CHAIN, q), q + 0.01)
    assert best is not None
    np.testing.assert_allclose(best.q, q, atol=1e-9)


def test_not_a_puma_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="six revolute"):
        PumaIK.from_chain(Chain.from_model(load("planar_2r").model))


def test_batch_matches_single_poses_and_is_exact() -> None:
    rng = np.random.default_rng(11)
    Q = rng.uniform(CHAIN.q_lower, CHAIN.q_upper, (200, 6))
    T = np.array([fk(CHAIN, q) for q in Q])
    batch = SOLVER.solve_batch(T, Q)
    for n in (0, 57, 199):
        single = SOLVER.solve(T[n], Q[n])
        assert [s.branch for s in batch.result(n).solutions] == [s.branch for s in single.solutions]
        np.testing.assert_array_equal(batch.q[n, : batch.count[n]], [s.q for s in single.solutions])
    found = np.arange(8)[None] < batch.count[:, None]
    assert batch.count.min() >= 1
    assert batch.position_error[found].max() < 1e-12
    assert batch.rotation_error[found].max() < 1e-10
    bare = SOLVER.solve_batch(T, Q, residuals=False)
    np.testing.assert_array_equal(bare.q, batch.q)
    assert np.isnan(bare.position_error[found]).all()
    # the residuals the kernel reports are the real FK residuals
    n, i = 57, 0
    T_back = fk(CHAIN, batch.q[n, i])
    assert abs(np.linalg.norm(T_back[:3, 3] - T[n, :3, 3]) - batch.position_error[n, i]) < 1e-14


def test_solve_arrays_is_solve_without_records() -> None:
    q = _random_q(5)
    T = fk(CHAIN, q)
    fast, full = SOLVER.solve_arrays(T, q), SOLVER.solve(T, q)
    np.testing.assert_array_equal(fast.q, [s.q for s in full.solutions])
    assert [branch_label(int(c)) for c in fast.rows[:, 6]] == [s.branch for s in full.solutions]
    np.testing.assert_array_equal(fast.rows[:, 7], [s.position_error for s in full.solutions])
    assert fast.reason == full.reason
    assert fast.dropped_outside_limits == full.dropped_outside_limits
