"""Forward kinematics of many configurations (:mod:`ikservo.ik.kinematics_many`)."""

from __future__ import annotations

import numpy as np

from ikservo.ik import kinematics_many
from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk, point_jacobian
from ikservo.ik.kinematics_many import fk_many


def test_the_threaded_batch_gives_each_pose_the_bits_of_the_serial_one(
    puma_chain: Chain,
) -> None:
    rng = np.random.default_rng(3)
    Q = rng.uniform(-3.0, 3.0, (kinematics_many.THREADED_FROM + 17, puma_chain.n))
    Q[5] = np.nan  # a diverged row stays NaN
    S, M = puma_chain.S_space, puma_chain.M
    serial = kinematics_many.fk_many_kernel(S, M, Q)
    assert np.array_equal(kinematics_many.fk_many_threaded_kernel(S, M, Q), serial, equal_nan=True)
    assert np.array_equal(fk_many(puma_chain, Q), serial, equal_nan=True)  # takes the threads
    assert np.isnan(serial[5, :3]).all()  # the bottom row stays (0, 0, 0, 1)
    for k in (0, 1000, len(Q) - 1):
        np.testing.assert_allclose(serial[k], fk(puma_chain, Q[k]), atol=1e-13)


def test_leading_dimensions_are_kept(puma_chain: Chain) -> None:
    Q = np.zeros((2, 3, puma_chain.n))
    T = fk_many(puma_chain, Q)
    assert T.shape == (2, 3, 4, 4)
    np.testing.assert_array_equal(T[1, 2], fk(puma_chain, np.zeros(puma_chain.n)))


def test_tool_points_and_velocities_are_fk_and_the_point_jacobian(puma_chain: Chain) -> None:
    rng = np.random.default_rng(5)
    Q, QD = rng.uniform(-2.0, 2.0, (9, puma_chain.n)), rng.normal(size=(9, puma_chain.n))
    p, v = kinematics_many.tool_points(puma_chain, Q, QD)
    assert np.array_equal(p, fk_many(puma_chain, Q)[:, :3, 3])
    for k in range(len(Q)):
        assert np.array_equal(v[k], point_jacobian(puma_chain, Q[k])[3:] @ QD[k])
