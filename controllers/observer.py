"""A generalized-momentum disturbance observer for the servo (De Luca & Mattone, ICRA 2005).

The arm's dynamics with an unmodelled joint torque τ_ext (a payload the controller does not know,
a push, friction) are M(q) q̈ + c(q, q̇) = τ + τ_pass + τ_ext, with c the bias (Coriolis,
centrifugal, gravity) and τ_pass MuJoCo's passive forces (joint damping, springs). The momentum
p = M(q) q̇ obeys ṗ = τ + τ_pass − c + Ṁ q̇ + τ_ext, so the residual

    r = K_O (p(t) − p(0) − ∫ (τ + τ_pass − c + Ṁ q̇ + r) ds)

obeys ṙ = K_O (τ_ext − r): a first-order low-pass estimate of τ_ext with pole K_O = 2π·bandwidth,
from τ, q and q̇ alone (no q̈). Every model term comes from the controller's **nominal** model
(never the plant's), at the measured state (a planned run expands it there from the desired
state's: :mod:`ikservo.controllers.nominal_track`). The servo adds the compensation τ̂ = −r,
bounded per joint, to its feedforward: τ = PID + τ_ff + τ̂ (so the anti-windup sees the total).

Discrete form, at servo tick k with period h (:func:`ikservo.sim.loop._tick_observer.observe`):

    p_k = M_k q̇_k,     Ṁ q̇ h ≈ M_k q̇_{k−1} − p_{k−1}   (two ``mj_mulM`` products, no dense M)
    S_k = S_{k−1} + h (τ_{k−1} + τ_pass,k−1 − c_{k−1} + r_{k−1}) + (M_k q̇_{k−1} − p_{k−1})
    r_k = K_O (p_k − S_k),   S_0 = p_0 (r_0 = 0)

τ_{k−1} is the torque applied over the last period (after saturation). The loop is stable for
K_O h < 1; :func:`observer_gain` refuses a bandwidth past half of that.

**The velocity in p.** Below its bandwidth the observer takes a velocity error for a disturbance
and compensates it: with a noisy q̇ sensor the arm is driven by M·(d/dt)n_q̇ and follows the
noise (with the shipped noise, 1e-3 rad/s, the error grew 23 % at 20 Hz). So p uses a
complementary estimate of q̇: below a crossover ω_x the position's difference, above it the
measured velocity,

    v̂ = ω_x/(s + ω_x) · s q  +  s/(s + ω_x) · q̇_meas,

whose two weights add to one, so a noise-free signal passes unchanged (no lag: the observer's
estimate of τ_ext is the same), while each sensor's noise is kept where it is the smaller. White
noise of standard deviations σ_q and σ_q̇ at the same rate has equal density in s·q and q̇ at
ω = σ_q̇/σ_q: the default crossover (:func:`velocity_crossover`, from the scenario's declared
sensor noise; none declared: the measured q̇ alone). Discrete (backward Euler, a = ω_x h; exact
for a constant velocity):

    v̂_k = (ω_x (q_k − q_{k−1}) + q̇_k − q̇_{k−1} + v̂_{k−1}) / (1 + a),    v̂_0 = q̇_0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]

KINDS = ("none", "momentum")
LIMIT_FRACTION = 0.5  # default bound on |τ̂|: this share of each joint's torque limit
MAX_GAIN_DT = 0.5  # K_O·h at most this (the discrete filter's pole stays well inside the circle)


@dataclass(frozen=True)
class ObserverConfig:
    """The disturbance observer of a servo.

    Attributes:
        kind: ``"none"`` (no observer) or ``"momentum"``.
        bandwidth: the observer's first-order pole [Hz], > 0.
        limit: bound on |τ̂| per joint [N·m], shape (n,); None: ``LIMIT_FRACTION`` of each
            joint's torque limit.
        velocity_crossover: the crossover of the velocity estimate [Hz], >= 0 (0: the measured
            velocity alone); None: from the sensor noise (:func:`velocity_crossover`).
    """

    kind: str = "none"
    bandwidth: float = 20.0
    limit: tuple[float, ...] | None = None
    velocity_crossover: float | None = None

    def __post_init__(self) -> None:
        """Check the kind, the bandwidth, the limit and the velocity crossover."""
        if self.kind not in KINDS:
            raise ConfigError(f"observer type {self.kind!r}: allowed {', '.join(KINDS)}")
        if not (math.isfinite(self.bandwidth) and self.bandwidth > 0):
            raise ConfigError(f"observer bandwidth must be > 0 Hz, got {self.bandwidth}")
        if self.limit is not None and not all(math.isfinite(x) and x >= 0 for x in self.limit):
            raise ConfigError(f"observer limit must be finite and >= 0 N·m, got {self.limit}")
        crossover = self.velocity_crossover
        if crossover is not None and not (math.isfinite(crossover) and crossover >= 0):
            raise ConfigError(f"observer velocity_crossover must be >= 0 Hz, got {crossover}")

    @property
    def on(self) -> bool:
        """Whether the servo runs an observer."""
        return self.kind != "none"


def observer_gain(bandwidth: float | Array, dt: float, off: bool = False) -> Array:
    """The observer gain K_O = 2π·bandwidth [1/s], checked against the servo period.

    Args:
        bandwidth: the pole [Hz], a scalar or one per simulation (N,).
        dt: servo period [s].
        off: also allow 0 (K_O = 0: the observer's estimate stays 0, as without one).

    Raises:
        ConfigError: a bandwidth with K_O·dt > ``MAX_GAIN_DT`` (the discrete observer would ring
            or diverge), or not > 0.
    """
    hz = np.atleast_1d(np.asarray(bandwidth, dtype=np.float64))
    top = MAX_GAIN_DT / (2 * math.pi * dt)
    bad = ~(np.isfinite(hz) & ((hz > 0) | (off & (hz == 0))) & (hz <= top))
    if np.any(bad):
        raise ConfigError(
            f"observer bandwidth {hz[bad][0]:g} Hz: allowed > 0 and <= {top:.3g} Hz at a servo "
            f"period of {dt:g} s (2π·bandwidth·dt <= {MAX_GAIN_DT})"
        )
    return 2 * math.pi * hz


def observer_limit(config: ObserverConfig, tau_max: Array) -> Array:
    """The bound on |τ̂| per joint [N·m], shape (n,), from the torque limits ``tau_max`` (n,)."""
    if config.limit is None:
        return LIMIT_FRACTION * np.asarray(tau_max, dtype=np.float64)
    limit = np.asarray(config.limit, dtype=np.float64)
    if limit.shape != np.shape(tau_max):
        raise ConfigError(f"observer limit: give {np.size(tau_max)} values, got {limit.size}")
    return limit


def velocity_crossover(
    config: ObserverConfig, noise: Sequence[tuple[float, float]], dt: float
) -> float:
    """The crossover of the observer's velocity estimate [Hz]; 0: the measured velocity alone.

    The configured one, or where the sensors' noise densities cross: σ_q̇ / (2π σ_q), over the
    noise sources' root-sum-square standard deviations (no velocity noise: 0; no position noise:
    the top). At most the Nyquist frequency of the servo, 1/(2h).

    Args:
        config: the observer.
        noise: (position std [rad], velocity std [rad/s]) of each sensor-noise source.
        dt: servo period h [s].

    Raises:
        ConfigError: a configured crossover above 1/(2h).
    """
    top = 0.5 / dt
    if config.velocity_crossover is not None:
        if config.velocity_crossover > top:
            raise ConfigError(
                f"observer velocity_crossover {config.velocity_crossover:g} Hz: allowed 0 to "
                f"{top:g} Hz (the Nyquist frequency of a servo period of {dt:g} s)"
            )
        return config.velocity_crossover
    position = math.sqrt(sum(q * q for q, _ in noise))
    velocity = math.sqrt(sum(v * v for _, v in noise))
    if velocity == 0:
        return 0.0
    return top if position == 0 else min(velocity / (2 * math.pi * position), top)
