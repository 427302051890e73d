"""Joint step responses simulated in MuJoCo, and the classic manual tuning as an experiment.

:func:`simulate_joint_step` steps one joint's setpoint while the servos hold the others, and
measures the response with python-control's ``step_info`` (names as there). :func:`manual_tuning`
automates the textbook procedure: raise kp until the joint roughly reaches the target (oscillation
expected), then kd until it is stable, then ki until the steady-state error against gravity is gone,
recording every trial.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import control
import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.controllers.feedforward import Feedforward, FeedforwardConfig
from ikservo.controllers.gains import PIDGains, joint_actuators, torque_limits
from ikservo.controllers.pid import PIDServo, ServoConfig
from ikservo.controllers.placement import joint_plants
from ikservo.ik.chain import Chain
from ikservo.models.errors import UnknownNameError

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class StepResponse:
    """One simulated step of one joint.

    Attributes:
        joint: the stepped joint.
        t: sample times [s], shape (k,).
        y: the joint's displacement from its start [rad], shape (k,).
        size: the step [rad].
        rise_time: 10-90 % rise time [s] (nan if never reached).
        settling_time: 2 % settling time [s].
        overshoot: overshoot over the final value [%].
        peak: the largest displacement over the step, as a fraction of it.
        steady_state_error: size − the final value (mean y over the last 10 %) [rad].
        saturation_fraction: fraction of steps in which some joint's torque saturated.
    """

    joint: str
    t: Array
    y: Array
    size: float
    rise_time: float
    settling_time: float
    overshoot: float
    peak: float
    steady_state_error: float
    saturation_fraction: float = 0.0


def servo_for(model: mujoco.MjModel, chain: Chain, gains: PIDGains) -> PIDServo:
    """Return a servo for the chain at the physics rate, torque limits read from the model."""
    limits = torque_limits(model, joint_actuators(model, chain.joint_ids))
    return PIDServo(gains, ServoConfig(dt=float(model.opt.timestep), torque_limit=limits))


def simulate_joint_step(
    model: mujoco.MjModel,
    chain: Chain,
    gains: PIDGains,
    joint: str,
    size: float = 0.1,
    duration: float = 1.0,
    q0: npt.ArrayLike | None = None,
    gravity_compensation: bool = True,
) -> StepResponse:
    """Step ``joint``'s setpoint by ``size`` [rad] at t = 0 from rest at q0 (n,); others held.

    Args:
        model: the MuJoCo model.
        chain: its chain.
        gains: every joint's gains.
        joint: the joint to step, by name.
        size: step size [rad].
        duration: simulated time [s].
        q0: start configuration (default the chain's qpos0).
        gravity_compensation: add qfrc_bias at the measured state to every joint.
    """
    if joint not in chain.joint_names:
        raise UnknownNameError("joint", joint, list(chain.joint_names))
    k = chain.joint_names.index(joint)
    data = mujoco.MjData(model)
    start = model.qpos0[chain.qpos_adr] if q0 is None else np.asarray(q0, dtype=np.float64)
    data.qpos[chain.qpos_adr] = start
    mujoco.mj_forward(model, data)
    servo = servo_for(model, chain, gains)
    ff = Feedforward(
        model,
        chain.qpos_adr,
        chain.dof_adr,
        FeedforwardConfig("measured" if gravity_compensation else "off"),
    )
    actuators = joint_actuators(model, chain.joint_ids)
    target = start.copy()
    target[k] += size
    steps = round(duration / model.opt.timestep)
    t, y = np.empty(steps + 1), np.empty(steps + 1)
    zeros = np.zeros(chain.n)
    saturated = 0
    for i in range(steps + 1):
        q, qd = data.qpos[chain.qpos_adr], data.qvel[chain.dof_adr]
        t[i], y[i] = data.time, q[k] - start[k]
        if i == steps:
            break
        tau_ff = ff.compute(q, qd, q, qd, zeros)[0] if gravity_compensation else None
        data.ctrl[actuators] = servo.update(target, q, qd, tau_ff=tau_ff)[0]
        saturated += bool(servo.out.saturated.any())
        mujoco.mj_step(model, data)
    return replace(measure_step(joint, t, y, size), saturation_fraction=saturated / steps)


def measure_step(joint: str, t: Array, y: Array, size: float) -> StepResponse:
    """Return the step metrics of a response y(t) to a step of ``size``.

    As in python-control's ``step_info``, rise time, settling time and overshoot are relative to
    the response's own final value (here the mean of its last 10 %); the steady-state error is
    size − that value.
    """
    nan = float("nan")
    finite = bool(np.all(np.isfinite(y)))
    final = float(y[int(0.9 * len(y)) :].mean()) if finite else nan
    # step_info needs the response to cross 90 % of a final value on the step's side
    usable = finite and final / size > 0.05 and float(np.max(y / final)) > 0.9
    info = control.step_info(y, timepts=t, final_output=final) if usable else {}
    return StepResponse(
        joint,
        t,
        y,
        size,
        float(info.get("RiseTime", nan)),
        float(info.get("SettlingTime", nan)),
        float(info.get("Overshoot", nan)),
        float(np.max(y) / size) if finite else nan,
        size - final,
    )


@dataclass(frozen=True)
class TuningTrial:
    """One trial of the manual procedure.

    Attributes:
        stage: ``"kp"``, ``"kd"`` or ``"ki"``.
        kp: proportional gain tried [N·m/rad].
        ki: integral gain tried [N·m/(rad·s)].
        kd: derivative gain tried [N·m·s/rad].
        response: the simulated step.
        accepted: this trial met the stage's goal (its gain is kept).
    """

    stage: str
    kp: float
    ki: float
    kd: float
    response: StepResponse
    accepted: bool


def _still(r: StepResponse) -> bool:
    tail = r.y[int(0.9 * len(r.y)) :]
    return bool(np.ptp(tail) <= 0.02 * abs(r.size))


def manual_tuning(
    model: mujoco.MjModel,
    chain: Chain,
    hold: PIDGains,
    joint: str,
    size: float = 0.1,
    duration: float = 1.5,
    q0: npt.ArrayLike | None = None,
    max_trials: int = 14,
) -> list[TuningTrial]:
    """Run the classic procedure on one joint (no gravity compensation); others use ``hold``.

    Goals: kp — the peak reaches 90 % of the step; kd — overshoot < 10 % and still at the end
    (the last 10 % within 2 % of the step, wherever gravity leaves it); ki — |steady-state
    error| < 1 % of the step. Each gain doubles from a start scaled to the joint's inertia until
    its goal is met (or ``max_trials``).
    """
    k = chain.joint_names.index(joint) if joint in chain.joint_names else -1
    if k < 0:
        raise UnknownNameError("joint", joint, list(chain.joint_names))
    start = model.qpos0[chain.qpos_adr] if q0 is None else np.asarray(q0, dtype=np.float64)
    inertia = joint_plants(model, chain, start, float(model.opt.timestep))[k].inertia
    gains = [0.0, 0.0, 0.0]  # kp, ki, kd
    trials: list[TuningTrial] = []

    def run(stage: str, index: int, first: float, goal: Callable[[StepResponse], bool]) -> None:
        value = first
        for _ in range(max_trials):
            gains[index] = value
            kp, ki, kd = (hold.kp.copy(), hold.ki.copy(), hold.kd.copy())
            kp[k], ki[k], kd[k] = gains
            r = simulate_joint_step(
                model, chain, PIDGains(kp, ki, kd), joint, size, duration, start, False
            )
            ok = bool(goal(r))
            trials.append(TuningTrial(stage, gains[0], gains[1], gains[2], r, ok))
            if ok:
                return
            value *= 2.0

    run("kp", 0, 10.0 * inertia, lambda r: r.peak >= 0.9)
    run("kd", 2, 0.5 * inertia, lambda r: r.overshoot < 10.0 and _still(r))
    run("ki", 1, 10.0 * inertia, lambda r: abs(r.steady_state_error) < 0.01 * abs(size))
    return trials
