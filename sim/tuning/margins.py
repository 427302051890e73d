"""Robustness of a candidate's per-joint loops: the study's constraints.

Each joint's loop is the linear model :func:`ikservo.controllers.design.loop_model` builds (the
plant sampled at the servo period, the filtered PID, the observer when the candidate has one), at
the first tuning scenario's initial configuration. Three figures per joint, from its frequency
response up to Nyquist:

- the gain margin [dB] and the phase margin [deg] of the loop broken at the plant input, as
  ``ikservo gains design`` predicts them with python-control;
- the compliance [dB]: the peak of the position's response to a torque at the joint,
  |y/τ_d| = |P/(1 + L)| [rad/(N·m)], against the same peak with the default design's gains
  (``[servo.design]``'s pole placement): 0 dB is as stiff as the default, > 0 dB softer.

A candidate is feasible when every joint has at least :attr:`MarginLimits.min_gain_margin_db`
and :attr:`MarginLimits.min_phase_margin_deg` — a textbook's 6 dB and 45° by default — and at
most :attr:`MarginLimits.max_compliance_db` (0 dB: no joint softer than the default design; a
joint that the tuning scenarios barely move would otherwise drift to gains that no scenario
checks, and do worse on one that moves it). The figures go into each trial's user attrs
(``margins``); the samplers that take constraints (TPE, NSGA-II, GP) get them as Optuna's
``constraints_func`` (a value <= 0 is met), and the best trial is chosen among the feasible ones.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ikservo.controllers.design import loop_model, sample_plant
from ikservo.controllers.placement import JointPlant
from ikservo.sim.tuning.settings import Settings
from ikservo.sim.tuning.space import Candidate

Array = npt.NDArray[np.float64]
MARGINS = (
    "margins"  # a trial's user attr: {joint: [gain margin dB, phase margin deg, compliance dB]}
)
MARGIN_COLUMNS = ("gain_margin_db", "phase_margin_deg", "compliance_db")  # top_trials.csv
CAP = 999.0  # a margin python-control finds infinite (no crossover) is stored as this


@dataclass(frozen=True)
class MarginLimits:
    """What a feasible servo has on every joint.

    Attributes:
        min_gain_margin_db: the least gain margin [dB], >= 0.
        min_phase_margin_deg: the least phase margin [deg], 0-90.
        max_compliance_db: the most compliance against the default design [dB].
    """

    min_gain_margin_db: float = Settings.min_gain_margin_db
    min_phase_margin_deg: float = Settings.min_phase_margin_deg
    max_compliance_db: float = Settings.max_compliance_db

    @classmethod
    def of(cls, s: Settings) -> MarginLimits:
        """The limits a run was asked for (checked by :class:`Settings`)."""
        return cls(s.min_gain_margin_db, s.min_phase_margin_deg, s.max_compliance_db)

    def violations(self, margins: dict[str, Sequence[float]]) -> list[float]:
        """Optuna's constraint values, <= 0 each when met.

        [6 dB − the worst gain margin, 45° − the worst phase margin, the worst compliance − 0 dB]
        with the default limits.

        Args:
            margins: per joint, [GM dB, PM deg, compliance dB], as :func:`loop_margins`.
        """
        worst = [f(m[i] for m in margins.values()) for i, f in enumerate((min, min, max))]
        return [
            self.min_gain_margin_db - worst[0],
            self.min_phase_margin_deg - worst[1],
            worst[2] - self.max_compliance_db,
        ]

    def met(self, margins: dict[str, Sequence[float]] | None) -> bool:
        """Whether every joint has the margins (False without margins: a failed trial)."""
        return bool(margins) and all(v <= 0 for v in self.violations(margins or {}))

    def constraints_func(self) -> Any:
        """Optuna's ``constraints_func``: a trial's violations from its ``margins`` user attr.

        A trial without margins (failed before they were stored) counts as infeasible.
        """

        def constraints(trial: Any) -> list[float]:
            margins = trial.user_attrs.get(MARGINS)
            return self.violations(margins) if margins else [CAP, CAP, CAP]

        return constraints


def loop_margins(
    plants: Sequence[JointPlant], c: Candidate, zoh: Sequence[tuple[Array, Array]] | None = None
) -> dict[str, list[float]]:
    """Each joint's [gain margin dB, phase margin deg, compliance dB] with the candidate's servo.

    The gain margin is the least gain change, up or down, that destabilises the loop, in dB
    (these loops are conditionally stable: a gain drop, as a heavier payload gives, can
    destabilise them as a rise can); the phase margin the least over the gain crossovers.
    Both come from the loop's frequency response on a grid up to Nyquist, the loop as
    :func:`ikservo.controllers.design.loop_model` builds it. A test checks them against the closed
    loop's eigenvalues and python-control's ``stability_margins`` (which, on these loops with a
    double pole at z = 1, sometimes takes a phase crossover that is not one). The compliance is
    the peak of |P/(1 + L)| over the grid against the default design's (see the module docstring).

    Args:
        plants: the joints' plants, in chain order.
        c: the candidate (gains of shape (n,), filter, observer).
        zoh: each plant's :func:`~ikservo.controllers.design.sample_plant` (default: computed).

    Returns:
        by joint name, [GM, PM, compliance]; a margin without a crossover is :data:`CAP`.
    """
    g = c.gains
    out = {}
    for j, p in enumerate(plants):
        kp, ki, kd = float(g.kp[j]), float(g.ki[j]), float(g.kd[j])
        z = _unit_circle(p.dt)
        Ad, Bd = zoh[j] if zoh is not None else sample_plant(p)
        if c.observer_hz:
            m = loop_model(p, kp, ki, kd, c.filter_tau, c.observer_hz, (Ad, Bd))
            response, compliance = _response(m.A_L, m.B_L, m.C_L, z), _response(m.A, m.B_d, m.C, z)
        else:
            response, plant = _pid_loop(z, Ad, Bd, p.dt, kp, ki, kd, c.filter_tau)
            compliance = plant / (1 + response)
        peak = float(np.abs(compliance).max())
        stiffness = 20 * math.log10(peak / _default_peak(p)) if np.isfinite(peak) else CAP
        out[p.joint] = [*_margins(response), min(stiffness, CAP)]
    return out


def _response(
    A: Array, B: Array, C: Array, z: npt.NDArray[np.complex128]
) -> npt.NDArray[np.complex128]:
    """C (zI − A)⁻¹ B of a discrete state-space system at the points z, shape (w,)."""
    eye = np.eye(A.shape[0])
    x = np.linalg.solve(z[:, None, None] * eye - A, np.broadcast_to(B, (z.size, *B.shape)))
    out: npt.NDArray[np.complex128] = (C @ x)[:, 0, 0]
    return out


@functools.lru_cache(maxsize=64)
def _default_peak(plant: JointPlant) -> float:
    """The compliance peak [rad/(N·m)] of the default design's gains on this plant."""
    from ikservo.controllers.placement import place_gains
    from ikservo.sim.scenario.schema import default_of
    from ikservo.sim.scenario.tables import DesignSpec

    kp, ki, kd = place_gains(
        plant, default_of(DesignSpec, "bandwidth"), default_of(DesignSpec, "damping")
    )
    L, plant_y = _pid_loop(_unit_circle(plant.dt), *sample_plant(plant), plant.dt, kp, ki, kd, 0.0)
    return float(np.abs(plant_y / (1 + L)).max())


