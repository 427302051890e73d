"""The momentum disturbance observer in the closed loop: it learns an unmodelled torque as a
first-order filter of its bandwidth, settles on the exact torque, and off it changes nothing."""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
import pytest

from ikservo.controllers.observer import (
    MAX_GAIN_DT,
    ObserverConfig,
    observer_gain,
    velocity_crossover,
)
from ikservo.models.errors import ConfigError
from ikservo.models.loader import payload_inertia
from ikservo.sim.loop.planned import RunData, events_of, run
from ikservo.sim.metrics.observer import true_compensation
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import load_scenario
from ikservo.sim.scenario.schema import ScenarioError

PAYLOAD_AT_0 = 'disturbance=[{type="payload", time=0.0, mass_kg=2.0}]'
HOLD = ["duration=3.0", PAYLOAD_AT_0]  # payload_step holds its pose


def _hold(bandwidth: float, extra: list[str] = []) -> RunData:  # noqa: B006
    observer = ['servo.observer.type="momentum"', f"servo.observer.bandwidth={bandwidth}"]
    return run(make_plan(load_scenario("payload_step", [*HOLD, *observer, *extra])))


def _true_compensation(data: RunData, k: int) -> np.ndarray:
    """The torque the nominal model misses at tick k's true state: the plant's bias minus the
    nominal's (the payload's weight; at a hold the velocities are ~0)."""
    plan = data.plan
    plant = copy.deepcopy(plan.loaded.model)
    body = mujoco.mj_name2id(plant, mujoco.mjtObj.mjOBJ_BODY, "payload")
    plant.body_mass[body], plant.body_inertia[body] = 2.0, payload_inertia(2.0)
    mujoco.mj_setConst(plant, mujoco.MjData(plant))
    bias = []
    for model in (plant, plan.nominal):
        d = mujoco.MjData(model)
        d.qpos[plan.chain.qpos_adr] = data.q[0, k]
        d.qvel[plan.chain.dof_adr] = data.qd[0, k]
        mujoco.mj_forward(model, d)
        bias.append(d.qfrc_bias[plan.chain.dof_adr] - d.qfrc_passive[plan.chain.dof_adr])
    out: np.ndarray = bias[0] - bias[1]
    return out


@pytest.mark.parametrize("bandwidth", [2.0, 10.0])
def test_the_estimate_settles_on_the_unmodelled_torque(bandwidth: float) -> None:
    data = _hold(bandwidth)
    want = _true_compensation(data, -1)
    got = data.servo.observer[0, -1]
    assert np.abs(want[:3]).max() > 1.0  # the payload loads the shoulder and elbow
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6)
    # the metrics' true torque (inverse dynamics, q̈ from differences) is the same at a hold
    np.testing.assert_allclose(true_compensation(data)[-1], want, rtol=1e-4, atol=1e-6)


def test_it_learns_a_push_as_a_first_order_filter_of_its_bandwidth() -> None:
    """From t = 0.5 s a 30 N push: τ̂ follows −Jᵀ F (at the true state of each tick; the arm
    sags, so it moves) through ṙ = K (τ_ext − r), K = 2π·bandwidth, to within 0.2 %."""
    bandwidth, k0, k1 = 4.0, 500, 2500
    force = np.array([0.0, 0.0, -30.0])
    push = 'disturbance=[{type="wrench", time=0.5, duration=2.0, force=[0.0, 0.0, -30.0]}]'
    observer = ['servo.observer.type="momentum"', f"servo.observer.bandwidth={bandwidth}"]
    plan = make_plan(load_scenario("payload_step", ["duration=3.0", push, *observer]))
    data = run(plan)
    model, chain, dt = plan.loaded.model, plan.chain, plan.timeline.rates.servo_dt
    body, d = int(events_of(plan).body[0]), mujoco.MjData(model)
    K, ideal, r = 2 * math.pi * bandwidth, np.zeros((k1, chain.n)), np.zeros(chain.n)
    for k in range(k0, k1):
        ideal[k] = r
        d.qpos[chain.qpos_adr] = data.q[0, k]
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        jac = np.zeros((3, model.nv))
        mujoco.mj_jacBodyCom(model, d, jac, None, body)
        r = r + K * dt * (-(jac.T @ force)[chain.dof_adr] - r)
    got = data.servo.observer[0, k0:k1]
    assert np.abs(ideal[k1 - 1]).max() > 10.0  # N·m
    np.testing.assert_allclose(got, ideal[k0:], rtol=0, atol=2e-3 * np.abs(ideal).max())


