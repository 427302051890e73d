"""Joint step responses simulated in MuJoCo, and the classic manual tuning as an experiment.

:func:`simulate_joint_step` steps one joint's setpoint while the servos hold the others, and
measures the response as python-control's ``step_info`` does (names as there). :func:`manual_tuning`
automates the textbook procedure (kp until the joint roughly reaches the target, then kd until it is
stable, then ki until the steady-state error against gravity is gone), recording every trial.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import mujoco.batch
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
    """One simulated step of one joint; its metrics are read from the trace when first asked.

    As in python-control's ``step_info`` (:func:`step_info`), rise time, settling time and
    overshoot are relative to the response's own final value (here the mean of its last 10 %);
    NaN when the response never crosses 90 % of a final value on the step's side.

    Attributes:
        joint: the stepped joint.
        t: sample times [s], shape (k,).
        y: the joint's displacement from its start [rad], shape (k,).
        size: the step [rad].
        saturation_fraction: fraction of steps in which some joint's torque saturated.
    """

    joint: str
    t: Array
    y: Array
    size: float
    saturation_fraction: float = 0.0

    @functools.cached_property
    def final(self) -> float:
        """The final value: the mean displacement over the last 10 % [rad] (NaN if not finite)."""
        if not np.all(np.isfinite(self.y)):
            return float("nan")
        return float(self.y[int(0.9 * len(self.y)) :].mean())

    @functools.cached_property
    def _info(self) -> dict[str, float]:
        final, y = self.final, self.y
        usable = np.isfinite(final) and final / self.size > 0.05 and float(np.max(y / final)) > 0.9
        return step_info(self.t, y, final) if usable else {}

    @property
    def rise_time(self) -> float:
        """10-90 % rise time [s] (NaN if never reached)."""
        return float(self._info.get("RiseTime", float("nan")))

    @property
    def settling_time(self) -> float:
        """2 % settling time [s]."""
        return float(self._info.get("SettlingTime", float("nan")))

    @property
    def overshoot(self) -> float:
        """Overshoot over the final value [%]."""
        return float(self._info.get("Overshoot", float("nan")))

    @property
    def peak(self) -> float:
        """The largest displacement over the step, as a fraction of it."""
        return float(np.max(self.y) / self.size) if np.isfinite(self.final) else float("nan")

    @property
    def steady_state_error(self) -> float:
        """The step size − the final value [rad]."""
        return self.size - self.final


def step_info(t: Array, y: Array, final: float) -> dict[str, float]:
    """python-control's ``step_info(y, timepts=t, final_output=final)``: the figures used here.

    The same operations on the same numbers (a test checks them bit for bit against
    python-control), without its import (about 2 s, most of it scipy.signal's): rise time
    from 10 % to 90 % of ``final``, settling time into ±2 % of it, overshoot over it [%].

    Args:
        t: sample times (k,) [s].
        y: the response (k,), crossing 90 % of ``final`` on its side.
        final: its final value (finite, not 0).

    Returns:
        ``{"RiseTime": s, "SettlingTime": s (NaN: never), "Overshoot": %}``.
    """
    sign = np.sign(final)
    lower = np.nonzero(sign * (y - 0.1 * final) >= 0)[0][0]
    upper = np.nonzero(sign * (y - 0.9 * final) >= 0)[0][0]
    outside = np.nonzero(np.abs(y / final - 1) >= 0.02)[0]
    settled = 0 if outside.size == 0 else outside[-1] + 1
    excess = np.abs((sign * y).max()) - np.abs(final)
    return {
        "RiseTime": float(t[upper] - t[lower]),
        "SettlingTime": float(t[settled]) if settled < len(t) else float("nan"),
        "Overshoot": float(np.abs(100.0 * excess / final)) if excess > 0 else 0.0,
    }


def servo_for(model: mujoco.MjModel, chain: Chain, gains: PIDGains, batch: int = 1) -> PIDServo:
    """Return a servo for the chain at the physics rate, torque limits read from the model."""
    limits = torque_limits(model, joint_actuators(model, chain.joint_ids))
    return PIDServo(gains, ServoConfig(dt=float(model.opt.timestep), torque_limit=limits), batch)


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
    (r,) = simulate_joint_steps(
        model, chain, [gains], [joint], [size], duration, q0, gravity_compensation
    )
    return r


def simulate_joint_steps(
    model: mujoco.MjModel,
    chain: Chain,
    gains: Sequence[PIDGains],
    joints: Sequence[str],
    sizes: Sequence[float],
    duration: float = 1.0,
    q0: npt.ArrayLike | None = None,
    gravity_compensation: bool = True,
) -> list[StepResponse]:
    """:func:`simulate_joint_step` for several steps at once: one ``mujoco.batch``, one servo batch.

    Step b steps ``joints[b]`` by ``sizes[b]`` with ``gains[b]``; each response is the one
    :func:`simulate_joint_step` gives alone (the same operations on each simulation's numbers),
    for about the cost of one.
    """
    for joint in joints:
        if joint not in chain.joint_names:
            raise UnknownNameError("joint", joint, list(chain.joint_names))
    B = len(joints)
    ks = np.array([chain.joint_names.index(j) for j in joints])
    start = model.qpos0[chain.qpos_adr] if q0 is None else np.asarray(q0, dtype=np.float64)
    # one mujoco.batch of B simulations: bit-identical to B MjData stepped one by one
    batch = mujoco.batch.Batch(model, B, nthread=1)
    batch.reset()
    qpos, qvel, ctrl, clock = (batch.bind(f) for f in ("qpos", "qvel", "ctrl", "time"))
    qpos[:, chain.qpos_adr] = start
    batch.forward()
    servo = servo_for(model, chain, gains[0], B)
    servo.set_gains((np.stack([g.kp for g in gains]), np.stack([g.ki for g in gains]),
                     np.stack([g.kd for g in gains])))  # fmt: skip
    ff = Feedforward(
        model,
        chain.qpos_adr,
        chain.dof_adr,
        FeedforwardConfig("measured" if gravity_compensation else "off"),
    )
    actuators = joint_actuators(model, chain.joint_ids)
    target = np.tile(start, (B, 1))
    rows = np.arange(B)
    target[rows, ks] += np.asarray(sizes, dtype=np.float64)
    steps = round(duration / model.opt.timestep)
    t, y = np.empty(steps + 1), np.empty((B, steps + 1))
    zeros, saturated = np.zeros((B, chain.n)), np.zeros(B, dtype=np.int64)
    for i in range(steps + 1):
        q, qd = qpos[:, chain.qpos_adr], qvel[:, chain.dof_adr]
        t[i], y[:, i] = clock[0], q[rows, ks] - start[ks]
        if i == steps:
            break
        tau_ff = ff.compute(q, qd, q, qd, zeros) if gravity_compensation else None  # row by row
        tau = servo.update(target, q, qd, tau_ff=tau_ff)
        saturated += servo.out.saturated.any(axis=1)
        ctrl[:, actuators] = tau
        batch.step()
    return [StepResponse(joints[b], t, y[b], sizes[b], saturated[b] / steps) for b in range(B)]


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
    return manual_tuning_joints(model, chain, hold, [joint], size, duration, q0, max_trials)[joint]


def manual_tuning_joints(
    model: mujoco.MjModel,
    chain: Chain,
    hold: PIDGains,
    joints: Sequence[str],
    size: float = 0.1,
    duration: float = 1.5,
    q0: npt.ArrayLike | None = None,
    max_trials: int = 14,
) -> dict[str, list[TuningTrial]]:
    """:func:`manual_tuning` on each of ``joints``, each on its own, run in lockstep.

    Every joint's procedure is the one :func:`manual_tuning` runs alone; their trials are
    simulated together (:func:`simulate_joint_steps`), a round at a time: a joint's next 1, 2,
    4 … values (each the last doubled) while its stage goes on; those after the trial that ends
    the stage are dropped unrecorded: the trials of one at a time, in about log2 as many rounds.
    """
    for joint in joints:
        if joint not in chain.joint_names:
            raise UnknownNameError("joint", joint, list(chain.joint_names))
    start = model.qpos0[chain.qpos_adr] if q0 is None else np.asarray(q0, dtype=np.float64)
    plants = joint_plants(model, chain, start, float(model.opt.timestep))
    stages: list[tuple[str, int, float, Callable[[StepResponse], bool]]] = [
        ("kp", 0, 10.0, lambda r: r.peak >= 0.9),
        ("kd", 2, 0.5, lambda r: r.overshoot < 10.0 and _still(r)),
        ("ki", 1, 10.0, lambda r: abs(r.steady_state_error) < 0.01 * abs(size)),
    ]
    inertia = {j: plants[chain.joint_names.index(j)].inertia for j in joints}
    gains = {j: [0.0, 0.0, 0.0] for j in joints}  # kp, ki, kd
    stage = dict.fromkeys(joints, 0)
    tries = dict.fromkeys(joints, 0)
    value = {j: stages[0][2] * inertia[j] for j in joints}
    ahead = dict.fromkeys(joints, 1)  # the next values a joint tries in this round (doubling)
    trials: dict[str, list[TuningTrial]] = {j: [] for j in joints}
    while active := [j for j in joints if stage[j] < len(stages)]:
        sets, owners, values = [], [], []  # a PIDGains, its joint and the value tried, per step
        for j in active:
            k, slot = chain.joint_names.index(j), stages[stage[j]][1]
            v = value[j]
            for _ in range(min(ahead[j], max_trials - tries[j])):
                tried = list(gains[j])
                tried[slot] = v
                kp, ki, kd = (hold.kp.copy(), hold.ki.copy(), hold.kd.copy())
                kp[k], ki[k], kd[k] = tried
                sets.append(PIDGains(kp, ki, kd))
                owners.append(j)
                values.append(v)
                v *= 2.0
        sizes = [size] * len(sets)
        responses = simulate_joint_steps(model, chain, sets, owners, sizes, duration, start, False)
        done: set[str] = set()
        for j, v, r in zip(owners, values, responses, strict=True):
            if j in done:  # its stage ended on an earlier value of this round: not tried
                continue
            name, slot, _, goal = stages[stage[j]]
            gains[j][slot] = v
            ok = bool(goal(r))
            trials[j].append(TuningTrial(name, gains[j][0], gains[j][1], gains[j][2], r, ok))
            tries[j] += 1
            if ok or tries[j] == max_trials:
                stage[j], tries[j], ahead[j] = stage[j] + 1, 0, 1
                if stage[j] < len(stages):
                    value[j] = stages[stage[j]][2] * inertia[j]
                done.add(j)
            else:
                value[j] = v * 2.0
        for j in active:
            if j not in done:
                ahead[j] *= 2
    return trials
