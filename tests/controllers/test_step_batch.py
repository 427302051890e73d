"""Step tests simulated together equal each simulated alone, bit for bit."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from ikservo.controllers.design import design
from ikservo.controllers.gains import PIDGains, joint_actuators
from ikservo.controllers.placement import joint_plants
from ikservo.controllers.step_test import (
    StepResponse,
    manual_tuning,
    manual_tuning_joints,
    servo_for,
    simulate_joint_step,
    simulate_joint_steps,
)
from ikservo.ik.chain import Chain
from ikservo.models.loader import keyframe_qpos


def test_steps_in_one_batch_equal_each_alone(puma: mujoco.MjModel, puma_chain: Chain) -> None:
    q0 = keyframe_qpos(puma)
    placed, _ = design(joint_plants(puma, puma_chain, q0, puma.opt.timestep), 5.0, 0.8)
    stiff = PIDGains(placed.kp * 3, placed.ki, placed.kd * 2)
    cases = [(placed, "j2", 0.05), (stiff, "j5", 0.02), (placed, "j2", -0.03)]
    together = simulate_joint_steps(
        puma, puma_chain, [g for g, _, _ in cases], [j for _, j, _ in cases],
        [s for _, _, s in cases], 0.4, q0,
    )  # fmt: skip
    for (g, joint, size), r in zip(cases, together, strict=True):
        alone = simulate_joint_step(puma, puma_chain, g, joint, size, 0.4, q0)
        assert np.array_equal(r.y, alone.y) and np.array_equal(r.t, alone.t)
        assert (r.joint, r.size, r.saturation_fraction) == (joint, size, alone.saturation_fraction)
    assert not np.array_equal(together[0].y, together[2].y)


def test_the_manual_procedure_in_lockstep_is_each_joints_own(
    puma: mujoco.MjModel, puma_chain: Chain
) -> None:
    q0 = keyframe_qpos(puma)
    hold, _ = design(joint_plants(puma, puma_chain, q0, puma.opt.timestep), 5.0, 0.8)
    both = manual_tuning_joints(puma, puma_chain, hold, ["j2", "j6"], 0.1, 0.8, q0)
    for joint in ("j2", "j6"):
        alone = manual_tuning(puma, puma_chain, hold, joint, 0.1, 0.8, q0)
        assert [(t.stage, t.kp, t.ki, t.kd, t.accepted) for t in both[joint]] == [
            (t.stage, t.kp, t.ki, t.kd, t.accepted) for t in alone
        ]
        pairs = zip(both[joint], alone, strict=True)
        assert all(np.array_equal(a.response.y, b.response.y) for a, b in pairs)
    assert len(both["j2"]) != len(both["j6"])  # they ran different numbers of rounds


def _one_by_one(
    model: mujoco.MjModel, chain: Chain, gains: PIDGains, joint: str, size: float, steps: int,
    q0: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The step test written out on one MjData: the reference the batched run must equal."""
    k = chain.joint_names.index(joint)
    data = mujoco.MjData(model)
    data.qpos[chain.qpos_adr] = q0
    mujoco.mj_forward(model, data)
    servo = servo_for(model, chain, gains)
    target = q0.copy()
    target[k] += size
    actuators = joint_actuators(model, chain.joint_ids)
    y = np.empty(steps + 1)
    for i in range(steps + 1):
        q, qd = data.qpos[chain.qpos_adr].copy(), data.qvel[chain.dof_adr].copy()
        y[i] = q[k] - q0[k]
        if i < steps:
            data.ctrl[actuators] = servo.update(target, q, qd)[0]
            mujoco.mj_step(model, data)
    return y


def test_the_batched_step_equals_stepping_one_mjdata(
    puma: mujoco.MjModel, puma_chain: Chain
) -> None:
    q0 = keyframe_qpos(puma)
    placed, _ = design(joint_plants(puma, puma_chain, q0, puma.opt.timestep), 5.0, 0.8)
    stiff = PIDGains(placed.kp * 3, placed.ki, placed.kd * 2)
    cases = [(placed, "j2", 0.05), (stiff, "j5", 0.02), (placed, "j3", -0.03)]
    steps = 300
    got = simulate_joint_steps(
        puma, puma_chain, [g for g, _, _ in cases], [j for _, j, _ in cases],
        [s for _, _, s in cases], steps * puma.opt.timestep, q0, gravity_compensation=False,
    )  # fmt: skip
    for (g, joint, size), r in zip(cases, got, strict=True):
        assert np.array_equal(r.y, _one_by_one(puma, puma_chain, g, joint, size, steps, q0))


def test_rounds_ahead_give_the_trials_of_one_at_a_time(
    puma: mujoco.MjModel, puma_chain: Chain
) -> None:
    """The procedure as its docstring states it, one trial at a time, against the batched rounds."""
    q0 = keyframe_qpos(puma)
    hold, _ = design(joint_plants(puma, puma_chain, q0, puma.opt.timestep), 5.0, 0.8)
    plants = joint_plants(puma, puma_chain, q0, puma.opt.timestep)
    size, duration, max_trials = 0.1, 0.6, 6
    got = manual_tuning_joints(puma, puma_chain, hold, ["j2", "j6"], size, duration, q0, max_trials)

    def still(r: StepResponse) -> bool:
        return bool(np.ptp(r.y[int(0.9 * len(r.y)) :]) <= 0.02 * size)

    goals: list[tuple[int, float, Callable[[StepResponse], bool]]] = [
        (0, 10.0, lambda r: r.peak >= 0.9),
        (2, 0.5, lambda r: r.overshoot < 10.0 and still(r)),
        (1, 10.0, lambda r: abs(r.steady_state_error) < 0.01 * size),
    ]
    for joint in ("j2", "j6"):
        k = puma_chain.joint_names.index(joint)
        inertia, tried = plants[k].inertia, [0.0, 0.0, 0.0]
        expected: list[tuple[float, float, float, bool, np.ndarray]] = []
        for slot, start, goal in goals:
            value = start * inertia
            for _ in range(max_trials):
                tried[slot] = value
                kp, ki, kd = hold.kp.copy(), hold.ki.copy(), hold.kd.copy()
                kp[k], ki[k], kd[k] = tried
                r = simulate_joint_step(
                    puma, puma_chain, PIDGains(kp, ki, kd), joint, size, duration, q0, False
                )
                expected.append((tried[0], tried[1], tried[2], bool(goal(r)), r.y))
                if goal(r):
                    break
                value *= 2.0
        assert len(got[joint]) == len(expected)
        for t, (kp_, ki_, kd_, ok, y) in zip(got[joint], expected, strict=True):
            assert (t.kp, t.ki, t.kd, t.accepted) == (kp_, ki_, kd_, ok)
            assert np.array_equal(t.response.y, y)
    assert any(not t.accepted for t in got["j6"])  # some stage ran ahead past a failed trial
