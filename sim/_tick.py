"""The compiled part of one servo tick of :mod:`sim.loop`, for every simulation at once.

Two kernels around the optional bias computation: :func:`measure` copies the joint state into the
buffers and the servo's inputs (adding the sensor noise), :func:`control` adds the feedforward,
runs the servo, writes the torques and checks the joint speeds. Index arrays select the chain's
entries of qpos, qvel, qfrc_bias and ctrl.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from controllers.pid import servo_step_kernel
from ik._jit import jit

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.int64]


@jit
def measure(
    qpos: Array, qvel: Array, pos: Index, vel: Index, noise: Array, k: int,
    q_buf: Array, qd_buf: Array, inputs: Array, nominal_qpos: Array, nominal_qvel: Array,
) -> None:  # fmt: skip
    """Record the state at tick k and write the measurement (state + noise[k]).

    The measurement goes into inputs rows 1-2 and, when the nominal arrays are sized, into the
    nominal model's qpos and qvel.

    Shapes: qpos (N, nq), qvel (N, nv), noise (K, 2, N, n) or (0, 2, N, n), buffers (K, N, n),
    inputs (5, N, n).
    """
    N, n = inputs.shape[1], inputs.shape[2]
    noisy = noise.shape[0] > 0
    copy_nominal = nominal_qpos.shape[0] > 0
    for b in range(N):
        for j in range(n):
            q, qd = qpos[b, pos[j]], qvel[b, vel[j]]
            q_buf[k, b, j], qd_buf[k, b, j] = q, qd
            if noisy:
                q += noise[k, 0, b, j]
                qd += noise[k, 1, b, j]
            inputs[1, b, j], inputs[2, b, j] = q, qd
            if copy_nominal:
                nominal_qpos[b, pos[j]], nominal_qvel[b, vel[j]] = q, qd


@jit
def control(
    inputs: Array, setpoints: Array, k: int, bias: Array, vel: Index, params: Array,
    state: Array, out_buf: Array, ctrl: Array, act: Index, anti_windup: int, on_error: bool,
    qvel: Array, alive: npt.NDArray[np.bool_], bound: float,
) -> bool:  # fmt: skip
    """Run the servo on setpoints[k] = (q_des, q̇_des, τ_ff) and write τ into ctrl.

    The bias is added to τ_ff when sized; every output is kept in out_buf[k]. Returns whether
    every live simulation's |q̇| ≤ bound.

    Shapes: setpoints (K, 3, n), bias (N, nv) or (0, nv), out_buf (K, 6, N, n), ctrl (N, nu).
    """
    N, n = inputs.shape[1], inputs.shape[2]
    with_bias = bias.shape[0] > 0
    for b in range(N):
        for j in range(n):
            inputs[0, b, j] = setpoints[k, 0, j]
            inputs[3, b, j] = setpoints[k, 1, j]
            ff = setpoints[k, 2, j]
            if with_bias:
                ff += bias[b, vel[j]]
            inputs[4, b, j] = ff
    out = out_buf[k]
    servo_step_kernel(params, state, inputs, out, anti_windup, on_error)
    for b in range(N):
        for j in range(n):
            ctrl[b, act[j]] = out[0, b, j]
    ok = True
    for b in range(N):
        if alive[b]:
            for v in range(qvel.shape[1]):
                if not abs(qvel[b, v]) <= bound:
                    ok = False
    return ok
