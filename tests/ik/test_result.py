"""The records' helpers: finite inputs, solutions wrapped into the joint limits, distances."""

from __future__ import annotations

import numpy as np
import pytest

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk
from ikservo.ik.result import (
    IKResult,
    closest,
    enforce_limits,
    pose_errors_many,
    require_finite,
    require_target_kind,
)
from ikservo.models.errors import ConfigError


def _result(q: np.ndarray, success: bool = True) -> IKResult:
    return IKResult(q, success, 3, 0, 1e-12, 1e-12, "converged" if success else "not converged")


def test_enforce_limits_wraps_a_revolute_joint_back_by_2pi(puma_chain: Chain) -> None:
    q = np.array([0.3, 0.5, -2.5, 0.2 + 2 * np.pi, 0.6, -0.4 - 2 * np.pi])  # j4, j6 shifted
    assert not puma_chain.within_limits(q)
    out = enforce_limits(puma_chain, _result(q), np.zeros(6))
    assert out.success and puma_chain.within_limits(out.q)
    np.testing.assert_allclose(fk(puma_chain, out.q), fk(puma_chain, q), atol=1e-12)


def test_enforce_limits_fails_a_joint_with_no_representative(puma_chain: Chain) -> None:
    q = np.array([0.3, 0.5, 1.5, 0.2, 0.6, -0.4])  # j3 upper limit 0.785; 1.5 − 2π is below -3.93
    out = enforce_limits(puma_chain, _result(q), np.zeros(6))
    assert not out.success
    assert out.reason.startswith("converged outside the joint limits: j3 = 1.5 rad")
    np.testing.assert_array_equal(out.q, q)
    failed = enforce_limits(puma_chain, _result(q, success=False), np.zeros(6))
    assert failed.reason == "not converged"  # a failure stays the failure it was


def test_require_finite_names_the_argument_and_the_index() -> None:
    np.testing.assert_array_equal(require_finite("q0", [1, 2]), [1.0, 2.0])
    T = np.eye(4)
    T[1, 3] = np.nan
    with pytest.raises(ConfigError, match=r"T_sd\[1, 3\] must be a finite number, got nan"):
        require_finite("T_sd", T)
    with pytest.raises(ConfigError, match="target 'orientation': allowed pose, position"):
        require_target_kind("orientation")


def test_closest_says_how_far() -> None:
    assert closest(1.7e-5, 0.0, "closest reachable pose") == (
        "closest reachable pose: 1.7e-05 m, 0 rad away"
    )
    assert closest(0.5, float("nan"), "closest reachable pose") == (
        "closest reachable position: 0.5 m away"
    )


def _numpy_pose_errors(T: np.ndarray, T_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The numpy form the compiled errors replace (the same sums, in numpy's order)."""
    position = np.linalg.norm(T[..., :3, 3] - T_d[..., :3, 3], axis=-1)
    R = np.einsum("...ji,...jk->...ik", T[..., :3, :3], T_d[..., :3, :3])
    skew = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1
    )
    cos = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return position, np.arctan2(0.5 * np.linalg.norm(skew, axis=-1), cos)


def _random_poses(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    Q, _ = np.linalg.qr(rng.normal(size=(*shape, 3, 3)))
    Q = Q * np.sign(np.linalg.det(Q))[..., None, None]  # proper rotations
    T = np.zeros((*shape, 4, 4))
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = Q, rng.normal(size=(*shape, 3)), 1.0
    return T


def test_many_pose_errors_are_the_bits_of_the_numpy_form_and_broadcast() -> None:
    rng = np.random.default_rng(7)
    T_d = _random_poses(rng, (50,))
    near = T_d.copy()
    near[:10, :3, 3] += 1e-9  # tiny errors, where the angle form matters
    T = np.stack([_random_poses(rng, (50,)), near, T_d])  # (3, 50, 4, 4)
    got, want = pose_errors_many(T, T_d), _numpy_pose_errors(T, T_d[None])
    for g, w in zip(got, want, strict=True):
        assert g.shape == (3, 50) and np.array_equal(g, w)
    position, rotation = got
    assert np.all(position[2] == 0.0) and np.all(rotation[2] == 0.0)  # Rᵀ R is symmetric
    np.testing.assert_allclose(position[1, :10], np.sqrt(3) * 1e-9, rtol=1e-6)
    same = pose_errors_many(T, T)  # T_d of T's own shape
    assert np.all(same[0] == 0.0) and np.all(same[1] == 0.0)
    one = pose_errors_many(T, T_d[0])  # one pose for all
    assert np.array_equal(one[0], _numpy_pose_errors(T, T_d[0])[0])
    per_row = T_d[None, :1].repeat(3, axis=0)  # (3, 1, 4, 4): repeats along the middle axis
    assert np.array_equal(pose_errors_many(T, per_row)[1], _numpy_pose_errors(T, per_row)[1])
    with pytest.raises(ValueError, match="broadcast"):
        pose_errors_many(T, T_d[:7])
