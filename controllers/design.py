"""Gain design: the predicted loops of gains placed on the model's plants.

The per-joint plant (:mod:`ikservo.controllers.placement`) is sampled with a zero-order hold at the
servo period, the loop includes the filtered PID, and the prediction gives step_info and margins.
The servo (see :mod:`ikservo.controllers.pid`) is u = C_PI(z)(r − y) − C_D(z) ẏ with C_PI = kp +
ki·dt·z/(z − 1) and C_D = kd·α z/(z − (1 − α)) (derivative on measurement, α the filter's); the loop
L (broken at the plant input) and the setpoint response T are built in state space. The gains come
from pole placement (:func:`ikservo.controllers.placement.place_gains`).

:func:`loop_model` builds the matrices with numpy alone (the tuner's stability and margin checks
and its step plot use them: python-control's import costs about 2 s); :func:`loops` wraps them
as python-control systems and :func:`predict` reads step_info and the margins from those.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers.gains import PIDGains
from ikservo.controllers.placement import JointPlant, place_all

if TYPE_CHECKING:
    import control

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
        disturbance_peak: the largest position error after a unit step of torque at the plant
            input [rad/(N·m)] (NaN when unstable): what the observer shrinks.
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
    disturbance_peak: float
    stable: bool


class LoopModel(NamedTuple):
    """One joint's loop in discrete state space at the plant's period (numpy only).

    States: the plant's y, ẏ, the servo's I and D, and with an observer its integral S.

    Attributes:
        A_L: (n, n) the loop broken at the plant input (input u, output −u).
        B_L: (n, 1).
        C_L: (1, n).
        A: (n, n) the closed loop.
        B_r: (n, 1) from the setpoint [rad or m].
        B_d: (n, 1) from a torque disturbance at the plant input [N·m].
        C: (1, n) the position y.
        dt: the period [s].
    """

    A_L: Array
    B_L: Array
    C_L: Array
    A: Array
    B_r: Array
    B_d: Array
    C: Array
    dt: float


def sample_plant(plant: JointPlant) -> tuple[Array, Array]:
    """The plant J ÿ + b ẏ = u sampled with a zero-order hold at its period: (Ad (2, 2), Bd (2, 1)).

    The exact exponential (what python-control's ``sample_system(..., "zoh")`` computes; a test
    checks the two agree), in closed form through φ₁(x) = (1 − e⁻ˣ)/x and φ₂(x) = (x − 1 + e⁻ˣ)/x²,
    x = b dt / J (their series below x = 0.01, where the closed form loses digits).
    """
    dt, J = plant.dt, plant.inertia
    x = plant.damping / J * dt
    if abs(x) < 1e-2:
        phi1 = 1 - x / 2 + x**2 / 6 - x**3 / 24 + x**4 / 120
        phi2 = 0.5 - x / 6 + x**2 / 24 - x**3 / 120 + x**4 / 720
    else:
        phi1 = -math.expm1(-x) / x
        phi2 = (x + math.expm1(-x)) / x**2
    Ad = np.array([[1.0, phi1 * dt], [0.0, math.exp(-x)]])
    Bd = np.array([[phi2 * dt**2 / J], [phi1 * dt / J]])
    return Ad, Bd


def loop_model(
    plant: JointPlant, kp: float, ki: float, kd: float, filter_tau: float = 0.0,
    observer_hz: float = 0.0, zoh: tuple[Array, Array] | None = None,
) -> LoopModel:  # fmt: skip
    """One joint's loop and closed loops, exactly as the compiled tick updates them.

    Built in state space: transfer-function arithmetic would put nearly cancelling poles at
    z = 1 and lose them to round-off. With ``observer_hz`` > 0 the servo runs the momentum
    observer (:mod:`ikservo.controllers.observer`) on the joint's own model: r = K (J ẏ − S),
    S' = S + dt (τ − b ẏ + r), τ = servo − r.

    Args:
        plant: the joint's plant.
        kp: proportional gain [N·m/rad].
        ki: integral gain [N·m/(rad·s)].
        kd: derivative gain [N·m·s/rad].
        filter_tau: the derivative filter's time constant [s].
        observer_hz: the observer's bandwidth [Hz] (0: none).
        zoh: the plant's :func:`sample_plant` when the caller has it.
    """
    dt = plant.dt
    alpha = dt / (filter_tau + dt)
    Ad, Bd = zoh if zoh is not None else sample_plant(plant)
    k_e = kp + ki * dt  # the integral includes the current error
    # servo: u_s = −k_e y − α kd ẏ + I + (1 − α) D + k_e r
    #        I' = I + ki dt (r − y),  D' = (1 − α) D − α kd ẏ
    K_x = np.array([[-k_e, -alpha * kd]])
    K_s = np.array([[1.0, 1.0 - alpha]])
    A_s = np.array([[1.0, 0.0], [0.0, 1.0 - alpha]])
    B_s = np.array([[-ki * dt, 0.0], [0.0, -alpha * kd]])
    b_r = np.array([[ki * dt], [0.0]])
    K_o = 2 * np.pi * observer_hz
    on = observer_hz > 0
    # the observer's residual r_o = C_o x_p − K_o S; the controller's torque u = u_s − r_o
    C_o = np.array([[0.0, K_o * plant.inertia]])
    friction = np.array([[0.0, plant.damping]])
    K_u = np.hstack([K_x - C_o, K_s] + ([np.array([[K_o]])] if on else []))  # u = K_u X + k_e r
    servo_rows = np.hstack([B_s, A_s] + ([np.zeros((2, 1))] if on else []))
    rows = [np.hstack([Ad, np.zeros((2, K_u.shape[1] - 2))]) + Bd @ K_u, servo_rows]
    if on:  # S' = S + dt (u_s − b ẏ)
        u_s = np.hstack([K_x, K_s, [[0.0]]])
        rows.append(dt * (u_s - np.hstack([friction, np.zeros((1, 3))])) + [[0, 0, 0, 0, 1.0]])
    A = np.vstack(rows)
    n = A.shape[0]
    B_r = np.vstack([Bd * k_e, b_r] + ([[[dt * k_e]]] if on else []))
    B_d = np.vstack([Bd, np.zeros((n - 2, 1))])
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    # L: from the plant input u to the controller's output −u, the loop open at u; the observer
    # sees the applied u: S' = S + dt (u − b ẏ + r_o)
    A_L = np.zeros((n, n))
    A_L[:2, :2], A_L[2:4] = Ad, servo_rows
    B_L = np.vstack([Bd, np.zeros((n - 2, 1))])
    if on:
        A_L[4, :2] = (dt * (C_o - friction))[0]
        A_L[4, 4] = 1.0 - dt * K_o
        B_L[4, 0] = dt
    return LoopModel(A_L, B_L, -K_u, A, B_r, B_d, C, dt)


def step_response(A: Array, B: Array, C: Array, ticks: int) -> Array:
    """The discrete system's response to a unit step from rest, y[k] = C x[k], k < ticks: (ticks,).

    What python-control's ``step_response`` gives for a discrete system with D = 0.
    """
    x, b, c = np.zeros(A.shape[0]), B[:, 0], C[0]
    y = np.empty(ticks)
    for k in range(ticks):
        y[k] = c @ x
        x = A @ x + b
    return y


def loops(
    plant: JointPlant, kp: float, ki: float, kd: float, filter_tau: float = 0.0,
    observer_hz: float = 0.0,
) -> tuple[control.StateSpace, control.StateSpace, control.StateSpace]:  # fmt: skip
    """Return (L, T, T_d) of :func:`loop_model` as python-control systems.

    L: the loop broken at the plant input; T: setpoint → position; T_d: a torque disturbance at
    the plant input → position [rad/(N·m)].
    """
    import control

    m = loop_model(plant, kp, ki, kd, filter_tau, observer_hz)
    L = control.ss(m.A_L, m.B_L, m.C_L, 0.0, m.dt)
    return L, control.ss(m.A, m.B_r, m.C, 0.0, m.dt), control.ss(m.A, m.B_d, m.C, 0.0, m.dt)


def predict(
    plant: JointPlant, kp: float, ki: float, kd: float, filter_tau: float = 0.0,
    observer_hz: float = 0.0,
) -> LoopPrediction:  # fmt: skip
    """Return the predicted step_info, margins, disturbance peak and stability of one joint."""
    import control

    L, T, T_d = loops(plant, kp, ki, kd, filter_tau, observer_hz)
    stable = bool(np.all(np.abs(np.linalg.eigvals(np.asarray(T.A))) < 1.0))
    info = control.step_info(T) if stable else {}
    gm, pm, *_ = control.stability_margins(L)
    omega = np.logspace(-2, np.log10(np.pi / plant.dt) - 1e-3, 2000)
    dm, dgm, dpm = control.disk_margins(L, omega)
    nan = float("nan")
    peak = nan
    if stable:
        ticks = np.arange(round(3.0 / plant.dt))  # 3 s: every servo here settles in it
        peak = float(np.abs(control.step_response(T_d, ticks * plant.dt).outputs).max())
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
        peak,
        stable,
    )


def design(
    plants: list[JointPlant],
    bandwidth_hz: npt.ArrayLike,
    damping: npt.ArrayLike,
    filter_tau: float = 0.0,
    observer_hz: float = 0.0,
) -> tuple[PIDGains, list[LoopPrediction]]:
    """Place every joint's gains and predict their loops.

    Args:
        plants: one per joint, from :func:`ikservo.controllers.placement.joint_plants`.
        bandwidth_hz: closed-loop bandwidth per joint (or one for all) [Hz].
        damping: damping ratio ζ per joint (or one for all).
        filter_tau: the servo's derivative filter time constant [s].
        observer_hz: the momentum observer's bandwidth [Hz] (0: none).
    """
    gains = place_all(plants, bandwidth_hz, damping)
    predictions = [
        predict(
            p, float(gains.kp[i]), float(gains.ki[i]), float(gains.kd[i]), filter_tau, observer_hz
        )
        for i, p in enumerate(plants)
    ]
    return gains, predictions
