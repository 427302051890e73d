"""Gain design: pole placement, predicted loops, prediction against MuJoCo, the manual procedure."""

from __future__ import annotations

import control
import mujoco
import numpy as np
import pytest

from ikservo.controllers.design import (
    design,
    loop_model,
    loops,
    predict,
    sample_plant,
    step_response,
)
from ikservo.controllers.feedforward import Feedforward, FeedforwardConfig
from ikservo.controllers.placement import JointPlant, joint_plants, place_gains
from ikservo.controllers.step_test import manual_tuning, simulate_joint_step
from ikservo.ik.chain import Chain
from ikservo.models.errors import ConfigError
from ikservo.models.loader import keyframe_qpos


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


@pytest.mark.parametrize("damping", [0.0, 1e-6, 0.03, 2.0, 400.0])
def test_the_sampled_plant_is_python_controls_zero_order_hold(damping: float) -> None:
    plant = JointPlant("j", 0.2, damping, 1e-3)
    continuous = control.ss(
        [[0, 1], [0, -damping / 0.2]], [[0], [1 / 0.2]], np.eye(2), np.zeros((2, 1))
    )
    want = control.sample_system(continuous, plant.dt, method="zoh")
    Ad, Bd = sample_plant(plant)
    np.testing.assert_allclose(Ad, want.A, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(Bd, want.B, rtol=1e-13, atol=1e-20)


@pytest.mark.parametrize("observer_hz", [0.0, 15.0])
def test_the_step_response_is_python_controls(observer_hz: float) -> None:
    plant = JointPlant("j", 0.5, 0.3, 1e-3)
    gains = place_gains(plant, 6.0, 0.8)
    m = loop_model(plant, *gains, filter_tau=0.002, observer_hz=observer_hz)
    _, T, _ = loops(plant, *gains, filter_tau=0.002, observer_hz=observer_hz)
    t = np.arange(400) * plant.dt
    want = np.squeeze(control.step_response(T, timepts=t).outputs)
    np.testing.assert_allclose(step_response(m.A, m.B_r, m.C, t.size), want, atol=1e-12)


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


def _mujoco_parts(
    model: mujoco.MjModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(qfrc_inverse at (q, q̇, q̈), qfrc_bias at (q, q̇)), straight from MuJoCo."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, qdd
    mujoco.mj_inverse(model, data)
    inverse = data.qfrc_inverse.copy()
    mujoco.mj_forward(model, data)
    return inverse, data.qfrc_bias.copy()


@pytest.mark.parametrize("inverse_dynamics", [True, False])
@pytest.mark.parametrize("bias", ["off", "desired", "measured"])
def test_every_feedforward_mode_is_the_same_planned_and_online(
    puma: mujoco.MjModel, puma_chain: Chain, bias: str, inverse_dynamics: bool
) -> None:
    rng = np.random.default_rng(0)
    q, qd, q_d, qd_d, qdd_d = rng.uniform(-1, 1, (5, 6))
    inverse_d, bias_d = _mujoco_parts(puma, q_d, qd_d, qdd_d)
    _, bias_m = _mujoco_parts(puma, q, qd, 0 * q)
    inertial = inverse_d - bias_d
    parts = {"off": 0 * q, "desired": bias_d, "measured": bias_m}
    expected = (inertial if inverse_dynamics else 0 * q) + parts[bias]
    ff = Feedforward(puma, puma_chain.qpos_adr, puma_chain.dof_adr,
                     FeedforwardConfig(bias, inverse_dynamics))  # fmt: skip
    online = ff.compute(q, qd, q_d, qd_d, qdd_d)[0]
    np.testing.assert_allclose(online, expected, atol=1e-9)
    planned = ff.setpoint_part(q_d[None], qd_d[None], qdd_d[None])[0]
    measured = ff.bias(q[None], qd[None])[0] if bias == "measured" else 0.0
    assert np.array_equal(planned + measured, online)  # the loop adds the measured bias so
    if inverse_dynamics and bias == "off":  # gravity is left out, planned and online alike
        assert abs(online[1] - inertial[1]) < 1e-9 and abs(bias_d[1]) > 1.0


def test_an_unknown_bias_mode_is_refused() -> None:
    with pytest.raises(ConfigError, match="bias"):
        FeedforwardConfig(bias="gravity")


def test_the_observer_shrinks_the_disturbance_peak_and_leaves_the_setpoint_response() -> None:
    """The linear loop with the momentum observer on the joint's own model: a torque step at the
    plant input moves the joint less the faster the observer, the setpoint step barely changes,
    and the loop L closes on the same poles as T."""
    plant = JointPlant("j", 4.4, 9.5, 1e-3)
    gains = place_gains(plant, 5.0, 0.8)
    without = predict(plant, *gains)
    peaks = [predict(plant, *gains, observer_hz=hz).disturbance_peak for hz in (5, 20, 40)]
    assert without.disturbance_peak > peaks[0] > peaks[1] > peaks[2] > 0
    assert peaks[1] < 0.25 * without.disturbance_peak
    observed = predict(plant, *gains, observer_hz=20)
    assert observed.stable
    assert observed.overshoot == pytest.approx(without.overshoot, abs=0.5)
    assert observed.disk_margin == pytest.approx(without.disk_margin, rel=0.05)
    from ikservo.controllers.design import loops

    L, T, _ = loops(plant, *gains, observer_hz=20)
    closed = np.asarray(L.A) - np.asarray(L.B) @ np.asarray(L.C)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(closed)),
        np.sort_complex(np.linalg.eigvals(np.asarray(T.A))),
        atol=1e-9,
    )


def test_the_step_figures_are_python_controls_step_info_bit_for_bit() -> None:
    from ikservo.controllers.step_test import step_info

    rng = np.random.default_rng(7)
    t = np.arange(600, dtype=np.float64) * 1e-3
    compared = 0
    for _ in range(300):
        size = rng.choice([-1.0, 1.0]) * rng.uniform(1e-3, 0.5)
        zeta, wn = rng.uniform(0.1, 2.0), rng.uniform(5.0, 80.0)
        wd = wn * np.sqrt(abs(1 - zeta**2)) + 1e-9
        decay = np.exp(-zeta * wn * t)
        y = size * (1 - decay * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))
        y += rng.normal(0, rng.choice([0.0, 1e-3, 2e-2]) * abs(size), t.size)
        final = float(y[540:].mean())
        if not (final / size > 0.05 and np.max(y / final) > 0.9):
            continue
        want = control.step_info(y, timepts=t, final_output=final)
        got = step_info(t, y, final)
        for key in ("RiseTime", "SettlingTime", "Overshoot"):
            assert got[key] == want[key] or (np.isnan(got[key]) and np.isnan(want[key])), key
        compared += 1
    assert compared > 250
