"""End-effector trajectories in SE(3) with closed-form pose, twist and acceleration at time t.

A trajectory is a geometric path p(s), R(s) for s ∈ [0, 1] and a time scaling s(t) (cubic,
quintic or trapezoidal, Modern Robotics ch. 9). Everything is evaluated in closed form, vectorized
over an array of times, so inverse velocity kinematics needs no numerical differentiation:

    ṗ = p'(s) ṡ,  p̈ = p''(s) ṡ² + p'(s) s̈;  ω = w ṡ,  ω̇ = w s̈,

where the orientation moves on SO(3) as R(s) = exp([w] s) R_0 (w fixed, world frame), or stays
constant. Twists are the tool point's world-frame velocity (ω, ṗ), as in :mod:`ikservo.ik.velocity`.
Paths: straight line, circle, figure-eight (Gerono's lemniscate), and waypoints (piecewise
segments, each with its own time scaling, orientation interpolated between waypoints).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ikservo.ik.lie import exp_so3, log_so3
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
TIMINGS = ("cubic", "quintic", "trapezoidal")


def time_scaling(kind: str, t: Array, duration: float, accel_fraction: float = 0.25) -> Array:
    """Return (s, ṡ, s̈), shape (3, k), for times t (k,) [s] over ``duration`` [s].

    Args:
        kind: ``"cubic"``, ``"quintic"`` or ``"trapezoidal"``.
        t: sample times [s]; before 0 the scaling is 0, after ``duration`` it is 1.
        duration: T > 0 [s].
        accel_fraction: for ``"trapezoidal"``, the fraction of T spent accelerating (and as
            much decelerating), in (0, 0.5].
    """
    tau = np.clip(np.asarray(t, dtype=np.float64) / duration, 0.0, 1.0)
    inside = (np.asarray(t) > 0) & (np.asarray(t) < duration)
    if kind == "cubic":
        s, sd, sdd = 3 * tau**2 - 2 * tau**3, 6 * tau - 6 * tau**2, 6 - 12 * tau
    elif kind == "quintic":
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        sd = 30 * tau**2 - 60 * tau**3 + 30 * tau**4
        sdd = 60 * tau - 180 * tau**2 + 120 * tau**3
    elif kind == "trapezoidal":
        a = accel_fraction
        v = 1.0 / (1.0 - a)  # peak speed in units of 1/T
        acc = v / a
        s = np.where(
            tau < a,
            0.5 * acc * tau**2,
            np.where(tau <= 1 - a, v * (tau - a / 2), 1 - 0.5 * acc * (1 - tau) ** 2),
        )
        sd = np.where(tau < a, acc * tau, np.where(tau <= 1 - a, v, acc * (1 - tau)))
        sdd = np.where(tau < a, acc, np.where(tau <= 1 - a, 0.0, -acc))
    else:
        raise ConfigError(f"timing {kind!r}: allowed {', '.join(TIMINGS)}")
    sd, sdd = np.where(inside, sd, 0.0), np.where(inside, sdd, 0.0)
    return np.stack([s, sd / duration, sdd / duration**2])


@dataclass(frozen=True)
class Samples:
    """A trajectory sampled at k times.

    Attributes:
        t: times [s], shape (k,).
        T: poses T_world_ee, shape (k, 4, 4).
        twist: (ω, ṗ) in the world frame, shape (k, 6) [rad/s, m/s].
        accel: (ω̇, p̈), shape (k, 6) [rad/s², m/s²].
    """

    t: Array
    T: Array
    twist: Array
    accel: Array


@dataclass(frozen=True)
class Path:
    """A geometric path with its time scaling; see the module docstring.

    Attributes:
        kind: ``"line"``, ``"circle"``, ``"figure_eight"`` or ``"waypoints"``.
        R0: orientation at s = 0, shape (3, 3).
        w: total rotation over the path (axis·angle, world frame), shape (3,) [rad] (zero: constant
            orientation).
        duration: duration of the whole path [s].
        timing: the time scaling's kind.
        points: line ends (2, 3), or waypoints (m, 3) [m]; unused for closed curves.
        center: circle or figure-eight centre [m], shape (3,).
        u: first in-plane unit axis, shape (3,).
        v: second in-plane unit axis, shape (3,).
        radius: circle radius or figure-eight half-width [m].
        laps: number of times a closed curve is traversed.
        waypoint_rotations: waypoint orientations, shape (m, 3, 3).
    """

    kind: str
    R0: Array
    w: Array
    duration: float
    timing: str = "quintic"
    points: Array = field(default_factory=lambda: np.zeros((0, 3)))
    center: Array = field(default_factory=lambda: np.zeros(3))
    u: Array = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    v: Array = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    radius: float = 0.0
    laps: float = 1.0
    waypoint_rotations: Array = field(default_factory=lambda: np.zeros((0, 3, 3)))

    def _curve(self, s: Array) -> tuple[Array, Array, Array]:
        """Return p(s), p'(s), p''(s), each (k, 3), for the single-segment paths."""
        if self.kind == "line":
            p0, p1 = self.points
            d = np.broadcast_to(p1 - p0, (s.size, 3))
            return p0 + s[:, None] * (p1 - p0), d, np.zeros_like(d)
        phi = 2 * np.pi * self.laps * s
        k = 2 * np.pi * self.laps
        c, si, r = np.cos(phi)[:, None], np.sin(phi)[:, None], self.radius
        if self.kind == "circle":  # starts at center + r·u, counter-clockwise about u × v
            p = self.center + r * (c * self.u + si * self.v)
            dp = r * k * (-si * self.u + c * self.v)
            ddp = -r * k * k * (c * self.u + si * self.v)
        else:  # figure-eight: x = r sin φ, y = r sin φ cos φ = (r/2) sin 2φ, starting at the centre
            c2, s2 = np.cos(2 * phi)[:, None], np.sin(2 * phi)[:, None]
            p = self.center + r * (si * self.u + 0.5 * s2 * self.v)
            dp = r * k * (c * self.u + c2 * self.v)
            ddp = -r * k * k * (si * self.u + 2 * s2 * self.v)
        return p, dp, ddp

    def sample(self, t: npt.ArrayLike) -> Samples:
        """Evaluate the pose, twist and acceleration at times t (k,) [s]."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if self.kind == "waypoints":
            return self._sample_waypoints(t)
        s, sd, sdd = time_scaling(self.timing, t, self.duration)
        p, dp, ddp = self._curve(s)
        T = np.tile(np.eye(4), (t.size, 1, 1))
        T[:, :3, 3] = p
        T[:, :3, :3] = [exp_so3(self.w * si) @ self.R0 for si in s] if self.w.any() else self.R0
        twist = np.hstack([np.outer(sd, self.w), dp * sd[:, None]])
        accel = np.hstack([np.outer(sdd, self.w), ddp * (sd**2)[:, None] + dp * sdd[:, None]])
        return Samples(t, T, twist, accel)

    def _sample_waypoints(self, t: Array) -> Samples:
        m = len(self.points) - 1
        seg_T = self.duration / m
        index = np.clip((t // seg_T).astype(int), 0, m - 1)
        out = [np.empty((t.size, 4, 4)), np.empty((t.size, 6)), np.empty((t.size, 6))]
        for i in range(m):
            sel = index == i
            if not sel.any():
                continue
            R_a, R_b = self.waypoint_rotations[i], self.waypoint_rotations[i + 1]
            seg = Path(
                "line",
                R_a,
                log_so3(np.ascontiguousarray(R_b @ R_a.T)),
                seg_T,
                self.timing,
                self.points[i : i + 2],
            )
            part = seg.sample(t[sel] - i * seg_T)
            out[0][sel], out[1][sel], out[2][sel] = part.T, part.twist, part.accel
        return Samples(t, out[0], out[1], out[2])

    def peak_speed(self) -> float:
        """Largest linear speed along the path [m/s] (sampled finely)."""
        t = np.linspace(0.0, self.duration, 4001)
        return float(np.linalg.norm(self.sample(t).twist[:, 3:], axis=1).max())


def plane_axes(normal: npt.ArrayLike) -> tuple[Array, Array]:
    """Return two unit axes (u, v) spanning the plane normal to ``normal``, u × v = n̂."""
    n = np.asarray(normal, dtype=np.float64)
    norm = float(np.linalg.norm(n))
    if not math.isfinite(norm) or norm < 1e-12:
        raise ConfigError(f"normal must be a non-zero vector, got {n.tolist()}")
    n = n / norm
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def rpy_pose(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> Array:
    """Return T (4, 4) with R = Rz(yaw)·Ry(pitch)·Rx(roll) [rad] and p = (x, y, z) [m]."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = x, y, z
    return T
