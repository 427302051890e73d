"""Orientation goals: unit quaternions in MuJoCo's (w, x, y, z) order with a canonical sign.

A pose goal is 7 numbers, the tool position (3) [m] then its orientation as a unit quaternion
(w, x, y, z), the order of MuJoCo's ``xquat`` and of the model files. q and −q are the same
rotation; the env always hands out the one with w >= 0 (:func:`canonical`), so a rotation has one
goal vector, and the angle between two orientations ignores the sign anyway (:func:`angle`).
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


def canonical(quat: Array) -> Array:
    """Quaternions (..., 4) with the sign that makes w >= 0 (unit length kept)."""
    sign = np.where(quat[..., :1] < 0.0, -1.0, 1.0)
    out: Array = quat * sign
    return out


def quaternions(R: Array) -> Array:
    """Rotation matrices (k, 3, 3) as canonical unit quaternions (k, 4), (w, x, y, z)."""
    out = np.empty((len(R), 4))
    for k, rotation in enumerate(R):
        mujoco.mju_mat2Quat(out[k], np.ascontiguousarray(rotation).ravel())
    return canonical(out)


def rotations(quat: Array) -> Array:
    """Unit quaternions (k, 4), (w, x, y, z), as rotation matrices (k, 3, 3)."""
    out = np.empty((len(quat), 9))
    for k, q in enumerate(quat):
        mujoco.mju_quat2Mat(out[k], np.ascontiguousarray(q, dtype=np.float64))
    return out.reshape(-1, 3, 3)


def angle(achieved: Array, desired: Array) -> Array:
    """The rotation angle between orientations (..., 4) and (..., 4) [rad], in [0, π].

    θ = 2·arccos(|⟨a, d⟩| / (‖a‖‖d‖)): either sign of either quaternion gives the same angle.
    """
    dot = np.abs(np.sum(achieved * desired, axis=-1))
    norms = np.linalg.norm(achieved, axis=-1) * np.linalg.norm(desired, axis=-1)
    theta: Array = 2.0 * np.arccos(np.minimum(dot / norms, 1.0))
    return theta
