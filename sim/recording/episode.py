"""Writing one reach-env episode as a Rerun recording (see :mod:`ikservo.sim.env.episode`).

The same entities as a scenario run where they mean the same: ``world/arm/<body>`` (link poses,
with the model's geometry), ``joints/<j>/position`` (setpoint, position) [rad] and
``joints/<j>/torque`` (the torque and its P, I, D and feedforward terms) [N·m] at the servo rate;
and the episode's own: ``world/goal`` (a point), ``world/tool_path`` (the tool point per step),
``env/distance`` [m], ``env/reward`` and ``env/is_success`` at the env-step rate, ``meta/episode``
(seed, goal, payload as JSON). Timelines ``sim_time`` and ``step`` (the servo tick).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt
import rerun as rr

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics_many import link_frames
from ikservo.sim.recording.columns import Batch, matrix_to_xyzw
from ikservo.sim.recording.geometry import add_geometry, body_paths
from ikservo.sim.recording.layout import APPLICATION_ID
from ikservo.sim.runs.output import new_recording_id

Array = npt.NDArray[np.float64]


class Episode(NamedTuple):
    """One episode: K servo ticks, S env steps (S + 1 tool points: the reset's first).

    Attributes:
        number: the episode's number in its folder.
        seed: the reset's seed (None: unseeded).
        servo_dt: the servo period [s].
        control_dt: the env step [s].
        goal: the goal (3,) [m].
        payload_kg: the payload [kg].
        q_des: setpoints (K, n) [rad]; q: measured joints (K, n) [rad].
        tau, p, i, d, ff: the torque and its terms (K, n) [N·m].
        ee: tool points (S + 1, 3) [m]; reward, distance, is_success: (S,).
    """

    number: int
    seed: int | None
    servo_dt: float
    control_dt: float
    goal: Array
    payload_kg: float
    q_des: Array
    q: Array
    tau: Array
    p: Array
    i: Array
    d: Array
    ff: Array
    ee: Array
    reward: Array
    distance: Array
    is_success: Array


def write_episode(path: Path, e: Episode, model: mujoco.MjModel, chain: Chain) -> None:
    """Write the episode to ``path`` (a new recording of application ``ikservo``)."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=new_recording_id())
    rec.set_sinks(rr.FileSink(str(path)))
    rec.send_recording_name(f"PumaReach-v0 episode {e.number} (seed {e.seed})")
    static, labels = Batch(), []
    add_geometry(static, model)
    t: Array = np.arange(e.q.shape[0], dtype=np.float64) * e.servo_dt
    servo = Batch(t)
    for j, name in enumerate(chain.joint_names):
        base = f"/joints/{name}"
        servo.scalars(f"{base}/position", np.stack([e.q_des[:, j], e.q[:, j]], 1))
        labels.append((f"{base}/position", ["setpoint [rad]", "position [rad]"]))
        terms = np.stack([x[:, j] for x in (e.tau, e.p, e.i, e.d, e.ff)], 1)
        servo.scalars(f"{base}/torque", terms)
        labels.append(
            (f"{base}/torque", [f"{k} [N·m]" for k in ("torque", "P", "I", "D", "feedforward")])
        )
    per = round(e.control_dt / e.servo_dt)
    ticks = np.arange(1, e.reward.size + 1) * per  # each step's end, in servo ticks
    steps = Batch(ticks.astype(np.float64) * e.servo_dt, ticks)
    for name in ("distance", "reward", "is_success"):
        steps.scalars(f"/env/{name}", getattr(e, name)[:, None])
        labels.append((f"/env/{name}", [name + (" [m]" if name == "distance" else "")]))
    links = link_frames(chain, e.q[ticks - 1])[:, 1:]  # the bodies after each step; not the world
    quats = matrix_to_xyzw(links[..., :3, :3].reshape(-1, 3, 3)).reshape(*links.shape[:2], 4)
    for b, body in enumerate(body_paths(model)):
        steps.vectors(body, "Transform3D", "translation", "Translation3D", links[:, b, :3, 3])
        steps.vectors(body, "Transform3D", "quaternion", "RotationQuat", quats[:, b])
    static.strips("/world/tool_path", e.ee, np.array([0, len(e.ee)]))
    static.text("/meta/episode", json.dumps({
        "number": e.number, "seed": e.seed, "goal_m": e.goal.tolist(), "payload_kg": e.payload_kg,
        "success": bool(e.is_success[-1]), "final_distance_m": float(e.distance[-1]),
    }))  # fmt: skip
    static.names(labels)
    rr.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, recording=rec)
    rr.log("/world/goal", rr.Points3D([e.goal], radii=0.02, colors=[(40, 200, 90)]),
           static=True, recording=rec)  # fmt: skip
    rr.send_record_batch(static.build(), recording=rec, index=None)
    for batch in (servo, steps):
        rr.send_record_batch(batch.build(), recording=rec)
    rec.flush()
    rec.disconnect()
