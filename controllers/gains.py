"""PID gains as a frozen, validated record, and the joints' torque limits read from the model.

Gains are per joint, in the parallel form τ = kp e + ki ∫e dt + kd ė: kp [N·m/rad], ki
[N·m/(rad·s)], kd [N·m·s/rad] for hinges (N/m, N/(m·s), N·s/m for slides).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]


def gain_vector(name: str, value: npt.ArrayLike, n: int | None) -> Array:
    """Return value as n finite numbers ≥ 0 (a scalar is broadcast), read-only.

    Raises:
        ConfigError: naming ``name``, when the value is not that.
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected numbers, got {value!r}") from None
    if arr.ndim == 0 and n is not None:
        arr = np.full(n, float(arr))
    if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
        want = f"{n} values (one per joint)" if n is not None else "a list of numbers"
        raise ConfigError(f"{name}: expected {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: every value must be finite, got {arr.tolist()}")
    if np.any(arr < 0):
        raise ConfigError(f"{name}: gains must be ≥ 0, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class PIDGains:
    """Per-joint parallel-form gains, shape (n,) each, all finite and ≥ 0.

    Attributes:
        kp: proportional gains [N·m/rad].
        ki: integral gains [N·m/(rad·s)].
        kd: derivative gains [N·m·s/rad].
    """

    kp: Array
    ki: Array
    kd: Array

    def __init__(self, kp: npt.ArrayLike, ki: npt.ArrayLike, kd: npt.ArrayLike) -> None:
        """Validate and store the gains; a scalar is broadcast to the others' length."""
        sizes = [np.size(x) for x in (kp, ki, kd) if np.ndim(x) > 0]
        n = sizes[0] if sizes else 1
        object.__setattr__(self, "kp", gain_vector("kp", kp, n))
        object.__setattr__(self, "ki", gain_vector("ki", ki, n))
        object.__setattr__(self, "kd", gain_vector("kd", kd, n))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.kp.shape[0])

    def __eq__(self, other: object) -> bool:
        """Equal when every gain is equal."""
        if not isinstance(other, PIDGains):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in ("kp", "ki", "kd"))

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], n: int, where: str = "gains") -> PIDGains:
        """Build from a TOML table ``{kp = [...], ki = [...], kd = [...]}``.

        Raises:
            ConfigError: a key is missing or unknown, or a value is not n numbers ≥ 0.
        """
        unknown = set(table) - {"kp", "ki", "kd"}
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {sorted(unknown)}; allowed: kp, ki, kd")
        missing = {"kp", "ki", "kd"} - set(table)
        if missing:
            raise ConfigError(f"{where}: missing key(s) {sorted(missing)}")
        return cls(
            gain_vector(f"{where}.kp", table["kp"], n),
            gain_vector(f"{where}.ki", table["ki"], n),
            gain_vector(f"{where}.kd", table["kd"], n),
        )


def joint_actuators(model: mujoco.MjModel, joint_ids: npt.ArrayLike) -> list[int]:
    """Return the id of the actuator driving each joint (a joint transmission).

    Raises:
        ConfigError: a joint has no actuator, or more than one.
    """
    out = []
    for j in np.asarray(joint_ids, dtype=int).tolist():
        ids = [
            a
            for a in range(model.nu)
            if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
            and int(model.actuator_trnid[a, 0]) == j
        ]
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        if len(ids) != 1:
            raise ConfigError(f"joint {name!r} needs exactly one actuator, found {len(ids)}")
        out.append(ids[0])
    return out


def torque_limits(model: mujoco.MjModel, actuator_ids: Sequence[int]) -> Array:
    """Return each actuator's largest joint torque [N·m], from ctrlrange·gear and forcerange.

    Unlimited actuators give inf.
    """
    limits = np.full(len(actuator_ids), np.inf)
    for i, a in enumerate(actuator_ids):
        gear = abs(float(model.actuator_gear[a, 0]))
        if model.actuator_ctrllimited[a]:
            limits[i] = min(limits[i], float(np.abs(model.actuator_ctrlrange[a]).max()) * gear)
        if model.actuator_forcelimited[a]:
            limits[i] = min(limits[i], float(np.abs(model.actuator_forcerange[a]).max()) * gear)
    return limits
