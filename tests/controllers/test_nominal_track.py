"""The nominal model linearised along a plan: exact at the desired states, its derivatives
those of MuJoCo's forward pass, and its expansion's error of second order."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ikservo.controllers.nominal_track import nominal_track
from ikservo.models.errors import ConfigError
from ikservo.sim.planning.plan import Plan, make_plan
from ikservo.sim.scenario.scenario import load_scenario


@pytest.fixture(scope="module")
def plan() -> Plan:
    return make_plan(load_scenario("circle", ["duration=1.5"]))


def _forward(plan: Plan, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M and τ_pass − c of the nominal model by mj_forward."""
    m, c = plan.nominal, plan.chain
    d = mujoco.MjData(m)
    d.qpos[c.qpos_adr], d.qvel[c.dof_adr] = q, qd
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M, d.qfrc_passive - d.qfrc_bias


def _states(plan: Plan, count: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7)
    c = plan.chain
    q = rng.uniform(c.q_lower, c.q_upper, (count, c.n)) * 0.8
    return q, rng.normal(0.0, 1.0, (count, c.n))  # [rad/s]


def test_the_track_is_the_forward_pass_at_each_desired_state(plan: Plan) -> None:
    q, qd = _states(plan, 5)
    c = plan.chain
    track = nominal_track(plan.nominal, c.qpos_adr, c.dof_adr, q, qd)
    for k in range(5):
        M, drift = _forward(plan, q[k], qd[k])
        assert np.array_equal(track.inertia[k], M)
        assert np.array_equal(track.drift[k], drift)
        for j in range(c.n):  # central differences of mj_forward, a larger step
            for name, x, got in (("q", q, track.d_position), ("qd", qd, track.d_velocity)):
                up, down = x[k].copy(), x[k].copy()
                up[j] += 1e-4
                down[j] -= 1e-4
                args = [(up, qd[k]), (down, qd[k])] if name == "q" else [(q[k], up), (q[k], down)]
                want = (_forward(plan, *args[0])[1] - _forward(plan, *args[1])[1]) / 2e-4
                np.testing.assert_allclose(got[k, j], want, rtol=1e-4, atol=1e-4)


def test_its_expansion_errs_to_second_order(plan: Plan) -> None:
    q, qd = _states(plan, 3)
    c = plan.chain
    track = nominal_track(plan.nominal, c.qpos_adr, c.dof_adr, q, qd)
    direction = np.random.default_rng(3).normal(0.0, 1.0, (2, c.n))
    for k in range(3):
        errors = []
        for size in (1e-2, 5e-3):
            dq, dv = size * direction
            _, true = _forward(plan, q[k] + dq, qd[k] + dv)
            expanded = track.drift[k] + dq @ track.d_position[k] + dv @ track.d_velocity[k]
            errors.append(np.abs(true - expanded).max())
        assert 3.0 < errors[0] / errors[1] < 5.0  # halving the step quarters the error


def test_bad_states_are_refused(plan: Plan) -> None:
    c = plan.chain
    with pytest.raises(ConfigError, match="need"):
        nominal_track(plan.nominal, c.qpos_adr, c.dof_adr, np.zeros((3, 2)), np.zeros((3, 2)))
    bad = np.full((2, c.n), np.nan)
    with pytest.raises(ConfigError, match="finite"):
        nominal_track(plan.nominal, c.qpos_adr, c.dof_adr, bad, np.zeros((2, c.n)))
