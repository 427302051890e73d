"""The servo's behaviour: anti-windup under saturation, bumpless gain changes, integral action
against gravity, the derivative filter's noise attenuation, batching and validation."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ikservo.controllers.gains import PIDGains, joint_actuators, torque_limits
from ikservo.controllers.pid import AntiWindup, Derivative, PIDServo, ServoConfig
from ikservo.controllers.step_test import simulate_joint_step
from ikservo.ik.chain import Chain
from ikservo.models.errors import ConfigError
from ikservo.models.loader import keyframe_qpos, load

DT = 1e-3


def _unit_mass(anti_windup: AntiWindup, steps: int = 8000) -> tuple[np.ndarray, np.ndarray]:
    """A 1 kg·m² rotor (τ = J q̈) told to move 1 rad with a torque limit of 2 N·m.

    Returns:
        q over time and the integral term over time.
    """
    config = ServoConfig(dt=DT, torque_limit=[2.0], anti_windup=anti_windup, integral_limit=[0.5])
    servo = PIDServo(PIDGains([40.0], [40.0], [12.0]), config)
    q = qd = 0.0
    qs, integral = np.empty(steps), np.empty(steps)
    for k in range(steps):
        tau = servo.update([1.0], [q], [qd])[0, 0]
        qd += tau * DT
        q += qd * DT
        qs[k], integral[k] = q, servo.out.i[0, 0]
    return qs, integral


def _settle_time(q: np.ndarray) -> float:
    outside = np.flatnonzero(np.abs(q - 1.0) > 0.02)
    return float((outside[-1] + 1) * DT) if outside.size else 0.0


def test_each_anti_windup_mode_bounds_the_integral_and_recovers_faster() -> None:
    runs = {mode: _unit_mass(mode) for mode in AntiWindup}
    q_none, i_none = runs[AntiWindup.NONE]
    assert i_none.max() > 1.5  # it winds up while the torque saturates
    overshoot_none = q_none.max() - 1.0
    for mode in (AntiWindup.CLAMP, AntiWindup.CONDITIONAL, AntiWindup.BACK_CALCULATION):
        q, integral = runs[mode]
        assert integral.max() < 0.6 * i_none.max(), mode
        assert q.max() - 1.0 < 0.5 * overshoot_none, mode
        assert _settle_time(q) < 0.8 * _settle_time(q_none), mode
        assert abs(q[-1] - 1.0) < 1e-3, mode
    assert runs[AntiWindup.CLAMP][1].max() <= 0.5 + 1e-12


def test_gain_change_is_bumpless() -> None:
    config = ServoConfig(dt=DT, torque_limit=[100.0], anti_windup=AntiWindup.NONE)
    servo = PIDServo(PIDGains([50.0], [20.0], [5.0]), config)
    for _ in range(200):
        servo.update([0.3], [0.1], [0.0])
    before = servo.out.tau[0, 0]
    servo.set_gains(PIDGains([50.0], [80.0], [5.0]))  # ki ×4
    after = servo.update([0.3], [0.1], [0.0])[0, 0]
    # only this step's integral increment differs: 80·0.2·dt instead of 20·0.2·dt
    assert abs(after - before - (80.0 - 20.0) * 0.2 * DT - 20.0 * 0.2 * DT) < 1e-9


def test_integral_removes_the_steady_state_error_under_gravity() -> None:
    model = load("puma560").model
    chain = Chain.from_model(model)
    q0 = keyframe_qpos(model)
    kp = np.array([2000.0, 4000.0, 1500.0, 200.0, 150.0, 100.0])
    kd = np.array([150.0, 250.0, 100.0, 10.0, 8.0, 5.0])
    pd = PIDGains(kp, 0.0, kd)
    pid = PIDGains(kp, kp * 2.0, kd)
    no_i = simulate_joint_step(model, chain, pd, "j2", 0.05, 3.0, q0, gravity_compensation=False)
    with_i = simulate_joint_step(model, chain, pid, "j2", 0.05, 3.0, q0, gravity_compensation=False)
    assert abs(no_i.steady_state_error) > 1e-3
    assert abs(with_i.steady_state_error) < 1e-5


def test_derivative_filter_attenuates_noise_as_designed() -> None:
    # white velocity noise through D = kd·filter: the output variance ratio of
    # y ← y + α(x − y) is α / (2 − α)
    rng = np.random.default_rng(0)
    tau_f = 0.01
    config = ServoConfig(dt=DT, torque_limit=[np.inf], filter_tau=tau_f)
    servo = PIDServo(PIDGains([0.0], [0.0], [1.0]), config)
    noise = rng.normal(0.0, 1.0, 200_000)
    d = np.empty_like(noise)
    for k, v in enumerate(noise):
        d[k] = servo.update([0.0], [0.0], [v])[0, 0]
    alpha = DT / (tau_f + DT)
    ratio = d[1000:].var() / noise.var()
    assert ratio == pytest.approx(alpha / (2 - alpha), rel=0.03)


def test_derivative_on_error_kicks_on_a_setpoint_step_and_measurement_does_not() -> None:
    gains = PIDGains([0.0], [0.0], [1.0])
    kick = {}
    for mode in Derivative:
        servo = PIDServo(gains, ServoConfig(dt=DT, torque_limit=[np.inf], derivative=mode))
        servo.update([0.0], [0.0], [0.0])
        kick[mode] = servo.update([0.1], [0.0], [0.0])[0, 0]
    assert kick[Derivative.ERROR] == pytest.approx(0.1 / DT)
    assert kick[Derivative.MEASUREMENT] == 0.0


def test_velocity_reference_and_feedforward_and_slew() -> None:
    config = ServoConfig(dt=DT, torque_limit=[np.inf], slew_rate=[1.0])
    servo = PIDServo(PIDGains([10.0], [0.0], [2.0]), config)
    servo.reset([0.0])
    tau = servo.update([1.0], [0.0], [0.5], qd_ref=[1.5], tau_ff=[3.0])[0, 0]
    # slewed setpoint 1 rad/s · 1 ms; D on q̇_ref − q̇; feedforward added
    assert tau == pytest.approx(10.0 * 1e-3 + 2.0 * 1.0 + 3.0)
    terms = servo.terms()
    assert terms["p"][0, 0] == pytest.approx(0.01) and terms["ff"][0, 0] == 3.0


def test_batch_is_the_same_as_separate_servos() -> None:
    rng = np.random.default_rng(1)
    config = ServoConfig(dt=DT, torque_limit=np.full(3, 5.0), anti_windup="back_calculation")
    gains = PIDGains([30.0, 20.0, 10.0], [10.0, 5.0, 1.0], [2.0, 1.0, 0.5])
    batch = PIDServo(gains, config, batch=4)
    singles = [PIDServo(gains, config) for _ in range(4)]
    for _ in range(50):
        x = rng.normal(size=(3, 4, 3))
        tau = batch.update(*x).copy()
        for b, s in enumerate(singles):
            np.testing.assert_array_equal(tau[b], s.update(*x[:, b])[0])


def test_per_simulation_gains_in_a_batch() -> None:
    config = ServoConfig(dt=DT, torque_limit=[np.inf])
    servo = PIDServo(PIDGains([1.0], [0.0], [0.0]), config, batch=3)
    servo.set_gains((np.array([[1.0], [2.0], [3.0]]), np.zeros((3, 1)), np.zeros((3, 1))))
    np.testing.assert_allclose(servo.update([1.0], [0.0], [0.0])[:, 0], [1.0, 2.0, 3.0])


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: PIDGains([-1.0], [0.0], [0.0]), "kp"),
        (lambda: PIDGains([1.0, 2.0], 0.0, [0.0, float("nan")]), "kd"),
        (lambda: PIDGains([1.0, 2.0], [0.0, 0.0, 0.0], [0.0, 0.0]), "ki"),
        (lambda: ServoConfig(dt=0.0, torque_limit=[1.0]), "dt"),
        (lambda: ServoConfig(dt=DT, torque_limit=[1.0], anti_windup="clip"), "anti_windup"),
        (lambda: ServoConfig(dt=DT, torque_limit=[1.0], slew_rate=[1.0, 2.0]), "slew_rate"),
        (lambda: PIDServo(PIDGains([1.0, 1.0], 0.0, 0.0), ServoConfig(DT, [1.0])), "joints"),
    ],
)
def test_bad_configuration_is_a_config_error(make: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        make()  # type: ignore[operator]


def test_torque_limits_come_from_the_model() -> None:
    model = load("puma560").model
    chain = Chain.from_model(model)
    limits = torque_limits(model, joint_actuators(model, chain.joint_ids))
    np.testing.assert_allclose(limits, [97.6, 186.4, 89.4, 24.2, 20.1, 21.3])
    assert isinstance(model, mujoco.MjModel)


def test_a_reset_of_some_rows_leaves_the_others_running() -> None:
    config = ServoConfig(dt=DT, torque_limit=[np.inf])
    servo = PIDServo(PIDGains([50.0], [20.0], [5.0]), config, 3)
    for _ in range(50):
        servo.update(np.ones((3, 1)), np.zeros((3, 1)), np.zeros((3, 1)))
    before = servo.state.integral.copy()
    servo.reset(np.array([[0.25]]), rows=[1])
    assert servo.state.integral[1, 0] == 0.0 and servo.state.d_filtered[1, 0] == 0.0
    assert servo.state.setpoint[1, 0] == 0.25
    np.testing.assert_array_equal(servo.state.integral[[0, 2]], before[[0, 2]])
    with pytest.raises(ConfigError, match="needs their q_des"):
        servo.reset(rows=[0])
