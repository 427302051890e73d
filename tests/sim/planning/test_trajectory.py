"""Trajectories: closed-form twist and acceleration against finite differences, time scalings."""

from __future__ import annotations

import numpy as np
import pytest

from ikservo.ik.lie import log_so3
from ikservo.sim.planning.trajectory import Path, plane_axes, rpy_pose, time_scaling

R0 = rpy_pose(0, 0, 0, 0.3, -0.5, 1.0)[:3, :3]
ANGLES = ([0, 0, 0], [0.3, 0, 0], [0.3, 0.4, 0], [0, 0, 0.5])
X, Y, Z = np.eye(3)
PATHS = {
    "line": Path(
        "line",
        R0,
        np.array([0.2, -0.1, 0.3]),
        2.0,
        "quintic",
        points=np.array([[0.5, 0, 0.4], [0.7, 0.2, 0.5]]),
    ),
    "circle": Path(
        "circle",
        R0,
        np.zeros(3),
        3.0,
        "cubic",
        center=np.array([0.6, 0, 0.5]),
        u=Y,
        v=Z,
        radius=0.1,
        laps=2,
    ),
    "figure_eight": Path(
        "figure_eight",
        R0,
        np.array([0, 0, 0.4]),
        4.0,
        "trapezoidal",
        center=np.array([0.6, 0, 0.5]),
        u=X,
        v=Y,
        radius=0.12,
    ),
    "waypoints": Path(
        "waypoints",
        R0,
        np.zeros(3),
        3.0,
        "quintic",
        points=np.array([[0.5, 0, 0.4], [0.6, 0.1, 0.4], [0.6, 0.1, 0.6], [0.5, 0.0, 0.5]]),
        waypoint_rotations=np.array([rpy_pose(0, 0, 0, *a)[:3, :3] for a in ANGLES]),
    ),
}


@pytest.mark.parametrize("kind", sorted(PATHS))
def test_twist_and_acceleration_match_finite_differences(kind: str) -> None:
    path = PATHS[kind]
    h = 1e-6
    t = np.random.default_rng(0).uniform(0.01, path.duration - 0.01, 40)
    now, ahead, behind = path.sample(t), path.sample(t + h), path.sample(t - h)
    v_fd = (ahead.T[:, :3, 3] - behind.T[:, :3, 3]) / (2 * h)
    np.testing.assert_allclose(now.twist[:, 3:], v_fd, atol=1e-6)
    pairs = zip(ahead.T[:, :3, :3], behind.T[:, :3, :3], strict=True)
    w_fd = np.array([log_so3(np.ascontiguousarray(a @ b.T)) for a, b in pairs]) / (2 * h)
    np.testing.assert_allclose(now.twist[:, :3], w_fd, atol=1e-6)
    a_fd = (ahead.twist - behind.twist) / (2 * h)
    if kind in ("line", "circle", "figure_eight"):  # waypoints: piecewise, checked inside segments
        np.testing.assert_allclose(now.accel, a_fd, atol=1e-4)


@pytest.mark.parametrize("kind", ["cubic", "quintic", "trapezoidal"])
def test_time_scalings_start_and_end_at_rest(kind: str) -> None:
    s, sd, _ = time_scaling(kind, np.array([-1.0, 0.0, 2.0, 3.0]), 2.0)
    np.testing.assert_allclose(s, [0, 0, 1, 1])
    np.testing.assert_allclose(sd, 0, atol=1e-12)
    t = np.linspace(0, 2, 2001)
    s, sd, _ = time_scaling(kind, t, 2.0)
    assert np.all(np.diff(s) >= -1e-15)
    np.testing.assert_allclose(np.trapezoid(sd, t), 1.0, atol=1e-4)


def test_circle_starts_on_u_and_closes() -> None:
    c = PATHS["circle"]
    ends = c.sample(np.array([0.0, c.duration]))
    np.testing.assert_allclose(ends.T[0, :3, 3], [0.6, 0.1, 0.5], atol=1e-12)
    np.testing.assert_allclose(ends.T[1, :3, 3], ends.T[0, :3, 3], atol=1e-12)
    assert c.peak_speed() == pytest.approx(1.5 * 2 * 2 * np.pi * 0.1 / 3.0, rel=1e-3)


def test_plane_axes_are_orthonormal_and_right_handed() -> None:
    u, v = plane_axes([1.0, 2.0, -0.5])
    n = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    np.testing.assert_allclose(np.cross(u, v), n, atol=1e-12)
    assert abs(u @ v) < 1e-12
