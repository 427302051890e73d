"""The compiled PID update of :mod:`ikservo.controllers.pid`, on named records of (B, n) arrays.

This is the one file that knows how the servo is packed for numba: the parameter, state and input
records below, and the anti-windup codes the kernel branches on. Everything else names them.
:func:`update_joint` is one joint of one simulation (the closed loop's kernel calls it per joint);
:func:`update` runs it over a whole (B, n) block. :func:`reference_update` is the same law written
plainly in numpy, for the tests.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit

Array = npt.NDArray[np.float64]

# Anti-windup codes, in the order of ikservo.controllers.pid.AntiWindup (a test keeps them aligned).
NONE, CLAMP, CONDITIONAL, BACK_CALCULATION = 0, 1, 2, 3


class ServoParams(NamedTuple):
    """Per (simulation, joint) parameters, each (B, n).

    Attributes:
        kp: proportional gain [N·m/rad].
        ki_dt: integral gain times the period, ki·dt [N·m/rad].
        kd: derivative gain [N·m·s/rad].
        tau_max: torque limit [N·m].
        i_max: integral limit for ``clamp`` [N·m].
        dt_tt: dt / T_t, the back-calculation gain per update.
        slew_dt: largest setpoint change per update [rad] (inf: no limit).
        alpha: derivative filter coefficient dt/(τ_f + dt) (1: no filter).
        inv_dt: 1/dt [1/s].
    """

    kp: Array
    ki_dt: Array
    kd: Array
    tau_max: Array
    i_max: Array
    dt_tt: Array
    slew_dt: Array
    alpha: Array
    inv_dt: Array


class ServoState(NamedTuple):
    """What the servo remembers between updates, each (B, n).

    Attributes:
        integral: the integral term [N·m] (in torque units: gain changes are bumpless).
        d_filtered: the (filtered) derivative term [N·m].
        setpoint: the slew-limited setpoint of the last update [rad].
    """

    integral: Array
    d_filtered: Array
    setpoint: Array


class ServoInput(NamedTuple):
    """One update's inputs, each (B, n).

    Attributes:
        q_des: position setpoint [rad].
        q: measured position [rad].
        qd: measured velocity [rad/s].
        qd_ref: setpoint rate for the D term [rad/s] (0: derivative of −q alone).
        tau_ff: feedforward torque [N·m].
    """

    q_des: Array
    q: Array
    qd: Array
    qd_ref: Array
    tau_ff: Array


@jit
def law(
    kp: float, ki_dt: float, kd: float, tau_max: float, i_max: float, dt_tt: float,
    slew_dt: float, alpha: float, inv_dt: float, integral: float, d_filtered: float,
    setpoint: float, q_des: float, q: float, qd: float, qd_ref: float, tau_ff: float,
    anti_windup: int, on_error: bool,
) -> tuple[float, float, float, float, float, float, float, float]:  # fmt: skip
    """One joint's update on scalars (the fields of one (b, j) entry of the records).

    Returns:
        (τ, P, I, D, τ_ff, saturated 0/1, then the new integral and setpoint); the new filtered
        D state is D itself.
    """
    r_prev = setpoint
    r = r_prev + min(max(q_des - r_prev, -slew_dt), slew_dt)
    e = r - q
    rate = (r - r_prev) * inv_dt - qd if on_error else qd_ref - qd
    d = d_filtered + alpha * (kd * rate - d_filtered)
    prop = kp * e
    i_old = integral
    i_new = i_old + ki_dt * e
    if anti_windup == CLAMP:
        i_new = min(max(i_new, -i_max), i_max)
    u = prop + i_new + d + tau_ff
    tau = min(max(u, -tau_max), tau_max)
    if anti_windup == CONDITIONAL and tau != u and e * u > 0:
        i_new = i_old  # conditional integration: do not integrate into saturation
        u = prop + i_new + d + tau_ff
        tau = min(max(u, -tau_max), tau_max)
    i_term = i_new
    if anti_windup == BACK_CALCULATION:
        i_new += dt_tt * (tau - u)
    return tau, prop, i_term, d, tau_ff, 1.0 if tau != u else 0.0, i_new, r


@jit
def update_joint(
    p: ServoParams, s: ServoState, b: int, j: int, q_des: float, q: float, qd: float,
    qd_ref: float, tau_ff: float, anti_windup: int, on_error: bool,
) -> tuple[float, float, float, float, float, float]:  # fmt: skip
    """Update joint j of simulation b in place; return (τ, P, I, D, τ_ff, saturated 0/1)."""
    out = law(
        p.kp[b, j], p.ki_dt[b, j], p.kd[b, j], p.tau_max[b, j], p.i_max[b, j], p.dt_tt[b, j],
        p.slew_dt[b, j], p.alpha[b, j], p.inv_dt[b, j], s.integral[b, j], s.d_filtered[b, j],
        s.setpoint[b, j], q_des, q, qd, qd_ref, tau_ff, anti_windup, on_error,
    )  # fmt: skip
    s.integral[b, j], s.d_filtered[b, j], s.setpoint[b, j] = out[6], out[3], out[7]
    return out[0], out[1], out[2], out[3], out[4], out[5]


@jit
def update(
    p: ServoParams, s: ServoState, x: ServoInput, out: tuple[Array, ...], anti_windup: int,
    on_error: bool,
) -> None:  # fmt: skip
    """Update every (simulation, joint) of the block; out: the six (B, n) arrays of ServoTerms."""
    B, n = x.q.shape
    for b in range(B):
        for j in range(n):
            terms = update_joint(
                p, s, b, j, x.q_des[b, j], x.q[b, j], x.qd[b, j], x.qd_ref[b, j],
                x.tau_ff[b, j], anti_windup, on_error,
            )  # fmt: skip
            for m in range(6):
                out[m][b, j] = terms[m]


def reference_update(
    p: ServoParams, s: ServoState, x: ServoInput, anti_windup: int, on_error: bool
) -> tuple[Array, ...]:
    """The same law as :func:`update`, in plain numpy (for tests); returns the six terms."""
    r_prev = s.setpoint.copy()
    r = r_prev + np.clip(x.q_des - r_prev, -p.slew_dt, p.slew_dt)
    e = r - x.q
    rate = (r - r_prev) * p.inv_dt - x.qd if on_error else x.qd_ref - x.qd
    d = s.d_filtered + p.alpha * (p.kd * rate - s.d_filtered)
    prop = p.kp * e
    i_new = s.integral + p.ki_dt * e
    if anti_windup == CLAMP:
        i_new = np.clip(i_new, -p.i_max, p.i_max)
    u = prop + i_new + d + x.tau_ff
    tau = np.clip(u, -p.tau_max, p.tau_max)
    if anti_windup == CONDITIONAL:
        undo = (tau != u) & (e * u > 0)
        i_new = np.where(undo, s.integral, i_new)
        u = prop + i_new + d + x.tau_ff
        tau = np.clip(u, -p.tau_max, p.tau_max)
    i_term = i_new.copy()
    if anti_windup == BACK_CALCULATION:
        i_new = i_new + p.dt_tt * (tau - u)
    s.integral[:], s.d_filtered[:], s.setpoint[:] = i_new, d, r
    return tau, prop, i_term, d, x.tau_ff.copy(), (tau != u).astype(np.float64)
