"""The textbook planar 2R arm has the geometry Modern Robotics' examples assume."""

from __future__ import annotations

import numpy as np

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk


def test_geometry_at_zero(planar_chain: Chain) -> None:
    np.testing.assert_allclose(planar_chain.M[:3, 3], [2, 0, 0], atol=1e-15)
    np.testing.assert_allclose(planar_chain.S_space[:, 0], [0, 0, 1, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(planar_chain.S_space[:, 1], [0, 0, 1, 0, -1, 0], atol=1e-15)


def test_textbook_fk(planar_chain: Chain) -> None:
    # x = L1 cos θ1 + L2 cos(θ1 + θ2), y = L1 sin θ1 + L2 sin(θ1 + θ2)
    q = np.array([np.pi / 6, np.pi / 2])
    p = fk(planar_chain, q)[:3, 3]
    expected = [np.cos(q[0]) + np.cos(q.sum()), np.sin(q[0]) + np.sin(q.sum()), 0.0]
    np.testing.assert_allclose(p, expected, atol=1e-14)
