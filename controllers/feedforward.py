"""Torque feedforward from MuJoCo: inertial (inverse-dynamics) and bias (gravity, Coriolis) parts.

``mj_inverse`` at the desired state (q_d, q̇_d, q̈_d) gives, in one call, both parts:

    τ_inverse = M(q_d) q̈_d + b(q_d, q̇_d) − τ_passive(q_d, q̇_d),   b = qfrc_bias = c + g,

so the inertial part is τ_inverse − b(q_d, q̇_d). The two switches of :class:`FeedforwardConfig`
pick the parts, the same way whether the feedforward is planned or computed online:

==================  =======================  ==========================================
inverse_dynamics    bias                     τ_ff
==================  =======================  ==========================================
true                ``desired``              τ_inverse (the whole inverse dynamics)
true                ``measured``             τ_inverse − b(q_d, q̇_d) + b(q, q̇)
true                ``off``                  τ_inverse − b(q_d, q̇_d) (inertial part only)
false               ``desired``              b(q_d, q̇_d)
false               ``measured``             b(q, q̇)
false               ``off``                  0
==================  =======================  ==========================================

The setpoint part (everything but b(q, q̇)) depends on the setpoints only and is planned
(:meth:`Feedforward.setpoint_part`); b(q, q̇) at the measured state is added online, by the closed
loop or by :meth:`Feedforward.compute`, as ``setpoint part + b(q, q̇)``. Everything runs on
scratch data, so a simulation's own data is untouched.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import FUNCTIONS, inverse_rows, scratch
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
BIAS_MODES = ("off", "measured", "desired")


@dataclass(frozen=True)
class FeedforwardConfig:
    """Which feedforward terms are on.

    Attributes:
        bias: ``"off"``, ``"measured"`` or ``"desired"``.
        inverse_dynamics: add the inertial part of mj_inverse at the desired state.
    """

    bias: str = "off"
    inverse_dynamics: bool = False

    def __post_init__(self) -> None:
        """Check the bias mode."""
        if self.bias not in BIAS_MODES:
            raise ConfigError(f"feedforward bias {self.bias!r}: allowed {', '.join(BIAS_MODES)}")


def combine(config: FeedforwardConfig, tau_inverse: Array, tau_bias: Array) -> Array:
    """The setpoint part of τ_ff from mj_inverse's two outputs at the desired state (table above).

    Args:
        config: which parts are on.
        tau_inverse: qfrc_inverse at (q_d, q̇_d, q̈_d), shape (K, n) [N·m].
        tau_bias: qfrc_bias at (q_d, q̇_d), shape (K, n) [N·m].
    """
    if config.inverse_dynamics:
        return tau_inverse.copy() if config.bias == "desired" else tau_inverse - tau_bias
    return tau_bias.copy() if config.bias == "desired" else np.zeros_like(tau_bias)


class Feedforward:
    """Computes τ_ff for the chain's joints on scratch data.

    Args:
        model: the controller's MuJoCo model.
        qpos_adr: qpos indices of the chain's joints, shape (n,).
        dof_adr: dof indices of the chain's joints, shape (n,).
        config: which terms are on.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        qpos_adr: npt.ArrayLike,
        dof_adr: npt.ArrayLike,
        config: FeedforwardConfig,
    ) -> None:
        """Allocate the scratch data."""
        self.model, self.config = model, config
        self.qpos_adr = np.asarray(qpos_adr, dtype=np.int64)
        self.dof_adr = np.asarray(dof_adr, dtype=np.int64)
        self._data = mujoco.MjData(model)
        self._scratch = scratch(model, self._data)

    def inverse_dynamics(self, q: Array, qd: Array, qdd: Array) -> tuple[Array, Array]:
        """Return (qfrc_inverse, qfrc_bias) at K desired states (q, q̇, q̈), (K, n) each [N·m].

        One compiled loop of mj_inverse calls; the model's other joints keep the scratch data's
        values (its qpos0).
        """
        q, qd, qdd = (
            np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64) for x in (q, qd, qdd)
        )
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
            raise ConfigError("feedforward: the desired states must be finite")
        tau_inverse, tau_bias = np.empty_like(q), np.empty_like(q)
        inverse_rows(
            FUNCTIONS.inverse, self._scratch, self.qpos_adr, self.dof_adr, q, qd, qdd,
            tau_inverse, tau_bias,
        )  # fmt: skip
        return tau_inverse, tau_bias

    def setpoint_part(self, q_des: Array, qd_des: Array, qdd_des: Array) -> Array:
        """The feedforward that depends on the setpoints only, for K samples (K, n) each.

        Returns:
            τ_ff without the measured-state bias, shape (K, n) [N·m].
        """
        c = self.config
        if not c.inverse_dynamics and c.bias != "desired":
            return np.zeros((np.atleast_2d(q_des).shape[0], self.dof_adr.size))
        return combine(c, *self.inverse_dynamics(q_des, qd_des, qdd_des))

    def bias(self, q: Array, qd: Array) -> Array:
        """qfrc_bias b(q, q̇) = c + g at K states (K, n) each [N·m] (mj_inverse at rest)."""
        return self.inverse_dynamics(q, qd, np.zeros_like(np.atleast_2d(q)))[1]

    def compute(
        self,
        q: npt.ArrayLike,
        qd: npt.ArrayLike,
        q_des: npt.ArrayLike,
        qd_des: npt.ArrayLike,
        qdd_des: npt.ArrayLike,
    ) -> Array:
        """Return τ_ff, shape (B, n) [N·m], for measured (q, q̇) and desired (q, q̇, q̈), each (B, n).

        The setpoint part plus, with ``bias="measured"``, b(q, q̇): what the closed loop applies.
        """
        rows = [np.atleast_2d(np.asarray(x, dtype=np.float64)) for x in (q, qd, q_des, qd_des)]
        acc = np.atleast_2d(np.asarray(qdd_des, dtype=np.float64))
        part = self.setpoint_part(rows[2], rows[3], acc)
        if self.config.bias == "measured":
            return part + self.bias(rows[0], rows[1])
        return part
