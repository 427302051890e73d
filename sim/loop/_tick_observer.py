"""The compiled tick's disturbance observer: its records and its update, one step of the tick.

The law and its discrete form are :mod:`ikservo.controllers.observer`'s; :func:`observe` runs it
for simulation b inside :func:`ikservo.sim.loop._tick.run_one`, after the nominal model has been
run at the measured state (:func:`ikservo.sim.loop._tick.nominal_at`), and :func:`observe_along`
on the nominal model linearised along a planned run instead
(:mod:`ikservo.controllers.nominal_track`: no forward pass per tick). The servo then adds
τ̂ = −r, bounded, to its feedforward (:func:`ikservo.sim.loop._tick.run_servo`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import call_mul
from ikservo.controllers.nominal_track import NominalTrack
from ikservo.ik._jit import jit_inline

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.int64]


class ObserverParams(NamedTuple):
    """The disturbance observer's parameters (:mod:`ikservo.controllers.observer`).

    Attributes:
        gain: K_O = 2π·bandwidth per simulation, (N,) [1/s].
        limit: the bound on |τ̂| per simulation and joint, (N, n) [N·m].
        dt: the servo period h [s].
        blend: a = ω_x h, the velocity estimate's crossover per simulation, (N,); 0: the
            measured velocity alone.
        dof_qpos: each dof's qpos address in the nominal model, (nv,); −1: not a hinge or slide
            (its velocity is the measured one).
    """

    gain: Array
    limit: Array
    dt: float
    blend: Array
    dof_qpos: Index


class ObserverState(NamedTuple):
    """The observer's memory per simulation over the model's dofs, (N, nv) each.

    Attributes:
        momentum: p_{k−1} = M(q_{k−1}) v̂_{k−1} [kg·m²/s].
        velocity: v̂_{k−1}, the velocity estimate [rad/s].
        drift: (τ_pass − c)_{k−1}, passive minus bias forces [N·m].
        torque: τ_{k−1}, the torque applied over the last period [N·m].
        integral: S_{k−1} [N·m·s].
        residual: r_{k−1}, the estimate of τ_ext before its bound [N·m].
        product: scratch for M(q_k)·v.
        ticks: updates since the reset, (N,) (0: the next tick primes the observer).
        position: q_{k−1}, the measured position per dof [rad].
        measured: q̇_{k−1}, the measured velocity [rad/s].
    """

    momentum: Array
    velocity: Array
    drift: Array
    torque: Array
    integral: Array
    residual: Array
    product: Array
    ticks: Index
    position: Array
    measured: Array


class Nominal(NamedTuple):
    """Simulation b's nominal model as the observer reads it, after the tick ran it.

    MuJoCo's ``mj_mulM``, the model and data (addresses), and views of the position (nq,), the
    velocity, the bias and the passive forces (nv,) at the measured state.
    """

    mul_m: int
    model: int
    data: int
    qpos: Array
    qvel: Array
    bias: Array
    passive: Array


@jit_inline
def observe(o: ObserverState, op: ObserverParams, b: int, m: Nominal) -> None:
    """One update of simulation b's observer (the law: :mod:`ikservo.controllers.observer`).

    Args:
        o: the observer's state; row b is updated, r_k left in ``o.residual[b]``.
        op: its parameters.
        b: the simulation.
        m: its nominal model at the measured state; ``o.torque[b]`` holds the torque applied over
            the last period.
    """
    product, velocity = o.product[b], o.velocity[b]
    primed = o.ticks[b] > 0
    if primed:  # M_k v̂_{k−1}, for Ṁ q̇ h ≈ M_k v̂_{k−1} − p_{k−1}
        call_mul(m.mul_m, m.model, m.data, product.ctypes.data, velocity.ctypes.data)
        _integrate(o, op, b)
    _estimate(o, op, b, m.qpos, m.qvel, primed)
    call_mul(m.mul_m, m.model, m.data, product.ctypes.data, velocity.ctypes.data)  # p_k = M_k v̂_k
    _residual(o, op, b, primed)
    for v in range(product.shape[0]):
        o.drift[b, v] = m.passive[v] - m.bias[v]


@jit_inline
def observe_along(
    o: ObserverState, op: ObserverParams, b: int, t: NominalTrack, k: int, qpos: Array,
    qvel: Array, q: Array, qd: Array,
) -> None:  # fmt: skip
    """:func:`observe` on the nominal model linearised at tick k's desired state (planned runs).

    Args:
        o: the observer's state, as for :func:`observe`.
        op: its parameters.
        b: the simulation.
        t: the nominal model along the plan (:mod:`ikservo.controllers.nominal_track`).
        k: the tick.
        qpos: the measured position in the nominal model's layout, (nq,).
        qvel: the measured velocity, (nv,).
        q: the joints' measured positions, (n,) [rad].
        qd: their measured velocities, (n,) [rad/s].
    """
    product, velocity, inertia = o.product[b], o.velocity[b], t.inertia[k]
    nv, n = product.shape[0], q.shape[0]
    primed = o.ticks[b] > 0
    if primed:
        _mul(inertia, velocity, product)
        _integrate(o, op, b)
    _estimate(o, op, b, qpos, qvel, primed)
    _mul(inertia, velocity, product)
    _residual(o, op, b, primed)
    drift, at = o.drift[b], t.drift[k]
    for v in range(nv):
        drift[v] = at[v]
    for j in range(n):  # row by row: the dofs' sums are independent (and contiguous)
        dq, dv = q[j] - t.q[k, j], qd[j] - t.qd[k, j]
        by_q, by_v = t.d_position[k, j], t.d_velocity[k, j]
        for v in range(nv):
            drift[v] += by_q[v] * dq + by_v[v] * dv


@jit_inline
def _mul(symmetric: Array, vector: Array, into: Array) -> None:
    """M·vector into ``into``, for a symmetric M, row by row (independent, contiguous sums)."""
    for r in range(into.shape[0]):
        into[r] = 0.0
    for c in range(vector.shape[0]):
        x, row = vector[c], symmetric[c]
        for r in range(into.shape[0]):
            into[r] += row[r] * x


@jit_inline
def _integrate(o: ObserverState, op: ObserverParams, b: int) -> None:
    """S_k from S_{k−1}, with M_k v̂_{k−1} in ``o.product[b]``."""
    product = o.product[b]
    for v in range(product.shape[0]):
        o.integral[b, v] += (
            product[v]
            - o.momentum[b, v]
            + op.dt * (o.torque[b, v] + o.drift[b, v] + o.residual[b, v])
        )


@jit_inline
def _estimate(
    o: ObserverState, op: ObserverParams, b: int, qpos: Array, qvel: Array, primed: bool
) -> None:
    """v̂_k, the complementary velocity estimate, into ``o.velocity[b]``."""
    velocity, a = o.velocity[b], op.blend[b]
    blended, rate = primed and a > 0.0, a / op.dt  # ω_x [1/s]
    for v in range(velocity.shape[0]):
        adr = op.dof_qpos[v]
        q = qpos[adr] if adr >= 0 else 0.0
        if blended and adr >= 0:
            step = rate * (q - o.position[b, v]) + qvel[v] - o.measured[b, v]
            velocity[v] = (step + velocity[v]) / (1.0 + a)
        else:
            velocity[v] = qvel[v]
        o.position[b, v], o.measured[b, v] = q, qvel[v]


@jit_inline
def _residual(o: ObserverState, op: ObserverParams, b: int, primed: bool) -> None:
    """r_k from p_k = M_k v̂_k in ``o.product[b]`` (the first tick primes S_0 = p_0)."""
    product = o.product[b]
    for v in range(product.shape[0]):
        if not primed:
            o.integral[b, v] = product[v]
        o.residual[b, v] = op.gain[b] * (product[v] - o.integral[b, v])
        o.momentum[b, v] = product[v]
    o.ticks[b] += 1
