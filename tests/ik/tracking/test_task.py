"""The tracked task: pose, position, or the 4-DOF arm's position + approach angle, in every mode."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.closed_form.dispatch import closed_form_solver
from ikservo.ik.kinematics import fk
from ikservo.ik.tracking.online import OnlineIK, TickIK
from ikservo.ik.tracking.trajectory import Tracking, TrackOptions, default_task, track
from ikservo.models.errors import ConfigError
from ikservo.models.loader import keyframe_qpos, load
from ikservo.sim.planning.trajectory import Path, Samples, plane_axes

DT = 0.002
ARM4 = load("arm4dof").model
CHAIN4 = Chain.from_model(ARM4)
SOLVER4 = Arm4DofIK.from_chain(CHAIN4)
HOME4 = keyframe_qpos(ARM4)[CHAIN4.qpos_adr]
STANFORD = Chain.from_model(load("stanford").model)
HOME_ST = keyframe_qpos(load("stanford").model)[STANFORD.qpos_adr]
MODES = ("analytic", "velocity", "dls", "nr")


def _circle(
    chain: Chain, q0: np.ndarray, ticks: int, radius: float, rotate: float = 0.0
) -> Samples:
    """A vertical circle from the tool's pose at q0; ``rotate`` [rad] turns the tool about y."""
    T0 = fk(chain, q0)
    u, v = plane_axes([1.0, 0.0, 0.0])
    path = Path("circle", T0[:3, :3], np.array([0.0, rotate, 0.0]), ticks * DT, "quintic",
                center=T0[:3, 3] - radius * u, u=u, v=v, radius=radius)  # fmt: skip
    return path.sample(np.arange(ticks) * DT)


def _approaches(out: Tracking) -> np.ndarray:
    return np.array([SOLVER4.approach(q) for q in out.q])


