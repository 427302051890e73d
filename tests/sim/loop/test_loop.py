"""The loop: tracking quality, determinism alone vs in a batch, disturbances, divergence."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from ikservo.sim.loop._tick import Setpoints
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.planned import loop_spec, run
from ikservo.sim.metrics.compute import compute, ee_track
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import load_scenario
from tests.sim.cases import KICK

REQUIRED = {  # what users' scripts read (realtime_factor is the run command's: test_cli)
    "ee_position_rms_m", "ee_position_max_m", "ee_orientation_rms_rad", "joint_rms_rad",
    "saturation_fraction", "ik_failures",
}  # fmt: skip


def _metrics(name: str, overrides: list[str] = [], nsim: int = 1) -> list[dict[str, Any]]:  # noqa: B006
    data = run(make_plan(load_scenario(name, overrides)), nsim)
    return compute(data, ee_track(data))


def test_circle_tracks_within_the_targets_and_feedforward_matters() -> None:
    (m,) = _metrics("circle")
    assert set(m) >= REQUIRED
    assert m["peak_speed_m_s"] >= 0.25
    assert m["ee_position_rms_m"] <= 0.2e-3 and m["ee_position_max_m"] <= 1e-3
    assert m["ik_failures"] == 0 and not m["diverged"]
    assert len(m["joint_rms_rad"]) == 6 and len(m["saturation_fraction"]) == 6
    off = ['servo.feedforward.bias="off"', "servo.feedforward.inverse_dynamics=false"]
    (pid,) = _metrics("circle", [*off, "servo.velocity_reference=false"])
    assert pid["ee_position_rms_m"] > 10 * m["ee_position_rms_m"]


def _strip(m: dict[str, Any]) -> dict[str, Any]:
    return {
        k: v for k, v in m.items() if k not in ("wall_seconds", "realtime_factor", "plan_seconds")
    }


def test_a_batch_gives_each_simulation_what_it_gives_alone() -> None:
    batch = _metrics("disturbance_pulse", nsim=3)
    alone = _metrics("disturbance_pulse", ["seed=2"])[0]
    assert _strip(batch[2]) == _strip(alone)
    assert batch[0]["ee_position_rms_m"] != batch[2]["ee_position_rms_m"]  # the noise differs
    again = _metrics("disturbance_pulse", ["seed=2"])[0]
    assert _strip(again) == _strip(alone)


def test_payload_step_is_rejected_by_the_integral() -> None:
    (m,) = _metrics("payload_step")
    (rec,) = m["disturbances"]
    assert rec["type"] == "payload" and rec["peak_m"] > 5e-4  # the drop is felt ...
    assert rec["settling_time_s"] < 1.0 and rec["steady_state_error_m"] < 1e-6  # ... and removed


@pytest.mark.parametrize("mode", ["dls", "velocity", "nr"])
def test_every_ik_mode_tracks_the_circle(mode: str) -> None:
    (m,) = _metrics("circle", [f'ik.mode="{mode}"', "rates.ik_dt=0.005"])
    assert m["ee_position_max_m"] < 1e-3 and m["ik_failures"] == 0


def test_velocity_mode_damps_through_the_wrist_singularity() -> None:
    (m,) = _metrics("wrist_singularity")
    assert m["ik_max_damping"] > 0 and m["ik_min_manipulability"] < 1e-3
    assert max(m["joint_max_rad"]) < 0.01 and m["ee_position_max_m"] < 1e-3
    # the closed form is exact at every tick, but θ4 and θ6 swing near θ5 = 0: the servo lags
    (exact,) = _metrics("wrist_singularity", ['ik.mode="analytic"'])
    assert max(exact["joint_max_rad"]) > 10 * max(m["joint_max_rad"])


def test_divergence_stops_with_a_reason() -> None:
    (m,) = _metrics("circle", [KICK, "duration=1.2"])
    assert m["diverged"] and "joint speed" in m["divergence_reason"]


@pytest.mark.parametrize("nsim", [1, 3])
def test_only_the_failing_simulations_stop(nsim: int) -> None:
    plan = make_plan(load_scenario("circle"))
    loop = ClosedLoop(loop_spec(plan), nsim)
    loop.reset(plan.q0)
    fast, blown = (1, 2) if nsim == 3 else (0, 0)
    loop.datas[fast].qvel[2] = 100.0  # past the 50 rad/s bound
    if nsim == 3:
        loop.datas[blown].qvel[:] = 1e12  # MuJoCo resets it and only warns
    hold = Setpoints(*(np.broadcast_to(x[0], (nsim, 6)).copy() for x in plan.setpoints))
    state = loop.step(hold)
    alive = np.ones(nsim, bool)
    alive[[fast, blown]] = False
    assert state.alive.tolist() == alive.tolist()
    assert loop.status.diverged[fast] == 1
    assert "joint speed" in loop.reason(fast)
    if nsim == 3:
        assert "MuJoCo warning mjWARN_BADQVEL" in loop.reason(blown)
        assert loop.reason(0) == ""


def test_a_gain_sweep_runs_in_one_batch() -> None:
    plan = make_plan(load_scenario("payload_step", ["duration=2.0"]))
    scale = np.array([0.5, 1.0, 2.0])[:, None]
    g = plan.gains
    data = run(plan, 3, gains=(g.kp * scale, g.ki * scale, g.kd * scale))
    alone = run(plan)
    np.testing.assert_array_equal(data.q[1], alone.q[0])  # the unscaled member is the plain run
    assert data.gains.kp[2, 0, 0] == 2 * g.kp[0]
    peaks = [m["disturbances"][0]["peak_m"] for m in compute(data)]
    assert peaks[0] > peaks[1] > peaks[2]  # stiffer gains reject the payload drop better


def test_slower_servo_and_ik_rates_nest_and_track() -> None:
    (m,) = _metrics("circle", ["rates.servo_dt=0.002", "rates.ik_dt=0.004"])
    assert m["ee_position_max_m"] < 1e-3 and not m["diverged"]
    plan = make_plan(load_scenario("circle", ["rates.servo_dt=0.002", "rates.ik_dt=0.004"]))
    assert (plan.timeline.rates.substeps, plan.timeline.rates.servo_per_ik) == (2, 2)


@pytest.mark.parametrize("rows", [1, 100])  # below and above SHARED_DRAW_ROWS
def test_generators_in_one_state_draw_the_numbers_each_would_alone(rows: int) -> None:
    """Simulations on one noise seed (common random numbers) get one draw copied; every
    generator ends in the state its own draws would leave, so the next draws match too."""
    from ikservo.sim.loop._tick import Noise
    from ikservo.sim.loop.simulations import draw_noise

    sources, seeds, n = [(1e-5, 1e-3), (2e-5, 0.0)], [4, 4, 9, 4], 3
    shared = [np.random.default_rng(s) for s in seeds]
    alone = [np.random.default_rng(s) for s in seeds]
    for _ in range(2):
        got = draw_noise(shared, sources, Noise(np.zeros((4, rows, n)), np.zeros((4, rows, n))))
        for i, rng in enumerate(alone):
            want = draw_noise([rng], sources, Noise(np.zeros((1, rows, n)), np.zeros((1, rows, n))))
            assert np.array_equal(got.q[i], want.q[0]) and np.array_equal(got.qd[i], want.qd[0])
    assert np.array_equal(got.q[0], got.q[3]) and not np.array_equal(got.q[0], got.q[2])
