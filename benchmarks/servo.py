"""The servo's update cost for one arm and for a batch of 64, next to one mj_step in the same run.

Baseline: one ``mj_step`` on the PUMA 560 (1 ms, implicitfast). Also shown: a plain numpy PID with
the same law, the cost the compiled kernel avoids. Ratios < 1 mean cheaper than the step.

Run: ``.venv/bin/python benchmarks/servo.py``
"""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np

# Run as a script, this folder comes first on sys.path and benchmarks/ik.py would shadow the ik
# package: put the repository root there instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])
from benchmarks._timing import per_call_seconds
from ikservo.controllers.gains import PIDGains, joint_actuators, torque_limits
from ikservo.controllers.pid import PIDServo, ServoConfig
from ikservo.ik.chain import Chain
from ikservo.models.loader import keyframe_qpos, load


def main() -> None:
    """Print the table."""
    model = load("puma560").model
    chain = Chain.from_model(model)
    data = mujoco.MjData(model)
    data.qpos[:] = keyframe_qpos(model)
    limits = torque_limits(model, joint_actuators(model, chain.joint_ids))
    config = ServoConfig(dt=model.opt.timestep, torque_limit=limits, integral_limit=limits / 2)
    gains = PIDGains(
        [2000, 4000, 1500, 200, 150, 100], [800, 1600, 600, 80, 60, 40], [150, 250, 100, 10, 8, 5]
    )
    rng = np.random.default_rng(0)

    def step() -> None:
        mujoco.mj_step(model, data)

    base = per_call_seconds(step, number=5000)
    rows = []
    for batch in (1, 64):
        servo = PIDServo(gains, config, batch)
        for field in servo.inputs:
            field[:] = rng.normal(size=field.shape)
        fast = per_call_seconds(servo.step, number=5000)
        q_des, q, qd = (rng.normal(size=(batch, 6)) for _ in range(3))

        def update(s: PIDServo = servo, a: tuple[np.ndarray, ...] = (q_des, q, qd)) -> None:
            s.update(*a)

        full = per_call_seconds(update, number=5000)
        rows.append((f"servo.step(), batch {batch}", fast, batch))
        rows.append((f"servo.update(q_des, q, qd), batch {batch}", full, batch))
        kp, ki_dt, kd = (
            np.broadcast_to(g, (batch, 6)) for g in (gains.kp, gains.ki * 1e-3, gains.kd)
        )
        integral = np.zeros((batch, 6))

        def numpy_pid(
            a: tuple[np.ndarray, ...] = (q_des, q, qd),
            i: np.ndarray = integral,
            g: tuple[np.ndarray, ...] = (kp, ki_dt, kd),
        ) -> None:
            e = a[0] - a[1]
            np.clip(i + g[1] * e, -limits / 2, limits / 2, out=i)
            np.clip(g[0] * e + i - g[2] * a[2], -limits, limits)

        rows.append((f"plain numpy PID, batch {batch}", per_call_seconds(numpy_pid, 5000), batch))

    print(f"PUMA 560: one mj_step = {base * 1e6:.2f} us (baseline)")
    print(f"{'update':<40} {'us/call':>8} {'x mj_step':>10} {'per sim x mj_step':>18}")
    for label, t, batch in rows:
        print(f"{label:<40} {t * 1e6:8.2f} {t / base:10.3f} {t / base / batch:18.4f}")


if __name__ == "__main__":
    main()