@functools.lru_cache(maxsize=8)
def _unit_circle(dt: float) -> npt.NDArray[np.complex128]:
    """Points z = exp(jω dt), ω from 0.01 rad/s to Nyquist: log-spaced, denser near Nyquist."""
    top = math.pi / dt
    w = np.unique(np.concatenate([np.geomspace(1e-2, top, 1500), np.linspace(0.3, 1, 400) * top]))
    z: npt.NDArray[np.complex128] = np.exp(1j * w * dt)
    z.flags.writeable = False
    return z


def _pid_loop(
    z: npt.NDArray[np.complex128],
    Ad: Array,
    Bd: Array,
    dt: float,
    kp: float,
    ki: float,
    kd: float,
    tau: float,
) -> tuple[npt.NDArray[np.complex128], npt.NDArray[np.complex128]]:
    """(L(z), P(z)): the PID's loop broken at the plant input, and the plant's y/u; (w,) each.

    The servo of :func:`ikservo.controllers.design.loop_model`: u = −K(z) [y, ẏ] with K(z) =
    [kp + ki dt + ki dt/(z − 1), α kd + (1 − α) α kd/(z − 1 + α)], α = dt/(τ + dt); the plant
    [y, ẏ] = (zI − Ad)⁻¹ Bd u. L = K(z) (zI − Ad)⁻¹ Bd.
    """
    alpha = dt / (tau + dt)
    (a, b), (c, d) = Ad
    det = (z - a) * (z - d) - b * c
    y = ((z - d) * Bd[0, 0] + b * Bd[1, 0]) / det
    yd = (c * Bd[0, 0] + (z - a) * Bd[1, 0]) / det
    k_y = kp + ki * dt + ki * dt / (z - 1)
    k_yd = alpha * kd + (1 - alpha) * alpha * kd / (z - 1 + alpha)
    L: npt.NDArray[np.complex128] = k_y * y + k_yd * yd
    return L, y


def _margins(L: npt.NDArray[np.complex128]) -> list[float]:
    """[GM dB, PM deg] from a loop's frequency response up to Nyquist (see :func:`loop_margins`)."""
    mag_db = 20 * np.log10(np.abs(L))
    phase = np.degrees(np.unwrap(np.angle(L)))
    gm = [abs(float(mag_db[-1]))] if L[-1].real < 0 else []  # at Nyquist L is real
    turns = np.floor((phase + 180.0) / 360.0)
    for i in np.flatnonzero(np.diff(turns)):
        edge = 360.0 * max(turns[i], turns[i + 1]) - 180.0
        f = (edge - phase[i]) / (phase[i + 1] - phase[i])
        gm.append(abs(float(mag_db[i] + f * (mag_db[i + 1] - mag_db[i]))))
    pm = []
    for i in np.flatnonzero(np.diff(np.sign(mag_db))):
        f = -mag_db[i] / (mag_db[i + 1] - mag_db[i])
        at = phase[i] + f * (phase[i + 1] - phase[i])
        pm.append(float((at + 360.0) % 360.0 - 180.0))
    return [min([*gm, CAP]), min([*pm, CAP])]
