"""What a run will cost, estimated from the scenario before anything is allocated.

A run keeps every tick in memory (the plan's setpoints, the loop's measurements, the metrics'
poses and the recording's columns), so its size is known in advance: :func:`estimate` gives the
bytes and the physics steps, and :func:`check_budget` refuses a run beyond :data:`MEMORY_FRACTION`
of this machine's memory or :data:`MAX_PHYSICS_STEPS`, with the figures, before the first array.
The per-tick sizes were measured on ``circle`` (peak RSS against duration and seeds, within about
20 %); the fixed cost of the imports (about 0.4 GB) is not included.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from ikservo.models.errors import ConfigError
from ikservo.models.loader import bare_model
from ikservo.sim.scenario.scenario import Scenario

MEMORY_FRACTION = 0.5  # of the machine's physical memory
MAX_PHYSICS_STEPS = 10**9  # over every simulation: hours of computing
_FLOATS_PER_IK_TICK = (120, 12)  # a + b·n float64 per IK tick: setpoints, poses, diagnostics
_FLOATS_PER_SERVO_TICK = (40, 4)  # shared by the simulations: setpoints, desired poses
_FLOATS_PER_SIM_TICK = (24, 16)  # per simulation: q, q̇, servo terms, noise, poses, recording


@dataclass(frozen=True)
class Estimate:
    """The size of a run.

    Attributes:
        servo_ticks: servo ticks of one simulation.
        ik_ticks: IK ticks (shared by the simulations).
        physics_steps: physics steps over every simulation.
        bytes: memory the run's arrays take [B].
    """

    servo_ticks: int
    ik_ticks: int
    physics_steps: int
    bytes: int


def estimate(scenario: Scenario, nsim: int, n_joints: int | None = None) -> Estimate:
    """Estimate a run of ``nsim`` simulations of ``scenario``.

    Args:
        scenario: the checked scenario.
        nsim: simulations in the batch.
        n_joints: the arm's joints (default: the model's degrees of freedom).

    Raises:
        ConfigError: the model cannot be read (when its timestep or size is needed).
    """
    timestep = scenario.physics_dt
    if timestep is None or n_joints is None:
        model = bare_model(scenario.model.name)
        timestep = timestep or float(model.opt.timestep)
        n_joints = int(model.nv) if n_joints is None else n_joints
    servo_dt = scenario.servo_dt or timestep
    ik_dt = scenario.ik_dt or servo_dt
    total = scenario.total_time
    servo_ticks, ik_ticks = _ticks(total, servo_dt), _ticks(total, ik_dt)
    substeps = max(1, round(servo_dt / timestep))
    floats = (
        ik_ticks * _per_tick(_FLOATS_PER_IK_TICK, n_joints)
        + servo_ticks * _per_tick(_FLOATS_PER_SERVO_TICK, n_joints)
        + nsim * servo_ticks * _per_tick(_FLOATS_PER_SIM_TICK, n_joints)
    )
    return Estimate(servo_ticks, ik_ticks, nsim * servo_ticks * substeps, 8 * floats)


def check_budget(scenario: Scenario, nsim: int, n_joints: int | None = None) -> None:
    """Refuse a run too big for this machine, before anything is allocated.

    Args:
        scenario: the checked scenario.
        nsim: simulations in the batch (``--seeds``), ≥ 1.
        n_joints: the arm's joints (default: the model's degrees of freedom).

    Raises:
        ConfigError: ``source: this run needs ...`` with the estimate and the limit.
    """
    if isinstance(nsim, bool) or not isinstance(nsim, int) or nsim < 1:
        raise ConfigError(f"--seeds: must be an integer >= 1, got {nsim!r}")
    e = estimate(scenario, nsim, n_joints)
    limit = memory_limit()
    size = (
        f"{_count(e.servo_ticks)} servo ticks ({scenario.total_time:g} s) x "
        f"{_count(nsim)} simulation(s)"
    )
    advice = "shorten the run, use fewer seeds, or lengthen rates.physics_dt/servo_dt/ik_dt"
    if e.bytes > limit:
        raise ConfigError(
            f"{scenario.source}: this run needs about {_bytes(e.bytes)} of memory for {size}, "
            f"more than the limit of {_bytes(limit)} ({MEMORY_FRACTION:.0%} of this machine's "
            f"memory); {advice}"
        )
    if e.physics_steps > MAX_PHYSICS_STEPS:
        raise ConfigError(
            f"{scenario.source}: this run needs {_count(e.physics_steps)} physics steps for "
            f"{size}, more than the limit of {_count(MAX_PHYSICS_STEPS)}; {advice}"
        )


def memory_limit() -> int:
    """The most memory a run may ask for [B]: MEMORY_FRACTION of the physical memory."""
    try:
        physical = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # not a POSIX system: assume 8 GB
        physical = 8 * 2**30
    return int(MEMORY_FRACTION * physical)


def _ticks(total: float, dt: float) -> int:
    ratio = total / dt
    return round(ratio) + 1 if ratio < 1e18 else 10**18


def _per_tick(coefficients: tuple[int, int], n: int) -> int:
    return coefficients[0] + coefficients[1] * n


def _bytes(n: int) -> str:
    for unit, size in (("PB", 2**50), ("TB", 2**40), ("GB", 2**30), ("MB", 2**20)):
        if n >= size:
            return f"{_count(n // size) if n // size >= 10**6 else f'{n / size:.1f}'} {unit}"
    return f"{n} B"


def _count(n: int) -> str:
    return f"{n:,}" if n < 10**12 else f"{n:.2e}" if n < 10**300 else f"10^{len(str(n)) - 1}"
