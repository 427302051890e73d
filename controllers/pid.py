"""The per-joint discrete PID servo, vectorized over joints and over a batch of simulations.

One update at period dt (the physics timestep or a multiple of it), per joint, parallel form:

    r   ← r_prev + clip(q_des − r_prev, ±slew_rate·dt)  setpoint slew-rate limit
    e   = r − q
    ė   = q̇_ref − q̇          (derivative on measurement; q̇_ref the IK setpoint rate, default 0)
        | (r − r_prev)/dt − q̇  (derivative on error: the setpoint's own difference)
    D   ← D + α (kd ė − D),   α = dt/(τ_f + dt)         optional filter (τ_f = 0: off)
    I   ← I + ki e dt                                     integral in torque units [N·m]
    u   = kp e + I + D + τ_ff,  τ = clip(u, ±τ_max)      τ_max: the actuator's limit

Anti-windup, each using the torque actually applied (τ after saturation):
    none             — I integrates freely;
    clamp            — I ← clip(I, ±i_max), i_max in torque units;
    conditional      — the step's integration is undone when τ is saturated and e pushes further;
    back_calculation — I ← I + (dt/T_t)(τ − u) after the output, T_t the tracking time constant.

The integral includes the current error before the output, as MuJoCo's ``mujoco.pid`` plugin
does, so configured alike (derivative on measurement, clamp, no filter) the two agree (a test
keeps it so).
MuJoCo 4's built-in ``<pid>`` actuator differs in three ways: its force uses the previous step's
integral; it stops integrating at ±imax with imax in integral units (rad·s), not torque units; and
its −kv q̇ term is a velocity bias, which the implicit integrators (implicitfast, implicit)
integrate implicitly — a servo computed outside the step, like this one or the plugin, is explicit.
With the Euler integrator a three-line law with the first two differences reproduces it exactly.
Because I is in torque units, changing ki mid-run leaves the output continuous (bumpless).

The update is compiled in :mod:`ikservo.controllers._servo_kernel` on named records (ServoParams,
ServoState, ServoInput, and ServoTerms for the outputs); :class:`PIDServo` owns them.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
import numpy.typing as npt

from ikservo.controllers import _servo_kernel as kernel
from ikservo.controllers._servo_kernel import ServoInput, ServoParams, ServoState
from ikservo.controllers._servo_kernel import ServoTerms as ServoTerms  # the outputs, public here
from ikservo.controllers.gains import PIDGains, gain_vector
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]


class AntiWindup(StrEnum):
    """How the integral is kept from winding up while the torque saturates."""

    NONE = "none"
    CLAMP = "clamp"
    CONDITIONAL = "conditional"
    BACK_CALCULATION = "back_calculation"


class Derivative(StrEnum):
    """What the D term differentiates."""

    MEASUREMENT = "measurement"
    ERROR = "error"


ANTI_WINDUP_CODES = {
    AntiWindup.NONE: kernel.NONE,
    AntiWindup.CLAMP: kernel.CLAMP,
    AntiWindup.CONDITIONAL: kernel.CONDITIONAL,
    AntiWindup.BACK_CALCULATION: kernel.BACK_CALCULATION,
}


@dataclass(frozen=True, eq=False, init=False)
class ServoConfig:
    """Everything about the servo except its gains, validated on construction.

    Attributes:
        dt: servo period [s], > 0.
        torque_limit: |τ| limit per joint [N·m], shape (n,) (inf for none).
        anti_windup: one of :class:`AntiWindup`.
        integral_limit: |I| limit for ``clamp`` [N·m], shape (n,); default the torque limit.
        tracking_time: T_t for ``back_calculation`` [s], shape (n,); default √(T_i T_d) per joint
            (T_i = kp/ki, T_d = kd/kp), or T_i when kd = 0.
        derivative: one of :class:`Derivative`.
        filter_tau: derivative filter time constant τ_f [s] (0: no filter).
        slew_rate: setpoint slew-rate limit [rad/s], shape (n,) (inf for none).
    """

    dt: float
    torque_limit: Array
    anti_windup: AntiWindup
    integral_limit: Array | None
    tracking_time: Array | None
    derivative: Derivative
    filter_tau: float
    slew_rate: Array | None
    n: int

    def __init__(
        self,
        dt: float,
        torque_limit: npt.ArrayLike,
        anti_windup: AntiWindup | str = AntiWindup.BACK_CALCULATION,
        integral_limit: npt.ArrayLike | None = None,
        tracking_time: npt.ArrayLike | None = None,
        derivative: Derivative | str = Derivative.MEASUREMENT,
        filter_tau: float = 0.0,
        slew_rate: npt.ArrayLike | None = None,
    ) -> None:
        """Store and validate the settings (arrays may be given as sequences)."""
        values = {
            "dt": dt,
            "torque_limit": torque_limit,
            "anti_windup": anti_windup,
            "integral_limit": integral_limit,
            "tracking_time": tracking_time,
            "derivative": derivative,
            "filter_tau": filter_tau,
            "slew_rate": slew_rate,
        }
        for name, value in values.items():
            object.__setattr__(self, name, value)
        self._validate()

    def _validate(self) -> None:
        """Check the period, the shapes and the option names."""
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(f"servo dt must be a positive number of seconds, got {self.dt}")
        if not (math.isfinite(self.filter_tau) and self.filter_tau >= 0):
            raise ConfigError(f"servo filter_tau must be ≥ 0 s, got {self.filter_tau}")
        try:
            object.__setattr__(self, "anti_windup", AntiWindup(self.anti_windup))
        except ValueError:
            allowed = ", ".join(m.value for m in AntiWindup)
            raise ConfigError(f"anti_windup {self.anti_windup!r}: allowed {allowed}") from None
        try:
            object.__setattr__(self, "derivative", Derivative(self.derivative))
        except ValueError:
            allowed = ", ".join(m.value for m in Derivative)
            raise ConfigError(f"derivative {self.derivative!r}: allowed {allowed}") from None
        limit = np.array(self.torque_limit, dtype=np.float64).reshape(-1)
        if np.any(np.isnan(limit)) or np.any(limit <= 0):
            raise ConfigError(f"torque_limit must be > 0 (inf for none), got {limit.tolist()}")
        object.__setattr__(self, "torque_limit", limit)
        n = limit.shape[0]
        object.__setattr__(self, "n", n)
        for name in ("integral_limit", "tracking_time", "slew_rate"):
            value = getattr(self, name)
            if value is not None:
                arr = np.array(value, dtype=np.float64).reshape(-1)
                arr = np.full(n, arr[0]) if arr.shape == (1,) else arr
                if arr.shape != (n,) or np.any(np.isnan(arr)) or np.any(arr <= 0):
                    raise ConfigError(f"{name} must be {n} values > 0, got {arr.tolist()}")
                object.__setattr__(self, name, arr)


def servo_default(name: str) -> Any:
    """The default of a :class:`ServoConfig` argument, declared once: in its signature.

    A scenario's ``[servo]`` keys (:mod:`ikservo.sim.scenario.tables`) read theirs here.

    Raises:
        KeyError: ServoConfig takes no such argument.
    """
    return inspect.signature(ServoConfig.__init__).parameters[name].default


def _as_input(x: npt.ArrayLike, shape: tuple[int, int]) -> Array:
    """Return x as contiguous float64 with B·n elements: (B, n), or (n,) for every simulation."""
    arr = np.ascontiguousarray(x, dtype=np.float64)
    if arr.size == shape[0] * shape[1]:
        return arr.reshape(shape)
    if arr.size == shape[1]:
        return np.broadcast_to(arr.reshape(-1), shape)
    raise ConfigError(f"servo input has shape {arr.shape}, expected {shape} or ({shape[1]},)")


class PIDServo:
    """The servo's state for a batch of B simulations of an n-joint arm.

    Fast path: write the inputs into :attr:`inputs` (q_des, q, q̇, q̇_ref, τ_ff; each (B, n)) and
    call :meth:`step`; :meth:`update` does the copying for you. The last update's torque and its
    terms are in :attr:`out`.

    Args:
        gains: the gains; a (B, n) batch of per-simulation gains is set with :meth:`set_gains`.
        config: period, limits and options.
        batch: number of simulations B.
    """

    def __init__(self, gains: PIDGains, config: ServoConfig, batch: int = 1) -> None:
        """Allocate the state for ``batch`` simulations; the integral starts at zero."""
        if gains.n != config.n:
            raise ConfigError(f"gains are for {gains.n} joints, the servo for {config.n}")
        if batch < 1:
            raise ConfigError(f"batch must be ≥ 1, got {batch}")
        self.config = config
        self.batch, self.n = batch, config.n
        shape = (batch, config.n)
        self.params = ServoParams(*(np.zeros(shape) for _ in ServoParams._fields))
        self.state = ServoState(*(np.zeros(shape) for _ in ServoState._fields))
        self.inputs = ServoInput(*(np.zeros(shape) for _ in ServoInput._fields))
        self.out = ServoTerms(*(np.zeros(shape) for _ in ServoTerms._fields))
        self.anti_windup_code = ANTI_WINDUP_CODES[config.anti_windup]
        self.on_error = config.derivative is Derivative.ERROR
        self._primed = False
        self._shape = shape
        self._zero = np.zeros(shape)
        c, p = config, self.params
        p.tau_max[:] = c.torque_limit
        p.i_max[:] = c.torque_limit if c.integral_limit is None else c.integral_limit
        p.slew_dt[:] = np.inf if c.slew_rate is None else c.slew_rate * c.dt
        p.alpha[:] = c.dt / (c.filter_tau + c.dt)
        p.inv_dt[:] = 1.0 / c.dt
        self.set_gains(gains)

    def set_gains(self, gains: PIDGains | tuple[Array, Array, Array]) -> None:
        """Change the gains now, bumplessly (the integral is in torque units and is kept).

        Args:
            gains: a :class:`PIDGains` for every simulation, or (kp, ki, kd) arrays of shape
                (B, n) for per-simulation gains (validated like PIDGains).
        """
        if isinstance(gains, PIDGains):
            kp, ki, kd = gains.kp, gains.ki, gains.kd
        else:
            kp, ki, kd = (
                np.stack([gain_vector(k, row, self.n) for row in np.atleast_2d(g)])
                for k, g in zip(("kp", "ki", "kd"), gains, strict=True)
            )
        c, p, shape = self.config, self.params, self._shape
        kp, ki, kd = (np.broadcast_to(g, shape) for g in (kp, ki, kd))
        p.kp[:], p.ki_dt[:], p.kd[:] = kp, ki * c.dt, kd
        if c.tracking_time is not None:
            tt = np.broadcast_to(c.tracking_time, shape)
        else:  # √(T_i T_d), or T_i without a D term; no correction without an I term
            ti = np.divide(kp, ki, out=np.full(shape, np.inf), where=ki > 0)
            td = np.divide(kd, kp, out=np.zeros(shape), where=kp > 0)
            with np.errstate(invalid="ignore"):  # inf·0 where there is no D term
                tt = np.where(td > 0, np.sqrt(ti * td), ti)
        p.dt_tt[:] = np.divide(c.dt, tt, out=np.zeros(shape), where=np.isfinite(tt))

    def set_filter(self, filter_tau: npt.ArrayLike) -> None:
        """Set the derivative filter's time constant τ_f [s], a scalar or one per simulation (B,).

        Raises:
            ConfigError: a value that is negative or not finite.
        """
        tau = np.asarray(filter_tau, dtype=np.float64)
        if tau.ndim > 1 or (tau.ndim == 1 and tau.shape[0] != self.batch):
            raise ConfigError(f"filter_tau: give 1 value or {self.batch}, got shape {tau.shape}")
        if not (np.all(np.isfinite(tau)) and np.all(tau >= 0)):
            raise ConfigError(f"filter_tau must be >= 0 s, got {tau.tolist()}")
        dt = self.config.dt
        self.params.alpha[:] = (
            (dt / (np.atleast_1d(tau) + dt))[:, None] if tau.ndim else dt / (tau + dt)
        )

    @property
    def gains(self) -> tuple[Array, Array, Array]:
        """Current (kp, ki, kd), each (B, n)."""
        p = self.params
        return p.kp.copy(), p.ki_dt / self.config.dt, p.kd.copy()

    def reset(self, q_des: npt.ArrayLike | None = None, rows: npt.ArrayLike | None = None) -> None:
        """Zero the integral and the filter; the slew limiter restarts from q_des.

        Args:
            q_des: (B, n), (R, n) with ``rows``, or (n,) [rad]; None: from the first update's.
            rows: reset only these servos (indices (R,); the others run on); needs ``q_des``.
        """
        at = slice(None) if rows is None else np.asarray(rows, dtype=np.int64)
        if rows is not None and q_des is None:
            raise ConfigError("PIDServo.reset: a reset of some rows needs their q_des")
        self.state.integral[at] = 0.0
        self.state.d_filtered[at] = 0.0
        if q_des is None:
            self._primed = False
        else:
            self.state.setpoint[at] = q_des
            self._primed = self._primed or rows is None

    def step(self) -> Array:
        """Run one update on :attr:`inputs`; return τ, shape (B, n) (a view of :attr:`out`)."""
        self._prime(self.inputs.q_des)
        kernel.update(
            self.params, self.state, self.inputs, self.out, self.anti_windup_code, self.on_error
        )
        return self.out.tau

    def update(
        self,
        q_des: npt.ArrayLike,
        q: npt.ArrayLike,
        qd: npt.ArrayLike,
        qd_ref: npt.ArrayLike | None = None,
        tau_ff: npt.ArrayLike | None = None,
    ) -> Array:
        """Run one update on these inputs (each (B, n), or (n,) for B = 1); return τ (B, n).

        Args:
            q_des: position setpoints [rad].
            q: measured positions [rad].
            qd: measured velocities [rad/s] (the simulator's, not a difference).
            qd_ref: setpoint rates from IK [rad/s]; default 0.
            tau_ff: feedforward torques [N·m]; default 0.
        """
        x = self.inputs
        x.q_des[:] = _as_input(q_des, self._shape)
        x.q[:] = _as_input(q, self._shape)
        x.qd[:] = _as_input(qd, self._shape)
        x.qd_ref[:] = self._zero if qd_ref is None else _as_input(qd_ref, self._shape)
        x.tau_ff[:] = self._zero if tau_ff is None else _as_input(tau_ff, self._shape)
        return self.step()

    def _prime(self, q_des: Array) -> None:
        """Start the slew limiter at the first setpoint."""
        if not self._primed:
            self.state.setpoint[:] = q_des.reshape(self.batch, self.n)
            self._primed = True

    def terms(self) -> dict[str, Array]:
        """The last update's terms by name, each (B, n): tau, p, i, d, ff, saturated."""
        return {k: v.copy() for k, v in self.out._asdict().items()}
