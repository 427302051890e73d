"""Closed-form PUMA IK: every solution, distinct, exact, labelled by geometry; singular,
near-singular, unreachable and non-finite targets."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form import _puma_kernel
from ikservo.ik.closed_form.puma import PumaIK, branch_label
from ikservo.ik.kinematics import fk
from ikservo.ik.kinematics_many import fk_many
from ikservo.ik.lie import rotation_angle
from ikservo.ik.subproblems import sp3
from ikservo.models.errors import ConfigError
from ikservo.models.loader import keyframe_qpos, load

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


STRETCH = -np.pi / 2 + np.arctan2(
    0.0203, 0.4318
)  # θ3 with the forearm (a3, d4) in line with link 2


def test_stretched_elbow_is_singular() -> None:
    # j3 at the stretched angle: the wrist centre at the largest distance from the shoulder.
    qs = np.array([0.1, 0.3, 0.0, 0.2, 0.5, 0.1])
    qs[2] = STRETCH
    result = OPEN_SOLVER.solve(fk(OPEN, qs), qs)
    assert result.singular and "stretched" in result.reason
    assert len(result.solutions) == 4  # the elbow branches coincide
    assert all(s.position_error < 1e-14 for s in result.solutions)


def _assert_all_eight_exact(q: np.ndarray, atol_q: float) -> None:
    result = OPEN_SOLVER.solve(fk(OPEN, q), q)
    assert len(result.solutions) == 8, result.reason
    assert max(s.position_error for s in result.solutions) <= 1e-12
    assert max(s.rotation_error for s in result.solutions) <= 1e-12
    assert min(np.abs(s.q - q).max() for s in result.solutions) < atol_q


def test_near_the_stretch_every_branch_comes_back_exact() -> None:
    # issue 11: θ3 2.8e-5 rad from the stretch was snapped onto it (4 solutions, 5.6e-10 m)
    q = np.array([-0.18089, 0.08194, -1.52379, 0.47471, -0.15127, 1.33553])
    _assert_all_eight_exact(q, 1e-9)


@given(
    st.integers(0, 2**32 - 1),
    st.floats(-5.0, -0.0),  # log10 of the distance to the stretch [rad]
    st.booleans(),
)
def test_near_the_stretch_property(seed: int, log_delta: float, below: bool) -> None:
    q = _random_q(seed)
    delta = 10.0**log_delta * 1e-1  # 1e-6 .. 1e-1 rad
    q[2] = STRETCH - delta if below else STRETCH + delta
    # θ3 is determined to about 1e-15 / δ next to the stretch: the target's own rounding
    _assert_all_eight_exact(q, max(1e-9, 1e-14 / delta))


def test_sp3_is_tangent_only_to_rounding() -> None:
    # circles crossing at ±1e-5 rad: two solutions, not a snapped tangent
    w, u, v = (0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)
    delta = float(np.linalg.norm(np.array([np.cos(np.pi - 1e-5), np.sin(np.pi - 1e-5), 0]) - v))
    n, a, b = sp3(w, u, v, delta, 1e-9)
    assert n == 2 and abs(abs(a - b) - 2e-5) < 1e-12
    assert sp3(w, u, v, 2.0, 1e-9)[0] == 1  # exactly tangent
    assert sp3(w, u, v, 2.0 + 5e-10, 1e-9)[0] == 1  # beyond by less than tol: nearest point
    assert sp3(w, u, v, 2.0 + 1e-8, 1e-9)[0] == 0


LABEL_EXAMPLE = np.array([-0.78297, 3.52723, 0.76147, 0.61403, -1.33228, 0.70749])


def _assert_labels_distinct_and_own(q: np.ndarray) -> None:
    result = OPEN_SOLVER.solve(fk(OPEN, q), q)
    labels = [s.branch for s in result.solutions]
    assert len(set(labels)) == len(labels), labels
    for s in result.solutions:  # each label is the label of its own q
        assert OPEN_SOLVER.label(s.q) == s.branch
    own = min(result.solutions, key=lambda s: np.abs(s.q - q).max())
    assert np.abs(own.q - q).max() < 1e-8 and own.branch == OPEN_SOLVER.label(q)


def test_labels_with_the_shoulder_offset_example() -> None:
    # issue 11: "shoulder=right elbow=down wrist=flip" twice, no "elbow=up"
    _assert_labels_distinct_and_own(LABEL_EXAMPLE)
    assert len(OPEN_SOLVER.solve(fk(OPEN, LABEL_EXAMPLE), LABEL_EXAMPLE).solutions) == 8


@given(st.integers(0, 2**32 - 1))
def test_labels_are_distinct_and_each_is_label_of_q(seed: int) -> None:
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, 6)
    _assert_labels_distinct_and_own(q)


def test_label_definitions_on_known_configurations() -> None:
    # wrist: flip ⇔ θ5 < 0 on the PUMA 560; shoulder and elbow from the geometry
    q = np.array([0.0, 0.5, -2.0, 0.0, 0.6, 0.0])
    assert SOLVER.label(q).endswith("wrist=noflip")
    assert SOLVER.label(q * np.array([1, 1, 1, 1, -1, 1])).endswith("wrist=flip")
    # a rotation of the whole arm about axis 1 changes no label
    assert OPEN_SOLVER.label(q + np.array([2.5, 0, 0, 0, 0, 0])) == OPEN_SOLVER.label(q)
    with pytest.raises(ConfigError, match="6 finite"):
        SOLVER.label([0.0, np.nan, 0, 0, 0, 0])


@pytest.mark.parametrize("where", ["T_sd", "q_prev"])
def test_non_finite_input_is_a_config_error_everywhere(where: str) -> None:
    q = _random_q(1)
    T = fk(CHAIN, q)
    if where == "T_sd":
        T[1, 3] = np.nan
    else:
        q = q.copy()
        q[3] = np.inf
    calls: list[Callable[[], object]] = [
        lambda: SOLVER.solve(T, q),
        lambda: SOLVER.solve_arrays(T, q),
        lambda: SOLVER.nearest(T, q),
        lambda: SOLVER.solve_batch(np.stack([fk(CHAIN, _random_q(2)), T]), np.stack([q, q])),
    ]
    for call in calls:
        with pytest.raises(ConfigError, match=where):
            call()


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
    assert isinstance(fast.status, int) and isinstance(fast.flags, int)
    with pytest.raises(AttributeError):  # a record, read-only
        fast.status = 1  # type: ignore[misc]


@given(st.integers(0, 2**32 - 1))
def test_the_residual_is_the_fk_error_against_any_target(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q, q_target = rng.uniform(-np.pi, np.pi, (2, 6))
    T, T_d = fk(CHAIN, q), fk(CHAIN, q_target)
    position, rotation = _puma_kernel.pose_residual(SOLVER.geometry, q, T_d)
    assert abs(position - np.linalg.norm(T[:3, 3] - T_d[:3, 3])) < 1e-14
    assert abs(rotation - rotation_angle(T[:3, :3].T @ T_d[:3, :3])) < 1e-12


def test_nearest_reports_its_own_residual() -> None:
    q = _random_q(8)
    T = fk(CHAIN, q)
    best = SOLVER.nearest(T, q + 0.01)
    assert best is not None
    own = next(s for s in SOLVER.solve(T, q + 0.01).solutions if np.array_equal(s.q, best.q))
    assert own.branch == best.branch
    # the same FK residual, to rounding: nearest evaluates it at the wrapped angles
    assert abs(best.position_error - own.position_error) < 1e-14
    assert abs(best.rotation_error - own.rotation_error) < 1e-14


def _batch_in_child(T: np.ndarray, Q: np.ndarray, queue: multiprocessing.Queue[object]) -> None:
    queue.put(SOLVER.solve_batch(T, Q).q.tolist())


def test_a_process_forked_after_a_threaded_batch_solves_batches_too() -> None:
    """GNU OpenMP ends a child forked after its threads ran: the child solves on one thread."""
    rng = np.random.default_rng(11)
    Q = rng.uniform(-1.0, 1.0, (80, 6))  # past the threaded batch's threshold
    T = fk_many(SOLVER.chain, Q)
    parent = SOLVER.solve_batch(T, Q).q
    context = multiprocessing.get_context("fork")
    queue: multiprocessing.Queue[object] = context.Queue()
    child = context.Process(target=_batch_in_child, args=(T, Q, queue))
    child.start()
    child.join(timeout=60)
    if child.is_alive():
        child.kill()
    assert child.exitcode == 0
    assert np.array_equal(np.array(queue.get(timeout=5)), parent)
