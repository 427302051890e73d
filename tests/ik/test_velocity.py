"""Inverse velocity kinematics: exact away from singularities, bounded through them, no drift."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk, point_jacobian
from ikservo.ik.velocity import VelocityIKOptions, finite_difference_rates, velocity_ik
from ikservo.models.errors import ConfigError

OPEN_LOOP = VelocityIKOptions(gain=0.0)


@given(st.integers(0, 2**32 - 1))
def test_rates_reproduce_the_twist_away_from_singularities(puma_chain: Chain, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(puma_chain.q_lower, puma_chain.q_upper)
    J = point_jacobian(puma_chain, q)
    if np.linalg.svd(J, compute_uv=False)[-1] < 0.05:
        return  # near a singularity the damped inverse is not exact, by design
    qdot_true = rng.uniform(-1, 1, 6)
    V = J @ qdot_true
    result = velocity_ik(puma_chain, q, fk(puma_chain, q), V, OPEN_LOOP)
    assert result.damping == 0.0
    np.testing.assert_allclose(result.qdot, qdot_true, atol=1e-9)
    assert result.manipulability == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)), rel=1e-9)


def test_rates_stay_bounded_through_the_wrist_singularity(puma_chain: Chain) -> None:
    # θ5 passes through 0 (axes 4 and 6 aligned) while the tool spins about an axis ⟂ axis 6.
    peak, dampings = 0.0, []
    for t5 in np.linspace(-0.3, 0.3, 121):
        q = np.array([0.2, 0.6, -2.8, 0.3, t5, 0.2])
        J = point_jacobian(puma_chain, q)
        V = np.zeros(6)
        V[:3] = np.cross(J[:3, 5], [0.0, 0.0, 1.0]) * 0.2
        result = velocity_ik(puma_chain, q, fk(puma_chain, q), V, OPEN_LOOP)
        peak = max(peak, float(np.abs(result.qdot).max()))
        dampings.append(result.damping)
    assert peak < 20.0  # an undamped inverse blows up as 1/θ5
    assert max(dampings) > 0.0 and dampings[0] == 0.0
    assert np.all(np.abs(np.diff(dampings)) < 0.01)  # damping rises smoothly


def test_closed_loop_integration_does_not_drift(puma_chain: Chain) -> None:
    # track a straight line at 0.2 m/s for 1 s by integrating θ̇ at 1 kHz
    q = np.array([0.1, 0.5, -2.6, 0.2, 0.6, 0.1])
    T0 = fk(puma_chain, q)
    v = np.array([0.0, 0.2, 0.0])
    dt = 1e-3
    worst = {0.0: 0.0, 20.0: 0.0}
    for gain in worst:
        qi = q.copy()
        for k in range(1000):
            T_d = T0.copy()
            T_d[:3, 3] += v * (k * dt)
            result = velocity_ik(
                puma_chain, qi, T_d, np.r_[0.0, 0.0, 0.0, v], VelocityIKOptions(gain=gain)
            )
            worst[gain] = max(worst[gain], result.position_error)
            qi = qi + result.qdot * dt
    assert worst[20.0] < 1e-4 and worst[20.0] < worst[0.0] / 5


def test_rate_limits_scale_all_joints_together(puma_chain: Chain) -> None:
    q = np.array([0.1, 0.5, -2.6, 0.2, 0.6, 0.1])
    V = np.r_[0.0, 0.0, 0.0, 2.0, 0.0, 0.0]
    free = velocity_ik(puma_chain, q, fk(puma_chain, q), V, OPEN_LOOP)
    limit = 0.5 * float(np.abs(free.qdot).max())
    capped = velocity_ik(
        puma_chain, q, fk(puma_chain, q), V, VelocityIKOptions(gain=0.0, rate_limit=(limit,) * 6)
    )
    assert capped.rate_limited and np.abs(capped.qdot).max() <= limit + 1e-12
    np.testing.assert_allclose(capped.qdot, free.qdot / 2, atol=1e-12)


def test_finite_difference_wraps_angles() -> None:
    rates = finite_difference_rates([3.1, 0.0], [-3.1, 0.1], 0.01, [True, False])
    np.testing.assert_allclose(rates, [(2 * np.pi - 6.2) / 0.01, 10.0], atol=1e-9)
    with pytest.raises(ConfigError):
        finite_difference_rates([0.0], [0.0], 0.0, [True])


def test_bad_options() -> None:
    with pytest.raises(ConfigError, match="gain"):
        VelocityIKOptions(gain=-1.0)
    with pytest.raises(ConfigError, match="rate_limit"):
        VelocityIKOptions(rate_limit=(0.0,))
