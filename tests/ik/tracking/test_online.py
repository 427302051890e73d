"""Online IK for N targets: the same setpoints as the planned path, a success flag with a reason."""

from __future__ import annotations

import numpy as np
import pytest

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics_many import fk_many
from ikservo.ik.tracking.online import OnlineIK
from ikservo.ik.tracking.trajectory import TrackOptions, track
from ikservo.models.errors import ConfigError
from ikservo.sim.planning.trajectory import Path, Samples, plane_axes

DT = 0.002


def _circle(chain: Chain, q0: np.ndarray, ticks: int, radius: float = 0.05) -> Samples:
    """A circle that starts at the tool's pose at q0, in the plane normal to x (z for planar)."""
    T0 = fk_many(chain, q0[None])[0]
    u, v = plane_axes([1.0, 0.0, 0.0] if chain.n == 6 else [0.0, 0.0, 1.0])
    path = Path("circle", T0[:3, :3], np.zeros(3), ticks * DT, "quintic",
                center=T0[:3, 3] - radius * u, u=u, v=v, radius=radius)  # fmt: skip
    return path.sample(np.arange(ticks) * DT)


@pytest.mark.parametrize("mode", ["analytic", "dls", "nr", "velocity"])
def test_online_ticks_give_the_planned_setpoints(puma_chain: Chain, mode: str) -> None:
    q0 = np.array([0.0, 0.6, -2.4, 0.0, 0.4, 0.0])
    samples = _circle(puma_chain, q0, 60, radius=0.005)
    planned = track(puma_chain, mode, samples.T, samples.twist, samples.accel, q0, DT)
    online = OnlineIK(puma_chain, mode, 1, DT)
    online.reset(q0)
    for k in range(60):
        row = online.solve(samples.T[k : k + 1], samples.twist[k : k + 1], samples.accel[k : k + 1])
        for name in ("q", "qd", "qdd", "position_error", "damping"):
            assert np.array_equal(getattr(row, name)[0], getattr(planned, name)[k]), (name, k)
        assert row.success[0] == planned.success[k]
    assert planned.success.all()


def test_n_targets_at_once_each_from_its_own_previous_setpoint(puma_chain: Chain) -> None:
    rng = np.random.default_rng(1)
    q_prev = rng.uniform(-0.5, 0.5, (4, 6)) + np.array([0, 0.6, -2.4, 0, 0.4, 0])
    targets = fk_many(puma_chain, q_prev + 1e-3)
    online = OnlineIK(puma_chain, "analytic", 4, DT)
    online.reset(q_prev)
    out = online.solve(targets)
    assert out.success.all()
    np.testing.assert_allclose(out.q, q_prev + 1e-3, atol=1e-9)  # the nearest branch each time
    np.testing.assert_array_equal(online.state, out.q)


def test_a_target_out_of_reach_fails_with_its_reason_and_holds(puma_chain: Chain) -> None:
    q_prev = np.tile([0.0, 0.6, -2.4, 0.0, 0.4, 0.0], (2, 1))
    targets = fk_many(puma_chain, q_prev)
    targets[1, :3, 3] = [3.0, 0.0, 0.5]  # 3 m away: beyond reach
    for mode in ("analytic", "dls", "velocity"):
        online = OnlineIK(puma_chain, mode, 2, DT, TrackOptions(dls=TrackOptions().dls))
        online.reset(q_prev)
        out = online.solve(targets)
        assert out.success.tolist() == [True, False], mode
        assert out.why(1) and out.why(0) == ""
        assert np.all(np.isfinite(out.q)) and np.all(np.isfinite(out.qd))
        if mode != "velocity":
            np.testing.assert_array_equal(out.q[1], q_prev[1])  # held


def test_position_only_arms_track_the_tool_point(planar_chain: Chain) -> None:
    q0 = np.array([0.3, 1.2])
    samples = _circle(planar_chain, q0, 200, radius=0.02)
    for mode in ("analytic", "velocity", "dls", "nr"):
        out = track(planar_chain, mode, samples.T, samples.twist, samples.accel, q0, DT)
        assert out.success.all(), mode  # the orientation is not a target
        assert out.position_error.max() < 1e-3  # the velocity mode lags a little


def test_non_finite_targets_are_refused(puma_chain: Chain) -> None:
    online = OnlineIK(puma_chain, "analytic", 1, DT)
    online.reset(np.zeros(6))
    T = np.eye(4)[None].copy()
    T[0, 0, 3] = np.nan
    with pytest.raises(ConfigError, match="finite"):
        online.solve(T)
    with pytest.raises(ConfigError, match="IK mode"):
        OnlineIK(puma_chain, "magic", 1, DT)
