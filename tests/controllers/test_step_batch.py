"""Step tests simulated together equal each simulated alone, bit for bit."""

from __future__ import annotations

import mujoco
import numpy as np

from ikservo.controllers.design import design
from ikservo.controllers.gains import PIDGains
from ikservo.controllers.placement import joint_plants
from ikservo.controllers.step_test import (
    manual_tuning,
    manual_tuning_joints,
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