def test_the_observer_halves_the_payload_error_and_a_zero_limit_turns_it_off() -> None:
    without = run(make_plan(load_scenario("payload_step", HOLD)))
    on, off = _hold(10.0), _hold(10.0, ["servo.observer.limit=0.0"])
    peak = [float(np.abs(d.q[0] - d.q_des).max()) for d in (without, on)]
    assert peak[1] < 0.5 * peak[0]
    assert np.array_equal(off.q, without.q) and np.array_equal(off.servo.tau, without.servo.tau)
    assert not np.any(off.servo.observer)


def test_the_total_torque_is_the_sum_of_its_terms() -> None:
    data = _hold(10.0)
    s = data.servo
    unsaturated = s.saturated[0] == 0
    total = s.p + s.i + s.d + s.ff + s.observer
    np.testing.assert_allclose(total[0][unsaturated], s.tau[0][unsaturated], atol=1e-9)


def test_per_simulation_bandwidths_in_one_batch() -> None:
    plan = make_plan(load_scenario("payload_step", [*HOLD, 'servo.observer.type="momentum"']))
    from ikservo.sim.loop.closed_loop import ClosedLoop
    from ikservo.sim.loop.planned import loop_spec

    loop = ClosedLoop(loop_spec(plan), 2)
    loop.reset(plan.q0, observer_bandwidth=[2.0, 10.0])
    batch = loop.run(plan.setpoints, along=plan.nominal_track).servo.observer  # as run() does
    for i, bandwidth in enumerate((2.0, 10.0)):
        alone = _hold(bandwidth).servo.observer[0]
        assert np.array_equal(batch[i], alone)
    with pytest.raises(ConfigError, match="give 2 observer bandwidths"):
        loop.reset(plan.q0, observer_bandwidth=[2.0, 3.0, 4.0])


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ('servo.observer.type="luenberger"', "servo.observer.type"),
        ("servo.observer.bandwidth=0", "servo.observer.bandwidth"),
        ("servo.observer.bandwidth=-3", "servo.observer.bandwidth"),
        ("servo.observer.limit=-1.0", "servo.observer.limit"),
        ("servo.observer.limit=[1.0, 2.0]", "servo.observer.limit"),
        ("servo.observer.colour=1", "servo.observer"),
        ("servo.observer.velocity_crossover=-1.0", "servo.observer.velocity_crossover"),
        ("servo.observer.velocity_crossover=501.0", "servo.observer.velocity_crossover"),
    ],
)
def test_bad_observer_settings_name_their_key(setting: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        make_plan(load_scenario("payload_step", ['servo.observer.type="momentum"', setting]))


def test_the_bandwidth_is_bounded_by_the_servo_period() -> None:
    dt = 1e-3
    top = MAX_GAIN_DT / (2 * math.pi * dt)
    assert observer_gain(top, dt)[0] == pytest.approx(MAX_GAIN_DT / dt)
    with pytest.raises(ConfigError, match=r"allowed > 0 and <= 79\.6 Hz"):
        observer_gain(top * 1.01, dt)
    with pytest.raises(ConfigError, match="observer type"):
        ObserverConfig("kalman")


def test_the_velocity_estimate_passes_noise_free_motion_unchanged() -> None:
    """Without noise the complementary estimate is the measured velocity (MuJoCo's semi-implicit
    Euler makes (q_k − q_{k−1})/h the velocity at k), so τ̂ is the same with any crossover."""
    circle = ['servo.observer.type="momentum"', PAYLOAD_AT_0]
    runs = [
        run(make_plan(load_scenario("circle", [*circle, f"servo.observer.velocity_crossover={x}"])))
        for x in (0.0, 16.0, 500.0)
    ]
    tau = [r.servo.observer[0] for r in runs]
    assert np.abs(tau[0]).max() > 5.0  # N·m: the payload the controller does not know
    for other in tau[1:]:
        np.testing.assert_allclose(other, tau[0], rtol=0, atol=1e-9)


NOISE = 'disturbance=[{type="sensor_noise", position_std=1e-5, velocity_std=1e-3}]'


def _noisy_rms(extra: list[str], seeds: int = 4) -> float:
    data = run(make_plan(load_scenario("circle", ["duration=3.0", NOISE, *extra])), seeds)
    from ikservo.sim.metrics.compute import compute

    return float(np.mean([m["ee_position_rms_m"] for m in compute(data)]))


def test_with_sensor_noise_the_estimate_keeps_the_observer_from_following_the_noise() -> None:
    """The shipped noise (1e-5 rad, 1e-3 rad/s) on the circle, the same four seeds each: the
    observer at 20 Hz on the measured velocity (crossover 0) costs over 15 % of the EE error;
    on the default estimate (crossover σ_q̇/(2π σ_q) ≈ 16 Hz) at most 10 % (#30's target)."""
    observer = ['servo.observer.type="momentum"', "servo.observer.bandwidth=20.0"]
    alone = _noisy_rms([])
    measured = _noisy_rms([*observer, "servo.observer.velocity_crossover=0.0"])
    estimated = _noisy_rms(observer)
    assert measured > 1.15 * alone
    assert estimated <= 1.10 * alone


def test_the_default_crossover_is_where_the_noise_densities_cross() -> None:
    dt, on = 1e-3, ObserverConfig("momentum")
    assert velocity_crossover(on, (), dt) == 0.0  # no noise: the measured velocity
    assert velocity_crossover(on, [(1e-5, 1e-3)], dt) == pytest.approx(1e-3 / (2 * math.pi * 1e-5))
    assert velocity_crossover(on, [(1e-5, 0.0)], dt) == 0.0  # a perfect velocity sensor
    assert velocity_crossover(on, [(0.0, 1e-3)], dt) == 500.0  # a perfect position: Nyquist
    two = [(3e-5, 3e-3), (4e-5, 4e-3)]  # root-sum-square: 5e-5 rad and 5e-3 rad/s
    assert velocity_crossover(on, two, dt) == pytest.approx(5e-3 / (2 * math.pi * 5e-5))
    assert velocity_crossover(ObserverConfig("momentum", velocity_crossover=7.0), two, dt) == 7.0
    with pytest.raises(ConfigError, match=r"velocity_crossover 600 Hz: allowed 0 to 500 Hz"):
        velocity_crossover(ObserverConfig("momentum", velocity_crossover=600.0), (), dt)
    with pytest.raises(ConfigError, match="velocity_crossover must be >= 0"):
        ObserverConfig("momentum", velocity_crossover=-1.0)


PUSH = 'disturbance=[{type="wrench", time=1.5, duration=0.3, force=[0.0, 0.0, -250.0]}]'


@pytest.mark.parametrize(
    ("overrides", "share"),
    [([PAYLOAD_AT_0], 1e-4), ([PUSH], 1e-3)],  # the push moves the tool 5 mm off its path
)
def test_a_planned_run_on_the_nominal_track_estimates_as_the_forward_pass(
    overrides: list[str], share: float
) -> None:
    """The plan's linearised model (what planned runs use: no forward pass per tick) against
    the nominal model run at the measured state each tick: τ̂ within ``share`` of its peak."""
    from ikservo.sim.loop.closed_loop import ClosedLoop
    from ikservo.sim.loop.planned import loop_spec

    scenario = ["duration=3.0", 'servo.observer.type="momentum"', *overrides]
    plan = make_plan(load_scenario("payload_step", scenario))
    loop = ClosedLoop(loop_spec(plan), 1)
    tau = []
    for along in (None, plan.nominal_track):
        loop.reset(plan.q0)
        tau.append(loop.run(plan.setpoints, along=along).servo.observer[0])
    assert np.array_equal(tau[1], run(plan).servo.observer[0])  # run() takes the track
    peak = np.abs(tau[0]).max()
    assert peak > 10.0  # N·m
    np.testing.assert_allclose(tau[1], tau[0], rtol=0, atol=share * peak)
    other = make_plan(load_scenario("payload_step", [*scenario, "duration=2.0"]))
    loop.reset(plan.q0)
    with pytest.raises(ConfigError, match="the nominal track has 2001 ticks"):
        loop.run(plan.setpoints, along=other.nominal_track)
