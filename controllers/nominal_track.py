"""The controller's nominal model linearised along a plan: the disturbance observer's fast path.

The momentum observer (:mod:`ikservo.controllers.observer`) reads, each servo tick, the inertia
M(q) and the drift τ_pass − c(q, q̇) (passive minus bias forces) of the nominal model at the
measured state: a forward pass of the nominal model per tick, 40 % of a tick's time. Along a
planned run the measured state stays near the desired one (q_d, q̇_d), known before the first
step, so both are computed there for every tick, with the drift's derivatives, and the tick
expands them:

    M(q) ≈ M(q_d),    drift(q, q̇) ≈ drift(q_d, q̇_d) + D_q (q − q_d) + D_q̇ (q̇ − q̇_d),

three small matrix-vector products. The drift's error is of second order in the tracking error e:
its first-order terms keep what matters (the gravity stiffness D_q e, which the observer would
otherwise take for a disturbance). M is taken at q_d: an error (∂M/∂q·e)·q̇, of first order in e
but also in the speed. Against the forward pass, τ̂ stays within 3e-5 (2 kg payloads) and
3.5e-4 (a 250 N push, 5 mm off the path) of its peak (``benchmarks/observer.py`` prints it). The
derivatives are forward differences (steps :data:`STEP_Q`, :data:`STEP_V`), in one compiled loop
of MuJoCo's position and velocity stages (about 0.07 s for the circle's 6213 ticks).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import FUNCTIONS, MjFunctions, address, call, call_mul, floats
from ikservo.ik._jit import jit
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.int64]

STEP_Q = 1e-6  # [rad] the positions' difference step
STEP_V = 1e-6  # [rad/s] the velocities'


class NominalTrack(NamedTuple):
    """The nominal model at the desired state of K ticks, over its nv dofs and the n joints.

    Attributes:
        q: the desired positions, (K, n) [rad].
        qd: the desired velocities, (K, n) [rad/s].
        inertia: M(q_d), (K, nv, nv) [kg·m²].
        drift: τ_pass − c at (q_d, q̇_d), (K, nv) [N·m].
        d_position: its derivative with respect to each joint's position, (K, n, nv) [N·m/rad]
            (row j: ∂drift/∂q_j).
        d_velocity: with respect to each joint's velocity, (K, n, nv) [N·m·s/rad].
    """

    q: Array
    qd: Array
    inertia: Array
    drift: Array
    d_position: Array
    d_velocity: Array


def no_track(nv: int, n: int) -> NominalTrack:
    """An empty track (K = 0): the observer runs the nominal model at the measured state."""
    return NominalTrack(
        np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, nv, nv)), np.zeros((0, nv)),
        np.zeros((0, n, nv)), np.zeros((0, n, nv)),
    )  # fmt: skip


def nominal_track(
    model: mujoco.MjModel, qpos_adr: Index, dof_adr: Index, q: Array, qd: Array
) -> NominalTrack:
    """The nominal model linearised at each desired state (see the module docstring).

    Args:
        model: the controller's nominal model (its other joints stay at qpos0, at rest).
        qpos_adr: each joint's qpos address, (n,).
        dof_adr: each joint's dof address, (n,).
        q: desired positions, (K, n) [rad].
        qd: desired velocities, (K, n) [rad/s].

    Raises:
        ConfigError: states of another shape, or not finite.
    """
    q, qd = (np.ascontiguousarray(x, dtype=np.float64) for x in (q, qd))
    n = qpos_adr.shape[0]
    if q.ndim != 2 or q.shape[1] != n or qd.shape != q.shape:
        raise ConfigError(f"nominal track: need (K, {n}) positions and velocities, got {q.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
        raise ConfigError("nominal track: the desired states must be finite")
    K, nv = q.shape[0], model.nv
    data = mujoco.MjData(model)
    out = NominalTrack(
        q, qd, np.empty((K, nv, nv)), np.empty((K, nv)), np.empty((K, n, nv)), np.empty((K, n, nv))
    )
    views = np.array(
        [address(x) for x in (data.qpos, data.qvel, data.qfrc_bias, data.qfrc_passive)],
        dtype=np.int64,
    )
    _track_rows(
        FUNCTIONS, model._address, data._address, views, model.nq, nv,
        np.asarray(qpos_adr, np.int64), np.asarray(dof_adr, np.int64), out,
    )  # fmt: skip
    return out


@jit
def _drift(views: Index, nv: int, into: Array) -> None:
    bias, passive = floats(views[2], nv), floats(views[3], nv)
    for v in range(nv):
        into[v] = passive[v] - bias[v]


@jit
def _track_rows(
    fn: MjFunctions, model: int, data: int, views: Index, nq: int, nv: int, qpos_adr: Index,
    dof_adr: Index, out: NominalTrack,
) -> None:  # fmt: skip
    """Fill ``out`` at each of its K desired states, in the data at ``data``."""
    qpos, qvel = floats(views[0], nq), floats(views[1], nv)
    unit, column, moved = np.zeros(nv), np.zeros(nv), np.zeros(nv)
    for k in range(out.q.shape[0]):
        for j in range(qpos_adr.shape[0]):
            qpos[qpos_adr[j]], qvel[dof_adr[j]] = out.q[k, j], out.qd[k, j]
        call(fn.kinematics, model, data)
        call(fn.com_pos, model, data)
        call(fn.make_m, model, data)
        call(fn.fwd_velocity, model, data)
        _drift(views, nv, out.drift[k])
        for v in range(nv):  # M column by column (it is symmetric): M e_v
            unit[v] = 1.0
            call_mul(fn.mul_m, model, data, column.ctypes.data, unit.ctypes.data)
            unit[v] = 0.0
            out.inertia[k, :, v] = column
        for j in range(dof_adr.shape[0]):  # the velocity stage at the same positions
            qvel[dof_adr[j]] += STEP_V
            call(fn.fwd_velocity, model, data)
            qvel[dof_adr[j]] = out.qd[k, j]
            _drift(views, nv, moved)
            for v in range(nv):
                out.d_velocity[k, j, v] = (moved[v] - out.drift[k, v]) / STEP_V
        for j in range(qpos_adr.shape[0]):
            qpos[qpos_adr[j]] += STEP_Q
            call(fn.kinematics, model, data)
            call(fn.com_pos, model, data)
            call(fn.fwd_velocity, model, data)
            qpos[qpos_adr[j]] = out.q[k, j]
            _drift(views, nv, moved)
            for v in range(nv):
                out.d_position[k, j, v] = (moved[v] - out.drift[k, v]) / STEP_Q
