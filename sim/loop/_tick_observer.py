"""The compiled tick's disturbance observer: its records and its update, one step of the tick.

The law and its discrete form are :mod:`ikservo.controllers.observer`'s; :func:`observe` runs it
for simulation b inside :func:`ikservo.sim.loop._tick.run_one`, after the nominal model has been
run at the measured state (:func:`ikservo.sim.loop._tick.nominal_at`). The servo then adds
τ̂ = −r, bounded, to its feedforward (:func:`ikservo.sim.loop._tick.run_servo`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import call_mul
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
        for v in range(product.shape[0]):
            o.integral[b, v] += (
                product[v]
                - o.momentum[b, v]
                + op.dt * (o.torque[b, v] + o.drift[b, v] + o.residual[b, v])
            )
    a = op.blend[b]
    for v in range(product.shape[0]):  # v̂_k, the complementary estimate
        adr = op.dof_qpos[v]
        q = m.qpos[adr] if adr >= 0 else 0.0
        if primed and a > 0.0 and adr >= 0:
            step = (a / op.dt) * (q - o.position[b, v]) + m.qvel[v] - o.measured[b, v]
            velocity[v] = (step + velocity[v]) / (1.0 + a)
        else:
            velocity[v] = m.qvel[v]
        o.position[b, v], o.measured[b, v] = q, m.qvel[v]
    call_mul(m.mul_m, m.model, m.data, product.ctypes.data, velocity.ctypes.data)  # p_k = M_k v̂_k
    for v in range(product.shape[0]):
        if not primed:
            o.integral[b, v] = product[v]
        o.residual[b, v] = op.gain[b] * (product[v] - o.integral[b, v])
        o.momentum[b, v] = product[v]
        o.drift[b, v] = m.passive[v] - m.bias[v]
    o.ticks[b] += 1
