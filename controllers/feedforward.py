"""Torque feedforward from MuJoCo: bias (gravity, Coriolis) compensation and inverse dynamics.

Each part is switchable (:class:`FeedforwardConfig`):
- ``bias``: qfrc_bias = c(q, q̇) + g(q) at the measured state (``"measured"``), at the desired
  state (``"desired"``), or not at all (``"off"``);
- ``inverse_dynamics``: mj_inverse at (q_des, q̇_des, q̈_des), which is M(q_d) q̈_d + bias(q_d, q̇_d)
  minus the passive (damping) forces; with ``bias="measured"`` its bias part is taken at the
  measured state instead.
Everything runs on a scratch MjData per simulation, so the simulation's own data is untouched.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from models.errors import ConfigError

Array = npt.NDArray[np.float64]
BIAS_MODES = ("off", "measured", "desired")


@dataclass(frozen=True)
class FeedforwardConfig:
    """Which feedforward terms are on.

    Attributes:
        bias: ``"off"``, ``"measured"`` or ``"desired"``.
        inverse_dynamics: add mj_inverse at the desired state.
    """

    bias: str = "off"
    inverse_dynamics: bool = False

    def __post_init__(self) -> None:
        """Check the bias mode."""
        if self.bias not in BIAS_MODES:
            raise ConfigError(f"feedforward bias {self.bias!r}: allowed {', '.join(BIAS_MODES)}")


class Feedforward:
    """Computes τ_ff for the chain's joints on scratch data.

    Args:
        model: the MuJoCo model.
        qpos_adr: qpos indices of the chain's joints, shape (n,).
        dof_adr: dof indices of the chain's joints, shape (n,).
        config: which terms are on.
        batch: number of simulations B.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        qpos_adr: npt.ArrayLike,
        dof_adr: npt.ArrayLike,
        config: FeedforwardConfig,
        batch: int = 1,
    ) -> None:
        """Allocate one scratch MjData per simulation."""
        self.model, self.config = model, config
        self.qpos_adr = np.asarray(qpos_adr)
        self.dof_adr = np.asarray(dof_adr)
        self._data = [mujoco.MjData(model) for _ in range(batch)]
        self.tau = np.zeros((batch, len(self.dof_adr)))

    def _bias(self, d: mujoco.MjData, q: Array, qd: Array) -> Array:
        d.qpos[self.qpos_adr], d.qvel[self.dof_adr] = q, qd
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_fwdVelocity(self.model, d)
        return np.asarray(d.qfrc_bias[self.dof_adr])

    def compute(
        self,
        q: npt.ArrayLike,
        qd: npt.ArrayLike,
        q_des: npt.ArrayLike,
        qd_des: npt.ArrayLike,
        qdd_des: npt.ArrayLike,
    ) -> Array:
        """Return τ_ff, shape (B, n) [N·m], for measured (q, q̇) and desired (q, q̇, q̈), each (B, n).

        Other joints of the model (and a payload's free joints) keep the scratch data's values.
        """
        c, m = self.config, self.model
        args = [np.atleast_2d(np.asarray(x, dtype=np.float64)) for x in (q, qd, q_des, qd_des)]
        acc = np.atleast_2d(np.asarray(qdd_des, dtype=np.float64))
        for b, d in enumerate(self._data):
            qb, qdb, qdesb, qddesb = (x[b] for x in args)
            tau = np.zeros(len(self.dof_adr))
            if c.inverse_dynamics:
                d.qpos[self.qpos_adr], d.qvel[self.dof_adr] = qdesb, qddesb
                d.qacc[:] = 0.0
                d.qacc[self.dof_adr] = acc[b]
                mujoco.mj_inverse(m, d)
                tau += d.qfrc_inverse[self.dof_adr]
                if c.bias == "measured":
                    tau += self._bias(d, qb, qdb) - self._bias(d, qdesb, qddesb)
            elif c.bias == "measured":
                tau += self._bias(d, qb, qdb)
            elif c.bias == "desired":
                tau += self._bias(d, qdesb, qddesb)
            self.tau[b] = tau
        return self.tau

    def setpoint_part(self, q_des: Array, qd_des: Array, qdd_des: Array) -> Array:
        """The feedforward that depends on the setpoints only, for K samples (K, n) each.

        One mj_inverse per sample gives τ_id(q_d, q̇_d, q̈_d) and the bias b(q_d, q̇_d) together.
        With ``bias="measured"`` the bias part is excluded: it is added online from the measured
        state (by :meth:`compute`, or by a caller that batches it).

        Returns:
            τ_ff, shape (K, n) [N·m].
        """
        c, m = self.config, self.model
        out = np.zeros((q_des.shape[0], len(self.dof_adr)))
        if not c.inverse_dynamics and c.bias != "desired":
            return out
        d, qpos, dof = self._data[0], self.qpos_adr, self.dof_adr
        d.qacc[:] = 0.0
        for k in range(q_des.shape[0]):
            d.qpos[qpos], d.qvel[dof], d.qacc[dof] = q_des[k], qd_des[k], qdd_des[k]
            mujoco.mj_inverse(m, d)
            if not c.inverse_dynamics:
                out[k] = d.qfrc_bias[dof]
            elif c.bias == "desired":
                out[k] = d.qfrc_inverse[dof]
            else:
                out[k] = d.qfrc_inverse[dof] - d.qfrc_bias[dof]
        return out
