"""Gain design with python-control: the predicted loops of gains placed on the model's plants.

The per-joint plant (:mod:`ikservo.controllers.placement`) is sampled with a zero-order hold at the
servo period, the loop includes the filtered PID, and the prediction gives step_info and margins.
The servo (see :mod:`ikservo.controllers.pid`) is u = C_PI(z)(r − y) − C_D(z) ẏ with C_PI = kp +
ki·dt·z/(z − 1) and C_D = kd·α z/(z − (1 − α)) (derivative on measurement, α the filter's); the loop
L (broken at the plant input) and the setpoint response T are built in state space. The gains come
from pole placement (:func:`ikservo.controllers.placement.place_gains`).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import numpy.typing as npt

from ikservo.controllers.gains import PIDGains
from ikservo.controllers.placement import JointPlant, place_all

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class LoopPrediction:
    """What the linear model predicts for one joint (names as python-control's step_info).

    Attributes:
        joint: the joint's name.
        kp: proportional gain [N·m/rad].
        ki: integral gain [N·m/(rad·s)].
        kd: derivative gain [N·m·s/rad].
        rise_time: 10-90 % rise time [s].
        settling_time: 2 % settling time [s].
        overshoot: overshoot [%].
        gain_margin: gain margin (ratio; inf when the phase never crosses −180°).
        phase_margin: phase margin [deg].
        disk_margin: balanced disk margin α.
        disk_gain_margin: disk-based gain margin (ratio).
        disk_phase_margin: disk-based phase margin [deg].
        stable: all closed-loop poles inside the unit circle.
    """

    joint: str
    kp: float
    ki: float
    kd: float
    rise_time: float
    settling_time: float
    overshoot: float
    gain_margin: float
    phase_margin: float
    disk_margin: float
    disk_gain_margin: float
    disk_phase_margin: float
    stable: bool


def loops(
    plant: JointPlant, kp: float, ki: float, kd: float, filter_tau: float = 0.0
) -> tuple[control.StateSpace, control.StateSpace]:
    """Return (L, T): the loop broken at the plant input, and the setpoint-to-position loop.

    Both are built in state space (states: the plant's y, ẏ, then the servo's I and D), exactly as
    :func:`ikservo.controllers.pid.servo_kernel` updates them: transfer-function arithmetic would
    put nearly cancelling poles at z = 1 and lose them to round-off.
    """
    dt = plant.dt
    alpha = dt / (filter_tau + dt)
    A_c = [[0.0, 1.0], [0.0, -plant.damping / plant.inertia]]
    continuous = control.ss(A_c, [[0.0], [1.0 / plant.inertia]], np.eye(2), np.zeros((2, 1)))
    sys_d = control.sample_system(continuous, dt, method="zoh")
    Ad, Bd = np.asarray(sys_d.A), np.asarray(sys_d.B)
    k_e = kp + ki * dt  # the integral includes the current error
    # servo: u = −k_e y − α kd ẏ + I + (1 − α) D + k_e r
    #        I' = I + ki dt (r − y),  D' = (1 − α) D − α kd ẏ
    K_x = np.array([[-k_e, -alpha * kd]])
    K_s = np.array([[1.0, 1.0 - alpha]])
    A_s = np.array([[1.0, 0.0], [0.0, 1.0 - alpha]])
    B_s = np.array([[-ki * dt, 0.0], [0.0, -alpha * kd]])
    A = np.block([[Ad + Bd @ K_x, Bd @ K_s], [B_s, A_s]])
    B = np.vstack([Bd * k_e, [[ki * dt], [0.0]]])
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    T = control.ss(A, B, C, 0.0, dt)
    # L: from the plant input u to the servo's output −u, the loop open at u
    A_L = np.block([[Ad, np.zeros((2, 2))], [B_s, A_s]])
    B_L = np.vstack([Bd, np.zeros((2, 1))])
    C_L = -np.hstack([K_x, K_s])
    L = control.ss(A_L, B_L, C_L, 0.0, dt)
    return L, T


def predict(
    plant: JointPlant, kp: float, ki: float, kd: float, filter_tau: float = 0.0
) -> LoopPrediction:
    """Return the predicted step_info, margins and stability of one joint's loop."""
    L, T = loops(plant, kp, ki, kd, filter_tau)
    stable = bool(np.all(np.abs(np.linalg.eigvals(np.asarray(T.A))) < 1.0))
    info = control.step_info(T) if stable else {}
    gm, pm, *_ = control.stability_margins(L)
    omega = np.logspace(-2, np.log10(np.pi / plant.dt) - 1e-3, 2000)
    dm, dgm, dpm = control.disk_margins(L, omega)
    nan = float("nan")
    return LoopPrediction(
        plant.joint,
        kp,
        ki,
        kd,
        float(info.get("RiseTime", nan)),
        float(info.get("SettlingTime", nan)),
        float(info.get("Overshoot", nan)),
        float(gm),
        float(pm),
        float(dm),
        float(dgm),
        float(dpm),
        stable,
    )


def design(
    plants: list[JointPlant],
    bandwidth_hz: npt.ArrayLike,
    damping: npt.ArrayLike,
    filter_tau: float = 0.0,
) -> tuple[PIDGains, list[LoopPrediction]]:
    """Place every joint's gains and predict their loops.

    Args:
        plants: one per joint, from :func:`ikservo.controllers.placement.joint_plants`.
        bandwidth_hz: closed-loop bandwidth per joint (or one for all) [Hz].
        damping: damping ratio ζ per joint (or one for all).
        filter_tau: the servo's derivative filter time constant [s].
    """
    gains = place_all(plants, bandwidth_hz, damping)
    predictions = [
        predict(p, float(gains.kp[i]), float(gains.ki[i]), float(gains.kd[i]), filter_tau)
        for i, p in enumerate(plants)
    ]
    return gains, predictions
