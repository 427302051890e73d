"""Newton-Raphson reproduces Modern Robotics Example 6.1 iterate by iterate; stalls, NaN."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk, jacobian_body
from ikservo.ik.numerical.newton import newton_body, newton_position, newton_space
from ikservo.ik.result import IKResult
from ikservo.models.errors import ConfigError
from ikservo.sim.planning.trajectory import rpy_pose

# Example 6.1: the 2R arm, θ_d = (30°, 90°), initial guess θ0 = (0°, 30°), ε_ω = 1e-3, ε_v = 1e-4.
# The book's table (degrees, to two decimals; (x, y) to three).
BOOK_THETA_DEG = [(0.00, 30.00), (34.23, 79.18), (29.98, 90.22), (30.00, 90.00)]
BOOK_XY = [(1.866, 0.500), (0.429, 1.480), (0.363, 1.364), (0.366, 1.366)]


def _target(chain: Chain) -> np.ndarray:
    return fk(chain, np.deg2rad([30.0, 90.0]))


def test_example_6_1_iterates(planar_chain: Chain) -> None:
    result = newton_body(planar_chain, _target(planar_chain), np.deg2rad([0.0, 30.0]), record=True)
    assert result.success
    assert result.iterations == 3
    thetas = [np.rad2deg(it.q) for it in result.history]
    np.testing.assert_allclose(thetas, BOOK_THETA_DEG, atol=0.006)
    xy = [fk(planar_chain, it.q)[:2, 3] for it in result.history]
    np.testing.assert_allclose(xy, BOOK_XY, atol=0.0006)
    # the first error twist: ω_zb = π/2, and the norms shrink quadratically
    assert result.history[0].omega_b_norm == pytest.approx(np.pi / 2)
    assert result.history[2].omega_b_norm < 0.01 and result.history[3].omega_b_norm < 1e-3


def test_space_form_converges_to_the_same_target(planar_chain: Chain) -> None:
    # For n < 6, J_s† Ad V_b ≠ J_b† V_b: the space form takes its own path to the same answer.
    result = newton_space(planar_chain, _target(planar_chain), np.deg2rad([0.0, 30.0]))
    assert result.success
    np.testing.assert_allclose(np.rad2deg(result.q), [30.0, 90.0], atol=1e-3)


def test_6r_body_and_space_forms_agree_at_strict_tolerance(puma_chain: Chain) -> None:
    q_true = np.array([0.3, 0.5, -2.5, 0.2, 0.6, -0.4])
    for solver in (newton_body, newton_space):
        result = solver(puma_chain, fk(puma_chain, q_true), q_true + 0.05, 1e-12, 1e-12)
        assert result.success
        np.testing.assert_allclose(result.q, q_true, atol=1e-10)


def test_position_only_form(puma_chain: Chain) -> None:
    q_true = np.array([0.3, 0.5, -2.5, 0.2, 0.6, -0.4])
    p_d = fk(puma_chain, q_true)[:3, 3]
    result = newton_position(puma_chain, p_d, q_true + 0.05, eps=1e-12)
    assert result.success
    assert result.position_error < 1e-12
    assert np.isnan(result.rotation_error)


def test_not_converged_is_reported(planar_chain: Chain) -> None:
    far = np.eye(4)
    far[:3, 3] = [5.0, 0.0, 0.0]  # outside the reach
    result = newton_body(planar_chain, far, np.array([0.1, 0.1]), max_iterations=5)
    assert not result.success
    assert "not converged" in result.reason
    assert result.position_error > 2.9


@given(st.integers(0, 2**32 - 1))
def test_body_and_space_forms_round_trip_from_a_warm_start(puma_chain: Chain, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(puma_chain.q_lower, puma_chain.q_upper)
    T = fk(puma_chain, q)
    q0 = q + rng.uniform(-0.02, 0.02, 6)
    for solve in (newton_body, newton_space):
        result = solve(puma_chain, T, q0, 1e-12, 1e-12, 50)
        if np.linalg.svd(jacobian_body(puma_chain, q), compute_uv=False)[-1] < 1e-2:
            continue  # undamped Newton is not expected to behave at a singularity
        assert result.success
        assert result.position_error < 1e-10 and result.rotation_error < 1e-10


def test_rounded_example_stalls_at_the_least_squares_point_and_says_how_far(
    planar_chain: Chain,
) -> None:
    # the book's target as printed (0.366, 1.366, 120°) is 1.7e-5 from any pose the arm takes
    T = rpy_pose(0.366, 1.366, 0.0, 0.0, 0.0, np.deg2rad(120.0))
    strict = newton_body(planar_chain, T, np.deg2rad([0.0, 30.0]), 1e-10, 1e-10, 50)
    assert not strict.success and strict.iterations < 10  # stops, not 50 wasted iterations
    assert strict.reason.startswith("stalled at a least-squares point")
    assert "closest reachable pose: 1.7e-05 m, 1.7e-05 rad away" in strict.reason
    book = newton_body(planar_chain, T, np.deg2rad([0.0, 30.0]), 1e-3, 1e-4, 50, record=True)
    assert book.success and book.iterations == 3
    np.testing.assert_allclose(
        [np.rad2deg(it.q) for it in book.history], BOOK_THETA_DEG, atol=0.006
    )


def test_position_form_off_the_plane_stalls_with_the_distance(planar_chain: Chain) -> None:
    result = newton_position(planar_chain, [1.0, 0.8, 1.0], np.array([0.3, 1.0]), eps=1e-10)
    assert not result.success and "closest reachable position: 1 m away" in result.reason


@pytest.mark.parametrize("solve", [newton_body, newton_space])
@pytest.mark.parametrize("where", ["T_sd", "q0"])
def test_non_finite_input_is_a_config_error(
    planar_chain: Chain, solve: Callable[..., IKResult], where: str
) -> None:
    # issue 11: a NaN pose made the pseudoinverse raise LinAlgError
    T, q0 = _target(planar_chain), np.array([0.1, 0.2])
    if where == "T_sd":
        T = T.copy()
        T[0, 3] = np.nan
    else:
        q0[1] = np.inf
    with pytest.raises(ConfigError, match=where):
        solve(planar_chain, T, q0)


def test_non_finite_position_and_bad_tolerances_are_config_errors(planar_chain: Chain) -> None:
    with pytest.raises(ConfigError, match="p_d"):
        newton_position(planar_chain, [np.nan, 0.0, 0.0], [0.1, 0.2])
    with pytest.raises(ConfigError, match="eps_v"):
        newton_body(planar_chain, _target(planar_chain), [0.1, 0.2], 1e-3, -1.0)
    with pytest.raises(ConfigError, match="eps"):
        newton_position(planar_chain, [1.0, 0.0, 0.0], [0.1, 0.2], eps=float("nan"))


def test_an_overflowing_iterate_stops_the_loop(planar_chain: Chain) -> None:
    T = np.eye(4)
    T[:3, 3] = [1e300, 0.0, 0.0]  # finite, absurd: the iterates overflow
    result = newton_body(planar_chain, T, np.array([0.1, 0.2]), max_iterations=50)
    assert not result.success and result.reason.startswith("diverged")
