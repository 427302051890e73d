"""Per-joint plants from the model, and PID gains placed on them (numpy and MuJoCo only).

Plant of joint i at configuration q: J ÿ + b ẏ = τ, with J = M_ii(q) (MuJoCo's mass matrix, which
includes the armature) and b the joint damping.

Pole placement puts the continuous closed loop J s³ + (b + kd) s² + kp s + ki at
(s² + 2ζω s + ω²)(s + pω), ω = 2π·bandwidth:
kp = J ω² (1 + 2ζp), ki = J p ω³, kd = J ω (2ζ + p) − b.

:mod:`ikservo.controllers.design` predicts the resulting loops with python-control; this module does
not import it (python-control, with scipy and matplotlib, takes ~1.7 s to import), so a run whose
gains are placed does not pay for the predictions.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.controllers.gains import PIDGains
from ikservo.ik.chain import Chain
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class JointPlant:
    """The linear model of one joint.

    Attributes:
        joint: the joint's name.
        inertia: effective inertia J = M_ii(q) including armature [kg·m²].
        damping: joint damping b [N·m·s/rad].
        dt: the servo period the plant is sampled at [s].
    """

    joint: str
    inertia: float
    damping: float
    dt: float


def joint_plants(
    model: mujoco.MjModel, chain: Chain, q: npt.ArrayLike, dt: float
) -> list[JointPlant]:
    """Return the plant of every chain joint at configuration q (n,) [rad], sampled at dt [s]."""
    if not dt > 0:
        raise ConfigError(f"servo period must be positive, got {dt}")
    data = mujoco.MjData(model)
    data.qpos[chain.qpos_adr] = np.asarray(q, dtype=np.float64)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return [
        JointPlant(name, float(M[d, d]), float(model.dof_damping[d]), dt)
        for name, d in zip(chain.joint_names, chain.dof_adr, strict=True)
    ]


def place_gains(
    plant: JointPlant, bandwidth_hz: float, damping: float, pole_ratio: float = 1.0
) -> tuple[float, float, float]:
    """Return (kp, ki, kd) placing the closed loop's poles (see the module docstring).

    Raises:
        ConfigError: a non-positive bandwidth, damping or pole ratio, or a bandwidth past a
            tenth of Nyquist.
    """
    if not (bandwidth_hz > 0 and damping > 0 and pole_ratio > 0):
        raise ConfigError("bandwidth, damping and pole ratio must be positive")
    if bandwidth_hz > 0.1 / (2 * plant.dt):
        raise ConfigError(
            f"bandwidth {bandwidth_hz} Hz is too high for a {plant.dt} s servo period "
            f"(at most {0.05 / plant.dt:g} Hz, a tenth of Nyquist)"
        )
    w, J, p = 2 * np.pi * bandwidth_hz, plant.inertia, pole_ratio
    kp = J * w * w * (1 + 2 * damping * p)
    ki = J * p * w**3
    kd = max(J * w * (2 * damping + p) - plant.damping, 0.0)
    return float(kp), float(ki), float(kd)


def place_all(
    plants: list[JointPlant], bandwidth_hz: npt.ArrayLike, damping: npt.ArrayLike
) -> PIDGains:
    """Place every joint's gains (:func:`place_gains`), without the predictions."""
    n = len(plants)
    bw = np.broadcast_to(np.asarray(bandwidth_hz, dtype=np.float64), (n,))
    zeta = np.broadcast_to(np.asarray(damping, dtype=np.float64), (n,))
    gains = [place_gains(p, float(b), float(z)) for p, b, z in zip(plants, bw, zeta, strict=True)]
    kp, ki, kd = (np.array(g) for g in zip(*gains, strict=True))
    return PIDGains(kp, ki, kd)
