"""The gains a run uses, as :func:`sim.run_scenario` takes them.

Four forms: a gains TOML file (``[servo.gains]``, as ``ikservo gains design`` writes; it replaces
the scenario's gain source, like ``--gains``); a ``PIDGains``, or (kp, ki, kd) of shape (n,)
each, one set for every simulation, which the run's ``scenario.toml`` records; or (kp, ki, kd)
of shape (B, n) each, a sweep: B simulations in one batch, row b for simulation b, which
:func:`ikservo.sim.loop.planned.run` takes as ``gains``. Units: kp [N·m/rad], ki [N·m/(rad·s)], kd
[N·m·s/rad].
"""

from __future__ import annotations

import dataclasses
import os
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
import numpy.typing as npt

from ikservo.models.errors import ConfigError

if TYPE_CHECKING:
    from ikservo.controllers.gains import PIDGains
    from ikservo.sim.scenario.scenario import Scenario

Array = npt.NDArray[np.float64]
Sweep = tuple[Array, Array, Array]
GainSource: TypeAlias = (
    "str | os.PathLike[str] | PIDGains | tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike]"
)


def split(gains: GainSource | None) -> tuple[str | None, PIDGains | None, Sweep | None]:
    """Split ``gains`` into (a gains file, one set for every simulation, a sweep)."""
    from ikservo.controllers.gains import PIDGains

    if gains is None:
        return None, None, None
    if isinstance(gains, str | os.PathLike):
        return os.fspath(gains), None, None
    if isinstance(gains, PIDGains):
        return None, gains, None
    allowed = "a gains file, a PIDGains, or (kp, ki, kd) of shape (n,) or (simulations, n) each"
    try:
        kp, ki, kd = (np.asarray(g, dtype=np.float64) for g in gains)
    except (TypeError, ValueError):
        raise ConfigError(f"gains: expected {allowed}") from None
    if kp.ndim == 1:
        return None, PIDGains(kp, ki, kd), None  # validated: finite, >= 0, one length
    if not (kp.ndim == 2 and kp.shape == ki.shape == kd.shape and kp.shape[0] >= 1):
        raise ConfigError(f"gains: expected {allowed}; got {kp.shape}, {ki.shape}, {kd.shape}")
    return None, None, (kp, ki, kd)


def simulations(seeds: int, sweep: Sweep | None) -> int:
    """The simulations a run makes: ``seeds``, or one per row of a sweep (seeds 1 or B)."""
    if sweep is None:
        return seeds
    rows = int(sweep[0].shape[0])
    if seeds not in (1, rows):
        raise ConfigError(f"gains: {rows} gain sets run {rows} simulations; seeds={seeds} given")
    return rows


def checked(sweep: Sweep, n: int) -> Sweep:
    """Each row of a sweep as n finite gains >= 0 (the model's joint count is known now)."""
    from ikservo.controllers.gains import gain_vector

    kp, ki, kd = (
        np.stack([gain_vector(f"gains: {k}[{b}]", row, n) for b, row in enumerate(g)])
        for k, g in zip(("kp", "ki", "kd"), sweep, strict=True)
    )
    return kp, ki, kd


def with_gains(s: Scenario, g: PIDGains) -> Scenario:
    """The scenario with ``g`` as its ``[servo.gains]`` (so scenario.toml records them)."""
    table = {"kp": g.kp.tolist(), "ki": g.ki.tolist(), "kd": g.kd.tolist()}
    return dataclasses.replace(s, servo=dataclasses.replace(s.servo, gains=table, design=None))
