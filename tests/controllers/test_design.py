"""Gain design: pole placement, predicted loops, prediction against MuJoCo, the manual procedure."""

from __future__ import annotations

import control
import mujoco
import numpy as np
import pytest

from controllers.design import design, predict
from controllers.feedforward import Feedforward, FeedforwardConfig
from controllers.placement import JointPlant, joint_plants, place_gains
from controllers.step_test import manual_tuning, simulate_joint_step
from ik.chain import Chain
from models.errors import ConfigError
from models.loader import keyframe_qpos


def test_pole_placement_puts_the_continuous_poles_where_asked() -> None:
    plant = JointPlant("j", 2.0, 0.7, 1e-3)
    kp, ki, kd = place_gains(plant, 4.0, 0.7, pole_ratio=1.5)
    w = 2 * np.pi * 4.0
    got = np.sort_complex(np.roots([plant.inertia, plant.damping + kd, kp, ki]))
    want = np.sort_complex(np.r_[np.roots([1, 2 * 0.7 * w, w * w]), -1.5 * w])
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_prediction_is_python_controls_step_info_of_the_discrete_loop() -> None:
    plant = JointPlant("j", 1.0, 0.1, 1e-3)
    p = predict(plant, *place_gains(plant, 5.0, 0.9))
    assert p.stable and 0 < p.rise_time < p.settling_time < 1.0
    assert 0 < p.overshoot < 60 and p.phase_margin > 30 and p.disk_margin > 0.5
    # a loop that is too hot is reported unstable, with no step metrics
    hot = predict(plant, 1e7, 0.0, 0.0)
    assert not hot.stable and np.isnan(hot.overshoot)
    # the discrete model is close to the continuous one at this sampling rate
    s = control.tf("s")
    kp, ki, kd = place_gains(plant, 5.0, 0.9)
    T_c = control.feedback((kp + ki / s) / (s * s + 0.1 * s), 1 + kd * s / (kp + ki / s))
    assert control.step_info(T_c)["Overshoot"] == pytest.approx(p.overshoot, abs=2.0)


def test_too_high_a_bandwidth_is_refused() -> None:
    with pytest.raises(ConfigError, match="too high"):
        place_gains(JointPlant("j", 1.0, 0.0, 1e-2), 10.0, 0.7)


@pytest.mark.parametrize("joint", ["j2", "j6"])
def test_designed_overshoot_holds_in_mujoco(
    puma: mujoco.MjModel, puma_chain: Chain, joint: str
) -> None:
    q0 = keyframe_qpos(puma)
    gains, predictions = design(joint_plants(puma, puma_chain, q0, puma.opt.timestep), 5.0, 0.8)
    predicted = predictions[puma_chain.joint_names.index(joint)]
    simulated = simulate_joint_step(puma, puma_chain, gains, joint, 0.02, 1.0, q0)
    assert simulated.overshoot == pytest.approx(predicted.overshoot, rel=0.10)
    assert simulated.rise_time == pytest.approx(predicted.rise_time, rel=0.10, abs=2e-3)
    assert abs(simulated.steady_state_error) < 1e-6


def test_manual_procedure_records_each_stage(puma: mujoco.MjModel, puma_chain: Chain) -> None:
    q0 = keyframe_qpos(puma)
    hold, _ = design(joint_plants(puma, puma_chain, q0, puma.opt.timestep), 5.0, 0.8)
    trials = manual_tuning(puma, puma_chain, hold, "j2", 0.1, 1.5, q0)
    stages = [t.stage for t in trials]
    assert stages == sorted(stages, key=["kp", "kd", "ki"].index)
    accepted = {t.stage: t for t in trials if t.accepted}
    assert set(accepted) == {"kp", "kd", "ki"}
    # without I, gravity leaves an error; the I stage removes it
    assert abs(accepted["kd"].response.steady_state_error) > 0.01
    assert abs(accepted["ki"].response.steady_state_error) < 1e-3
    assert accepted["kp"].response.overshoot > accepted["kd"].response.overshoot


def test_feedforward_matches_mujoco(puma: mujoco.MjModel, puma_chain: Chain) -> None:
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.uniform(-1, 1, (3, 6))
    data = mujoco.MjData(puma)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, qdd
    mujoco.mj_inverse(puma, data)
    inverse = data.qfrc_inverse.copy()
    mujoco.mj_forward(puma, data)
    bias = data.qfrc_bias.copy()
    adr = (puma_chain.qpos_adr, puma_chain.dof_adr)
    ff = Feedforward(puma, *adr, FeedforwardConfig(inverse_dynamics=True))
    np.testing.assert_allclose(ff.compute(0 * q, 0 * q, q, qd, qdd)[0], inverse, atol=1e-10)
    ff = Feedforward(puma, *adr, FeedforwardConfig(bias="measured"))
    np.testing.assert_allclose(ff.compute(q, qd, 0 * q, 0 * q, 0 * q)[0], bias, atol=1e-10)
    ff = Feedforward(puma, *adr, FeedforwardConfig(bias="desired"))
    np.testing.assert_allclose(ff.compute(0 * q, 0 * q, q, qd, 0 * q)[0], bias, atol=1e-10)
    for config in (FeedforwardConfig("desired", True), FeedforwardConfig("desired", False)):
        ff = Feedforward(puma, *adr, config)
        part = ff.setpoint_part(q[None], qd[None], qdd[None])[0]
        np.testing.assert_allclose(part, ff.compute(0 * q, 0 * q, q, qd, qdd)[0], atol=1e-10)
    measured = Feedforward(puma, *adr, FeedforwardConfig("measured", True))
    np.testing.assert_allclose(
        measured.setpoint_part(q[None], qd[None], qdd[None])[0], inverse - bias, atol=1e-10
    )
    with pytest.raises(ConfigError, match="bias"):
        FeedforwardConfig(bias="gravity")
