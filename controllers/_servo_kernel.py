"""The compiled PID update of :mod:`ikservo.controllers.pid`, on named records of (B, n) arrays.

This is the one file that knows how the servo is packed for numba: the parameter and state records
of a batch, a joint's inputs and terms, and the anti-windup codes the kernel branches on.
:func:`law` is one joint of one simulation (the closed loop's tick calls it per joint);
:func:`update` runs it over a whole (B, n) block.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.ik._jit import jit, jit_inline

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


class ServoTerms(NamedTuple):
    """The servo's output and its parts, for one update (B, n) or a run (N, K, n).

    Attributes:
        tau: the torque applied, after saturation [N·m].
        p: the proportional term kp·e [N·m].
        i: the integral term [N·m] (the integral is kept in torque units).
        d: the derivative term, filtered when a filter is set [N·m].
        ff: the feedforward torque [N·m].
        saturated: 1.0 where the torque was clipped at its limit, else 0.0 (NaN after a
            divergence, in a run's trace).
        observer: the disturbance observer's compensation τ̂ [N·m] (0 without one); the torque
            before saturation is p + i + d + ff + observer.
    """

    tau: Array
    p: Array
    i: Array
    d: Array
    ff: Array
    saturated: Array
    observer: Array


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


class JointInput(NamedTuple):
    """One joint's inputs to an update: the fields of :class:`ServoInput` at one (b, j) [SI]."""

    q_des: float
    q: float
    qd: float
    qd_ref: float
    tau_ff: float


class JointTerms(NamedTuple):
    """One joint's torque and its terms after an update [N·m] (saturated: 1.0 if clipped)."""

    tau: float
    p: float
    i: float
    d: float
    ff: float
    saturated: float


@jit_inline
def law(
    p: ServoParams, s: ServoState, b: int, j: int, x: JointInput, anti_windup: int,
    on_error: bool,
) -> JointTerms:  # fmt: skip
    """Update joint j of simulation b: its state ``s[b, j]`` in place; return its terms.

    Args:
        p: the servo's parameters, (B, n) each.
        s: the servo's state, (B, n) each; entry (b, j) is updated.
        b: the simulation.
        j: the joint.
        x: the joint's setpoint, measurement and feedforward [rad, rad/s, N·m].
        anti_windup: ``NONE``, ``CLAMP``, ``CONDITIONAL`` or ``BACK_CALCULATION``.
        on_error: the derivative of the error (True) or of the measurement alone.

    Returns:
        The torque and its terms [N·m].
    """
    r_prev = s.setpoint[b, j]
    slew = p.slew_dt[b, j]
    r = r_prev + min(max(x.q_des - r_prev, -slew), slew)
    e = r - x.q
    rate = (r - r_prev) * p.inv_dt[b, j] - x.qd if on_error else x.qd_ref - x.qd
    d_old = s.d_filtered[b, j]
    d = d_old + p.alpha[b, j] * (p.kd[b, j] * rate - d_old)
    prop = p.kp[b, j] * e
    i_old = s.integral[b, j]
    i_new = i_old + p.ki_dt[b, j] * e
    if anti_windup == CLAMP:
        i_new = min(max(i_new, -p.i_max[b, j]), p.i_max[b, j])
    tau_max = p.tau_max[b, j]
    u = prop + i_new + d + x.tau_ff
    tau = min(max(u, -tau_max), tau_max)
    if anti_windup == CONDITIONAL and tau != u and e * u > 0:
        i_new = i_old  # conditional integration: do not integrate into saturation
        u = prop + i_new + d + x.tau_ff
        tau = min(max(u, -tau_max), tau_max)
    i_term = i_new
    if anti_windup == BACK_CALCULATION:
        i_new += p.dt_tt[b, j] * (tau - u)
    s.integral[b, j], s.d_filtered[b, j], s.setpoint[b, j] = i_new, d, r
    return JointTerms(tau, prop, i_term, d, x.tau_ff, 1.0 if tau != u else 0.0)


@jit
def update(
    p: ServoParams, s: ServoState, x: ServoInput, out: ServoTerms, anti_windup: int,
    on_error: bool,
) -> None:  # fmt: skip
    """Update every (simulation, joint) of the block; its terms into ``out``, (B, n) each."""
    B, n = x.q.shape
    for b in range(B):
        for j in range(n):
            given = JointInput(x.q_des[b, j], x.q[b, j], x.qd[b, j], x.qd_ref[b, j], x.tau_ff[b, j])
            t = law(p, s, b, j, given, anti_windup, on_error)
            out.tau[b, j], out.p[b, j], out.i[b, j] = t.tau, t.p, t.i
            out.d[b, j], out.ff[b, j], out.saturated[b, j] = t.d, t.ff, t.saturated
