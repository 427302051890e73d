"""SO(3)/SE(3) exp and log: round trips everywhere, including near 0 and near π."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.lie import (
    adjoint,
    exp_se3,
    exp_so3,
    hat3,
    hat6,
    inv_se3,
    log_se3,
    log_so3,
    rotation_angle,
    vee3,
)

ATOL = 1e-12
unit = st.tuples(*[st.floats(-1, 1)] * 3).map(np.array).filter(lambda v: np.linalg.norm(v) > 1e-3)
angles = st.one_of(
    st.floats(0, np.pi - 1e-9),
    st.floats(0, 1e-6),  # near the identity
    st.floats(np.pi - 1e-6, np.pi - 1e-15),  # near a half turn
)
vec3 = st.tuples(*[st.floats(-2, 2)] * 3).map(np.array)


def _axis(u: np.ndarray) -> np.ndarray:
    return np.asarray(u / np.linalg.norm(u))


def test_hat_vee() -> None:
    w, x = np.array([1.0, -2.0, 3.0]), np.array([0.5, 0.1, -0.7])
    np.testing.assert_array_equal(hat3(w) @ x, np.cross(w, x))
    np.testing.assert_array_equal(vee3(hat3(w)), w)
    V = np.arange(6.0)
    np.testing.assert_array_equal(hat6(V)[:3, 3], V[3:])


@given(unit, angles)
def test_so3_round_trip(u: np.ndarray, theta: float) -> None:
    w = _axis(u) * theta
    R = exp_so3(w)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=ATOL)
    np.testing.assert_allclose(log_so3(R), w, atol=1e-9 if theta > np.pi - 1e-6 else ATOL)
    assert abs(rotation_angle(R) - theta) < 1e-9


@given(unit, angles, vec3)
def test_se3_round_trip(u: np.ndarray, theta: float, v: np.ndarray) -> None:
    V = np.concatenate([_axis(u) * theta, v])
    T = exp_se3(V)
    np.testing.assert_allclose(exp_se3(log_se3(T)), T, atol=1e-9)
    if theta < np.pi - 1e-6:
        np.testing.assert_allclose(log_se3(T), V, atol=1e-9)


def test_log_at_exactly_pi_and_identity() -> None:
    for axis in np.eye(3):
        R = exp_so3(axis * np.pi)
        w = log_so3(R)
        assert abs(np.linalg.norm(w) - np.pi) < 1e-12
        np.testing.assert_allclose(exp_so3(w), R, atol=1e-12)
    np.testing.assert_array_equal(log_se3(np.eye(4)), np.zeros(6))


def test_exp_matches_series_of_matrix_exponential() -> None:
    V = np.array([0.3, -0.2, 0.5, 0.1, 0.4, -0.3])
    A, term, total = hat6(V), np.eye(4), np.eye(4)
    for k in range(1, 30):
        term = term @ A / k
        total = total + term
    np.testing.assert_allclose(exp_se3(V), total, atol=1e-14)


@given(unit, angles, vec3)
def test_adjoint_is_a_homomorphism(u: np.ndarray, theta: float, v: np.ndarray) -> None:
    T = exp_se3(np.concatenate([_axis(u) * theta, v]))
    T2 = exp_se3(np.array([0.1, 0.2, -0.3, 1.0, 0.0, 0.5]))
    np.testing.assert_allclose(adjoint(T @ T2), adjoint(T) @ adjoint(T2), atol=1e-12)
    np.testing.assert_allclose(adjoint(inv_se3(T)), np.linalg.inv(adjoint(T)), atol=1e-10)
    np.testing.assert_allclose(inv_se3(T) @ T, np.eye(4), atol=1e-12)