def test_each_arm_has_its_default_task(puma_chain: Chain, planar_chain: Chain) -> None:
    assert default_task(puma_chain) == "pose" and default_task(STANFORD) == "pose"
    assert default_task(planar_chain) == "position"
    assert default_task(CHAIN4) == "position+approach"
    assert TrackOptions().task_of(CHAIN4) == "position+approach"
    assert TrackOptions(position_only=True).task_of(CHAIN4) == "position"  # the older switch
    assert TrackOptions(position_only=False).task_of(planar_chain) == "pose"
    assert TrackOptions(task="position").only_position(puma_chain)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (lambda: TrackOptions(task="orientation"), "allowed pose, position, position\\+approach"),
        (lambda: TrackOptions(task="pose", position_only=True), "contradicts"),
        (lambda: TrackOptions(approach=float("nan")), "finite angle"),
    ],
)
def test_bad_task_options_are_config_errors(
    options: Callable[[], TrackOptions], message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        options()


def test_a_task_the_arm_cannot_track_is_refused(puma_chain: Chain) -> None:
    with pytest.raises(ConfigError, match="4-DOF"):
        TickIK(puma_chain, "analytic", TrackOptions(task="position+approach"), DT)
    with pytest.raises(ConfigError, match="approach: only for the position\\+approach task"):
        TickIK(puma_chain, "dls", TrackOptions(approach=0.3), DT)


@pytest.mark.parametrize("mode", MODES)
def test_every_mode_holds_the_approach_angle_of_the_trajectory(mode: str) -> None:
    samples = _circle(CHAIN4, HOME4, 400, 0.03)  # the home pose's orientation: tool level
    out = track(CHAIN4, mode, samples.T, samples.twist, samples.accel, HOME4, DT)
    assert out.success.all(), out.why(int(np.argmin(out.success)))
    limit = 1e-3 if mode == "velocity" else 1e-9  # the velocity mode lags a little
    assert out.position_error.max() < limit and out.rotation_error.max() < limit
    np.testing.assert_allclose(_approaches(out), SOLVER4.approach(HOME4), atol=limit)


@pytest.mark.parametrize("mode", MODES)
def test_a_held_approach_angle_overrides_the_orientation(mode: str) -> None:
    samples = _circle(CHAIN4, HOME4, 200, 0.02)
    phi = SOLVER4.approach(HOME4) + 0.25
    start = SOLVER4.nearest(samples.T[0, :3, 3], phi, HOME4)
    assert start is not None
    options = TrackOptions(approach=phi)
    out = track(CHAIN4, mode, samples.T, samples.twist, samples.accel, start.q, DT, options)
    assert out.success.all()
    np.testing.assert_allclose(_approaches(out), phi, atol=1e-3 if mode == "velocity" else 1e-9)


def test_the_rates_are_the_derivatives_of_the_setpoints() -> None:
    """q̇ and q̈ of the 4-row task equal central differences of the closed-form setpoints.

    The tool also turns about the pitch axis (φ changes), so φ̇_d and φ̈_d are tested too.
    """
    samples = _circle(CHAIN4, HOME4, 1000, 0.03, rotate=0.4)
    out = track(CHAIN4, "analytic", samples.T, samples.twist, samples.accel, HOME4, DT)
    assert out.success.all()
    phi = _approaches(out)
    assert np.ptp(phi) > 0.3  # the approach angle follows the orientation
    qd = (out.q[2:] - out.q[:-2]) / (2 * DT)
    qdd = (out.q[2:] - 2 * out.q[1:-1] + out.q[:-2]) / DT**2
    np.testing.assert_allclose(out.qd[1:-1], qd, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(out.qdd[1:-1], qdd, rtol=1e-3, atol=2e-2)


def test_an_approach_the_arm_cannot_take_fails_and_holds() -> None:
    samples = _circle(CHAIN4, HOME4, 3, 0.02)
    for mode in MODES:
        options = TrackOptions(approach=-np.pi / 2)  # pointing straight up: not at this point
        online = OnlineIK(CHAIN4, mode, 1, DT, options)
        online.reset(HOME4)
        out = online.solve(samples.T[:1], samples.twist[:1], samples.accel[:1])
        assert not out.success[0] and out.why(0), mode
        assert np.isfinite(out.q).all() and np.isfinite(out.qd).all()
        if mode != "velocity":
            np.testing.assert_array_equal(out.q[0], HOME4)


@pytest.mark.parametrize(("chain", "q0"), [(CHAIN4, HOME4), (STANFORD, HOME_ST)])
@pytest.mark.parametrize("mode", MODES)
def test_online_ticks_give_the_planned_setpoints(chain: Chain, q0: np.ndarray, mode: str) -> None:
    samples = _circle(chain, q0, 40, 0.002)
    planned = track(chain, mode, samples.T, samples.twist, samples.accel, q0, DT)
    online = OnlineIK(chain, mode, 1, DT)
    online.reset(q0)
    for k in range(40):
        row = online.solve(samples.T[k : k + 1], samples.twist[k : k + 1], samples.accel[k : k + 1])
        for name in ("q", "qd", "qdd", "position_error", "rotation_error"):
            assert np.array_equal(getattr(row, name)[0], getattr(planned, name)[k]), (name, k)
    assert planned.success.all()


def test_the_compiled_stanford_path_equals_the_dispatch() -> None:
    """The per-tick Stanford kernel picks what the closed form's records would (bit for bit)."""
    samples = _circle(STANFORD, HOME_ST, 100, 0.05)
    compiled = TickIK(STANFORD, "analytic", TrackOptions(), DT)
    records = TickIK(STANFORD, "analytic", TrackOptions(), DT)
    records.stanford, records.closed = None, closed_form_solver(STANFORD, "pose")
    args = (samples.T, samples.twist, samples.accel, HOME_ST[None], True)
    a, b = compiled.solve(*args), records.solve(*args)
    assert compiled.stanford is not None and a.success.all()
    for name in ("q", "qd", "qdd", "position_error", "rotation_error"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_position_only_still_tracks_the_tool_point_of_the_4dof_arm() -> None:
    samples = _circle(CHAIN4, HOME4, 200, 0.02, rotate=1.0)  # an orientation it cannot follow
    for mode in MODES:
        options = TrackOptions(position_only=True)
        out = track(CHAIN4, mode, samples.T, samples.twist, samples.accel, HOME4, DT, options)
        assert out.success.all() and out.position_error.max() < 1e-3, mode
