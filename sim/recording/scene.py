"""The 3D scene of a recording: the arm's link poses, the tool frames and the tool paths.

Link poses, the target and tool frames and the growing actual path are sent at ``ARM_RATE_HZ``
(the series at the servo rate): every ``1 / ARM_RATE_HZ`` seconds and at the run's last tick. The
actual path is one ``LineStrips3D`` per such tick holding the servo ticks since the previous one,
so a view that shows everything up to the time cursor (the blueprint's visible time range on that
entity) draws the path up to now; the desired path is static, whole.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import numpy.typing as npt
import pyarrow as pa
import rerun as rr

from ikservo.sim.loop.planned import RunData
from ikservo.sim.recording.columns import Batch, fixed_size_lists, matrix_to_xyzw, numbers
from ikservo.sim.recording.geometry import add_geometry, body_paths
from ikservo.sim.recording.layout import TRAIL

Array = npt.NDArray[np.float64]
ARM_RATE_HZ = 25.0  # the 3D arm, the tool frames and the actual path grow at this rate
_AXIS_LENGTH = numbers(np.array([0.08], dtype=np.float32))  # [m], of the target and tool frames


@functools.cache
def _z_up() -> pa.Array:
    """The right-handed, z-up world, as Rerun encodes it (from its axes, not ``pa.array``).

    Rerun's own encoding goes through ``pa.array``, whose first call imports pandas (0.25 s).
    """
    axes = [d.value for d in rr.components.ViewCoordinates.RIGHT_HAND_Z_UP.coordinates]
    return fixed_size_lists(np.array([axes], dtype=np.uint8))


def arm_ticks(servo_dt: float, end: int) -> npt.NDArray[np.int64]:
    """The servo ticks the 3D scene is sent at, of a run's first ``end`` ticks.

    Args:
        servo_dt: the servo period [s].
        end: ticks that ran (a diverged simulation stops early).
    """
    every = max(1, round(1.0 / (ARM_RATE_HZ * servo_dt)))
    return np.unique(np.r_[np.arange(0, end, every), end - 1])


def trail_segments(
    ticks: npt.NDArray[np.int64],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int32]]:
    """The servo ticks of each strip of a growing path, and the strips' offsets into them.

    Strip m (one per 3D-arm tick after the first) runs from arm tick m − 1 to arm tick m, both
    included, so that consecutive strips join.

    Args:
        ticks: the 3D-arm ticks, increasing, shape (k,).

    Returns:
        The servo tick of every vertex, shape (Σ lengths,), and the offsets (k,) of the k − 1
        strips into it.
    """
    lengths = np.diff(ticks) + 1
    offsets = np.r_[0, np.cumsum(lengths)].astype(np.int32)
    index = np.arange(offsets[-1]) - np.repeat(offsets[:-1] - ticks[:-1], lengths)
    return index, offsets


def world(static: Batch, model: mujoco.MjModel) -> None:
    """Add the world's axes, the tool frames' axis lengths and the arm's geometry to ``static``."""
    static.add("/world", "ViewCoordinates", "xyz", "ViewCoordinates", _z_up())
    for path in ("/world/target", "/world/tool"):
        static.add(path, "TransformAxes3D", "axis_length", "AxisLength", _AXIS_LENGTH)
    add_geometry(static, model)


def arm(data: RunData, sim: int, ticks: npt.NDArray[np.int64]) -> Batch:
    """The link poses of simulation ``sim`` at the servo ticks ``ticks`` (:func:`arm_ticks`)."""
    model = data.plan.loaded.model
    links = link_poses(data, sim, ticks)[:, 1:]  # (k, nbody − 1, 4, 4): the world body left out
    quats = matrix_to_xyzw(links[..., :3, :3].reshape(-1, 3, 3)).reshape(*links.shape[:2], 4)
    frames = [(p, links[:, b, :3, 3], quats[:, b]) for b, p in enumerate(body_paths(model))]
    return _poses(data.t, ticks, frames)


def tool(
    static: Batch, t: Array, ticks: npt.NDArray[np.int64], T: Array, T_d: Array
) -> list[Batch]:
    """Add the desired path to ``static``; return the tool frames and the growing actual path.

    Args:
        static: the static batch to add to.
        t: servo tick times [s], shape (K,).
        ticks: the servo ticks to send at (:func:`arm_ticks`).
        T: actual tool poses, shape (K, 4, 4).
        T_d: desired tool poses, shape (K, 4, 4).
    """
    static.strips("/world/desired_path", T_d[:, :3, 3], np.array([0, len(T_d)]))
    static.line_color("/world/desired_path", (60, 200, 90))
    static.line_color(TRAIL, (230, 120, 40))
    frames = [
        ("/world/target", T_d[ticks, :3, 3], matrix_to_xyzw(T_d[ticks, :3, :3])),
        ("/world/tool", T[ticks, :3, 3], matrix_to_xyzw(T[ticks, :3, :3])),
    ]
    out = [_poses(t, ticks, frames)]
    if ticks.size > 1:
        vertices, offsets = trail_segments(ticks)
        trail = Batch(t[ticks[1:]], ticks[1:])
        trail.strips(TRAIL, T[vertices, :3, 3], offsets)
        out.append(trail)
    return out


def _poses(t: Array, ticks: npt.NDArray[np.int64], frames: list[tuple[str, Array, Array]]) -> Batch:
    """Transform3D columns [(path, translations (k, 3), xyzw quaternions (k, 4))] at ``ticks``."""
    poses = Batch(t[ticks], ticks)
    for path, translation, quaternion in frames:
        poses.vectors(path, "Transform3D", "translation", "Translation3D", translation)
        poses.vectors(path, "Transform3D", "quaternion", "RotationQuat", quaternion)
    return poses


def link_poses(data: RunData, sim: int, ticks: npt.NDArray[np.int64]) -> Array:
    """Every body's world pose at the servo ticks ``ticks``, shape (k, nbody, 4, 4).

    By MuJoCo's forward kinematics (``mj_kinematics``, a few µs a frame), which also places
    bodies moved by joints off the chain, and needs no compiled kernel in the recorder process.
    """
    model, chain = data.plan.loaded.model, data.plan.chain
    q = data.q[sim, ticks]
    mj = mujoco.MjData(model)
    out = np.tile(np.eye(4), (ticks.size, model.nbody, 1, 1))
    for k in range(ticks.size):
        mj.qpos[chain.qpos_adr] = q[k]
        mujoco.mj_kinematics(model, mj)
        out[k, :, :3, :3] = mj.xmat.reshape(-1, 3, 3)
        out[k, :, :3, 3] = mj.xpos
    return out
