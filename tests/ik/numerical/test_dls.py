"""Robust numerical IK: strict success inside the limits, restarts, budgets, validation, NaN."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk
from ikservo.ik.numerical._dls_kernel import STALLED, Arm, Budget, _attempt
from ikservo.ik.numerical.dls import DLSOptions, solve_dls
from ikservo.ik.result import pose_errors
from ikservo.models.errors import ConfigError

SEEDS = st.integers(0, 2**32 - 1)


@given(SEEDS)
def test_random_start_round_trip_is_strict_and_inside_limits(puma_chain: Chain, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q_true = rng.uniform(puma_chain.q_lower, puma_chain.q_upper)
    T = fk(puma_chain, q_true)
    result = solve_dls(puma_chain, T, rng.uniform(puma_chain.q_lower, puma_chain.q_upper))
    assert result.success, result.reason
    assert result.position_error < 1e-10 and result.rotation_error < 1e-10
    assert puma_chain.within_limits(result.q)
    # the reported errors are the true ones
    position, rotation = pose_errors(puma_chain, result.q, T)
    assert abs(position - result.position_error) < 1e-12
    assert abs(rotation - result.rotation_error) < 1e-12


@given(SEEDS)
def test_warm_start_converges_without_restarts(puma_chain: Chain, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q_true = rng.uniform(puma_chain.q_lower + 0.05, puma_chain.q_upper - 0.05)
    result = solve_dls(puma_chain, fk(puma_chain, q_true), q_true + rng.uniform(-0.05, 0.05, 6))
    assert result.success and result.restarts == 0 and result.iterations <= 30
    np.testing.assert_allclose(result.q, q_true, atol=1e-6)  # looser near the elbow singularity


def test_planar_position_is_solved_exactly(planar_chain: Chain) -> None:
    T = fk(planar_chain, [0.3, 1.1])
    result = solve_dls(planar_chain, T, [1.0, -0.5])
    assert result.success
    np.testing.assert_allclose(fk(planar_chain, result.q), T, atol=1e-10)


def test_target_outside_limits_is_not_a_success(puma_chain: Chain) -> None:
    # a pose the arm reaches only with j2 outside its range: every solution is excluded
    limited = replace(
        puma_chain, q_lower=puma_chain.q_lower.copy(), q_upper=puma_chain.q_upper.copy()
    )
    limited.q_lower[1], limited.q_upper[1] = 0.0, 0.1
    T = fk(puma_chain, np.array([0.0, 1.2, -2.0, 0.0, 0.5, 0.0]))
    result = solve_dls(limited, T, np.zeros(6), DLSOptions(max_restarts=5))
    assert not result.success and result.restarts == 5
    assert limited.within_limits(result.q)
    # the reason counts how the attempts ended; the errors are those of the q returned
    assert "6 attempts: " in result.reason and "converged outside the joint limits" in result.reason
    position, rotation = pose_errors(limited, result.q, T)
    assert position == result.position_error and rotation == result.rotation_error


def test_unreachable_fails_with_reason_and_no_nan(puma_chain: Chain) -> None:
    T = np.eye(4)
    T[:3, 3] = [3.0, 0.0, 0.5]
    result = solve_dls(puma_chain, T, np.zeros(6), DLSOptions(max_restarts=3))
    assert not result.success
    assert np.isfinite(result.q).all() and result.position_error > 1.0


def test_time_budget_stops_early(puma_chain: Chain) -> None:
    T = np.eye(4)
    T[:3, 3] = [3.0, 0.0, 0.5]
    result = solve_dls(puma_chain, T, None, DLSOptions(max_restarts=10_000, time_budget=0.005))
    assert not result.success and "time budget" in result.reason
    assert result.restarts < 10_000


def test_same_seed_same_result(puma_chain: Chain) -> None:
    T = fk(puma_chain, np.array([0.5, 0.4, -2.5, 1.0, 0.7, -1.0]))
    a = solve_dls(puma_chain, T, np.zeros(6), DLSOptions(seed=7))
    b = solve_dls(puma_chain, T, np.zeros(6), DLSOptions(seed=7))
    assert a.iterations == b.iterations and np.array_equal(a.q, b.q)


def test_history_is_recorded_on_request(puma_chain: Chain) -> None:
    q = np.array([0.5, 0.4, -2.5, 1.0, 0.7, -1.0])
    result = solve_dls(puma_chain, fk(puma_chain, q), q + 0.1, record=True)
    assert len(result.history) == result.iterations + result.restarts + 1
    assert result.history[-1].v_b_norm < 1e-9


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("position_tolerance", 0.0),
        ("step_limit", -1.0),
        ("max_iterations", 0),
        ("time_budget", 0.0),
    ],
)
def test_bad_options_are_config_errors(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=field.split("_")[0]):
        DLSOptions(**{field: value})  # type: ignore[arg-type]


@pytest.mark.parametrize("where", ["T_sd", "q0"])
def test_non_finite_input_is_refused_not_a_hang(puma_chain: Chain, where: str) -> None:
    # issue 11: NaN made the damping loop spin forever (lam > _LAMBDA_MAX is never true for NaN)
    T, q0 = fk(puma_chain, np.zeros(6)), np.full(6, 0.1)
    if where == "T_sd":
        T[2, 3] = np.nan
    else:
        q0[4] = np.nan
    with pytest.raises(ConfigError, match=where):
        solve_dls(puma_chain, T, q0)


def test_the_damping_loop_is_bounded_even_for_nan(puma_chain: Chain) -> None:
    # the kernel itself, past the edge check: a NaN target must end the attempt, not spin
    T = np.full((4, 4), np.nan)
    q = np.zeros(6)
    c = puma_chain
    arm = Arm(c.S_space, c.M, c.q_lower, c.q_upper, c.revolute)
    ending = _attempt(arm, Budget(100, 1e-10, 1e-10, 1.0, 0.1, 0), T, q, np.empty((0, 0)), 0)
    assert ending.status == STALLED and ending.iterations == 0


def test_position_only_target_ignores_the_orientation(puma_chain: Chain) -> None:
    q = np.array([0.5, 0.4, -2.5, 1.0, 0.7, -1.0])
    T = np.eye(4)
    T[:3, 3] = fk(puma_chain, q)[:3, 3]  # the identity orientation is not asked for
    result = solve_dls(puma_chain, T, q + 0.1, target="position")
    assert result.success and result.restarts == 0
    assert result.position_error < 1e-10 and np.isnan(result.rotation_error)
    assert np.linalg.norm(fk(puma_chain, result.q)[:3, 3] - T[:3, 3]) < 1e-10


def test_unreachable_pose_says_how_far_the_closest_found_is(planar_chain: Chain) -> None:
    T = np.eye(4)
    T[:3, 3] = [1.0, 0.8, 0.0]  # the position is reachable, the orientation (θ1 + θ2 = 0) is not
    result = solve_dls(planar_chain, T, np.zeros(2), DLSOptions(max_restarts=3))
    assert not result.success and "closest pose found: 0.1 m, 0.1 rad away" in result.reason
    loose = solve_dls(planar_chain, T, np.zeros(2), target="position")
    assert loose.success and loose.position_error < 1e-10


def test_bad_shapes_and_target_kinds_are_config_errors(puma_chain: Chain) -> None:
    with pytest.raises(ConfigError, match=r"q0 \(6,\)"):
        solve_dls(puma_chain, np.eye(4), np.zeros(5))
    with pytest.raises(ConfigError, match="allowed pose, position"):
        solve_dls(puma_chain, np.eye(4), target="orientation")  # type: ignore[arg-type]
