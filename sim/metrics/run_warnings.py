"""Trouble a run's figures would hide: one-line warnings for ``metrics.json``.

Each warning names the joint or the seed and the figure:

- torque saturation on more than :data:`SATURATION_LIMIT` of a joint's servo ticks;
- joint-limit violations (ticks outside the model's range and by how much);
- IK damping at its cap (λ ≥ :data:`DAMPING_AT_CAP` · λ_max of the velocity IK): the path
  passes through a singularity and the setpoints there only approximate it;
- IK failures;
- divergence: each diverged seed, and how many of several seeds diverged.

The plan's warnings (IK) are the same in every seed and name none; the others start with
``seed N:``. The run command is to print each on stderr (one line each).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ikservo.ik.velocity import VelocityIKOptions
from ikservo.sim.planning.plan import Plan

SATURATION_LIMIT = 0.10  # fraction of servo ticks
DAMPING_AT_CAP = 0.99  # fraction of the velocity IK's λ_max


def plan_warnings(plan: Plan) -> list[str]:
    """Warnings about the setpoints: IK damping at its cap, IK failures (tracking window)."""
    timeline, tr = plan.timeline, plan.tracking
    on = timeline.ik_mask(timeline.tracking)
    t = timeline.t_ik[on]
    out = []
    cap = VelocityIKOptions().max_damping
    capped = np.flatnonzero(tr.damping[on] >= DAMPING_AT_CAP * cap)
    if capped.size:
        out.append(
            f"IK damping at its cap (λ ≥ {DAMPING_AT_CAP:.0%} of {cap:g}) in {capped.size} IK "
            f"ticks between t = {t[capped[0]]:.3f} and {t[capped[-1]]:.3f} s: a singularity; "
            f"the IK position residual reaches {float(np.max(tr.position_error[on])) * 1e3:.3g} mm"
        )
    failed = np.flatnonzero(~tr.success[on])
    if failed.size:
        out.append(
            f"IK failed in {failed.size} of {on.sum()} IK ticks, first at t = {t[failed[0]]:.3f} s"
        )
    return out


def seed_warnings(plan: Plan, metrics: dict[str, Any]) -> list[str]:
    """Warnings about one simulation, from its metrics: saturation, joint limits, divergence.

    Args:
        plan: the plan that was run (the joint ranges).
        metrics: the simulation's metrics (:func:`ikservo.sim.metrics.compute.compute`).
    """
    chain, dt, seed = plan.chain, plan.timeline.rates.servo_dt, metrics["seed"]
    out = []
    per_joint = zip(
        metrics["joints"], metrics["saturation_fraction"], metrics["joint_limit_violation_ticks"],
        metrics["joint_limit_excess_max_rad"], chain.q_lower, chain.q_upper, strict=True,
    )  # fmt: skip
    for joint, saturated, ticks, excess, lower, upper in per_joint:
        if saturated is not None and saturated > SATURATION_LIMIT:
            out.append(
                f"seed {seed}: joint {joint}: torque saturated in {saturated:.1%} of the servo "
                f"ticks (warning above {SATURATION_LIMIT:.0%})"
            )
        if ticks > 0:
            out.append(
                f"seed {seed}: joint {joint}: outside its range [{lower:.4g}, {upper:.4g}] rad "
                f"in {ticks} servo ticks ({ticks * dt:.3g} s), by up to {excess:.3g} rad"
            )
    if metrics["diverged"]:
        out.append(f"seed {seed}: {metrics['divergence_reason']}; its figures cover what it ran")
    return out


def across_seed_warnings(runs: Sequence[dict[str, Any]]) -> list[str]:
    """A warning when some of several seeds diverged: the summary leaves them out."""
    diverged = [r["seed"] for r in runs if r["diverged"]]
    if len(runs) < 2 or not diverged:
        return []
    seeds = ", ".join(map(str, diverged))
    if len(diverged) == len(runs):
        return [f"all {len(runs)} seeds diverged ({seeds}): the mean covers what each ran"]
    return [
        f"{len(diverged)} of {len(runs)} seeds diverged ({seeds}): the mean and across_seeds "
        f"cover the other {len(runs) - len(diverged)}"
    ]
