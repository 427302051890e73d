"""A serial chain read from a compiled MuJoCo model: screw axes, home pose and joint limits.

The model is the single source of truth: nothing here is typed in. The chain runs from the world
to a site through every hinge and slide joint on the path; its zero configuration is q = 0 (not the
model's ``qpos0``), so the product-of-exponentials formula takes the raw ``qpos`` values.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.ik.lie import adjoint, inv_se3
from ikservo.models.errors import ConfigError, UnknownNameError

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Chain:
    """The kinematic chain from the world frame to a site.

    Attributes:
        site: name of the tool site.
        site_id: MuJoCo id of the tool site.
        joint_names: joint names from the base outwards, length n.
        joint_ids: MuJoCo joint ids, shape (n,).
        qpos_adr: addresses of the joints in ``qpos``, shape (n,).
        dof_adr: addresses of the joints in ``qvel``, shape (n,).
        revolute: True for a hinge, False for a slide, shape (n,).
        S_space: space screw axes S_i = (ω_i, −ω_i × p_i) in the world frame, shape (6, n).
        B_body: body screw axes B_i = [Ad_{M⁻¹}] S_i in the tool frame, shape (6, n).
        M: T_world_ee at q = 0, shape (4, 4).
        q_lower: lower joint limits [rad or m], shape (n,); −inf where unlimited.
        q_upper: upper joint limits [rad or m], shape (n,); +inf where unlimited.
        body_homes: every body's T_world_body at q = 0, shape (nbody, 4, 4).
        body_depth: how many of the chain's first joints move each body, shape (nbody,); −1 for
            a body moved by a joint off the chain (see
            :func:`ikservo.ik.kinematics_many.link_frames`).
    """

    site: str
    site_id: int
    joint_names: tuple[str, ...]
    joint_ids: IntArray
    qpos_adr: IntArray
    dof_adr: IntArray
    revolute: npt.NDArray[np.bool_]
    S_space: Array
    B_body: Array
    M: Array
    q_lower: Array
    q_upper: Array
    body_homes: Array
    body_depth: IntArray

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @classmethod
    def from_model(cls, model: mujoco.MjModel, site: str = "ee") -> Chain:
        """Read the chain from the world to ``site`` out of a compiled model.

        Args:
            model: the compiled MuJoCo model.
            site: name of the tool site.

        Raises:
            UnknownNameError: no site of that name (the message lists the sites).
            ConfigError: a ball or free joint on the path, or no joint at all.
        """
        site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        if site_id < 0:
            names = [
                mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(model.nsite)
            ]
            raise UnknownNameError("site", site, [n for n in names if n])

        joints = _joints_moving(model, int(model.site_bodyid[site_id]))
        if not joints:
            raise ConfigError(f"site {site!r} is not moved by any joint")
        hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
        for j in joints:
            if int(model.jnt_type[j]) not in (hinge, slide):
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                raise ConfigError(
                    f"joint {name!r} on the chain to {site!r} is not a hinge or slide"
                )

        data = mujoco.MjData(model)
        data.qpos[:] = 0.0
        mujoco.mj_kinematics(model, data)
        ids = np.array(joints, dtype=np.int64)
        revolute = model.jnt_type[ids] == hinge
        S = np.zeros((6, len(joints)))
        for i, j in enumerate(joints):
            axis, anchor = data.xaxis[j], data.xanchor[j]
            if revolute[i]:
                S[:3, i] = axis
                S[3:, i] = -np.cross(axis, anchor)
            else:
                S[3:, i] = axis
        M = np.eye(4)
        M[:3, :3] = data.site_xmat[site_id].reshape(3, 3)
        M[:3, 3] = data.site_xpos[site_id]
        homes = np.tile(np.eye(4), (model.nbody, 1, 1))
        homes[:, :3, :3] = data.xmat.reshape(-1, 3, 3)
        homes[:, :3, 3] = data.xpos
        limited = model.jnt_limited[ids].astype(bool)
        lower = np.where(limited, model.jnt_range[ids, 0], -np.inf)
        upper = np.where(limited, model.jnt_range[ids, 1], np.inf)
        joint_names = tuple(
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}" for j in joints
        )
        return cls(
            site=site,
            site_id=site_id,
            joint_names=joint_names,
            joint_ids=ids,
            qpos_adr=model.jnt_qposadr[ids].astype(np.int64),
            dof_adr=model.jnt_dofadr[ids].astype(np.int64),
            revolute=revolute,
            S_space=S,
            B_body=adjoint(inv_se3(M)) @ S,
            M=M,
            q_lower=lower.astype(np.float64),
            q_upper=upper.astype(np.float64),
            body_homes=homes,
            body_depth=_depths(model, joints),
        )

    @cached_property
    def sample_box(self) -> tuple[Array, Array]:
        """The box random starts draw from: the joint limits, ±π where a joint is unlimited."""
        lo = np.where(np.isfinite(self.q_lower), self.q_lower, -np.pi)
        hi = np.where(np.isfinite(self.q_upper), self.q_upper, np.pi)
        return lo, hi

    def within_limits(self, q: npt.ArrayLike, tol: float = 0.0) -> bool:
        """Return whether q, shape (n,), lies inside the joint limits widened by ``tol``."""
        q = np.asarray(q, dtype=np.float64)
        return bool(np.all(q >= self.q_lower - tol) and np.all(q <= self.q_upper + tol))


def _depths(model: mujoco.MjModel, chain_joints: list[int]) -> IntArray:
    """For each body, how many of the chain's first joints move it (−1: a joint off the chain)."""
    depth = np.zeros(model.nbody, dtype=np.int64)
    for b in range(1, model.nbody):
        joints = _joints_moving(model, b)
        depth[b] = len(joints) if joints == chain_joints[: len(joints)] else -1
    return depth


def _joints_moving(model: mujoco.MjModel, body: int) -> list[int]:
    """The joints that move ``body``, from the world outwards."""
    joints: list[int] = []
    while body > 0:
        adr, num = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        joints[:0] = range(adr, adr + num)  # a body's joints apply in the order listed
        body = int(model.body_parentid[body])
    return joints
