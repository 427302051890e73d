"""What every key of ``metrics.json`` means: its unit, its window and how seeds combine it.

Keys are paths: ``a.b`` is key ``b`` of the record ``a``; ``a[].b`` is key ``b`` of every entry of
the list ``a``. Units: ``m``, ``rad``, ``s``, ``m/s``, ``N·m``, ``Hz``; ``1`` a fraction of ticks
in [0, 1]; ``ticks`` and ``iterations`` counts. Per-joint values are lists in the order of
``joints``. Windows are the plan's timeline windows
(:class:`ikservo.sim.planning.timeline.Timeline`): ``tracking`` is the path and the hold
(t ≥ approach time), ``whole_run`` every tick, approach included.

How a key combines across seeds (``kind``):

- ``figure``: a number (or per-joint list) measured per seed. With several seeds the top level
  holds its across-seed mean and ``across_seeds`` its mean, std, min, max and 95 % interval.
- ``fact``: the same in every seed (a window, the joint names, a disturbance's time).
- ``seed``: one simulation's own (its seed, whether it diverged): in ``runs[]`` only with
  several seeds.
- ``timing``: wall-clock figures, owned by the run command.
- ``summary``: only on the top level of ``metrics.json``.
- ``record``: a record or list that holds other keys.

A ``null`` value means "not defined here": orientation figures of a position-only task, a
settling time that never came, a statistic of a single value, a figure of a run cut short by
non-finite values.

``python -m ikservo.sim.metrics.schema`` prints this table.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple


class Field(NamedTuple):
    """One key of ``metrics.json``.

    Attributes:
        path: the key's path (``whole_run.ee_position_rms_m``, ``disturbances[].peak_m``).
        kind: ``figure``, ``fact``, ``seed``, ``timing``, ``summary`` or ``record``.
        unit: the unit of its numbers ("" for text and records).
        window: the span it covers (a timeline window or a description; "" when none).
        meaning: what it is.
    """

    path: str
    kind: str
    unit: str
    window: str
    meaning: str


STATISTICS = ("mean", "std", "min", "max", "ci95_low", "ci95_high")  # an across_seeds record
"""Keys of an ``across_seeds`` entry: sample mean, sample std (ddof = 1), min, max and the
Student-t 95 % confidence interval of the mean, mean ± t(0.975, n - 1)·std/√n."""

_ERRORS = (
    ("ee_position_rms_m", "m", "RMS of the end-effector position error |p - p_d|"),
    ("ee_position_max_m", "m", "largest end-effector position error"),
    ("ee_orientation_rms_rad", "rad", "RMS of the rotation error angle (null: no orientation)"),
    ("ee_orientation_max_rad", "rad", "largest rotation error angle (null: no orientation)"),
    ("joint_rms_rad", "rad", "per joint: RMS of q - q_des (q_des: the servo's setpoint)"),
    ("joint_max_rad", "rad", "per joint: largest |q - q_des|"),
)
"""The error figures computed over a window: on the top level over ``tracking``, again in
``whole_run`` over every tick."""

_WINDOW = (
    ("window", "record", "", "the window of the figures beside it"),
    ("window.name", "fact", "", "its timeline name: tracking (path and hold) or whole_run"),
    ("window.start_s", "fact", "s", "its first instant"),
    ("window.end_s", "fact", "s", "its last instant (included)"),
)


def _windowed(prefix: str, window: str) -> tuple[Field, ...]:
    return tuple(Field(prefix + k, kind, u, "", m) for k, kind, u, m in _WINDOW) + tuple(
        Field(prefix + key, "figure", unit, window, meaning) for key, unit, meaning in _ERRORS
    )


FIELDS: tuple[Field, ...] = (
    Field("aggregate", "summary", "", "", "what the top-level figures are: one seed, or the "
          "across-seed mean and over which seeds"),
    Field("seeds", "summary", "", "", "every seed simulated"),
    Field("diverged_seeds", "summary", "", "", "the seeds that diverged; they are left out of "
          "the mean and across_seeds unless every seed diverged"),
    Field("runs", "summary", "", "", "with several seeds: every seed's own metrics (the keys of "
          "a run, each covering that seed alone)"),
    Field("across_seeds", "summary", "", "", "with several seeds: for every figure, a record of "
          "STATISTICS over the aggregated seeds, at the figure's own path"),
    Field("seed", "seed", "", "", "the simulation's seed (the scenario's seed + its index)"),
    Field("diverged", "seed", "", "", "the simulation stopped early (on the top level: any did)"),
    Field("divergence_reason", "seed", "", "", "why it stopped, '' when it ran to the end"),
    Field("recording_id", "seed", "", "", "the Rerun recording id (written by the run command)"),
    Field("recording", "seed", "", "", "the recording's file name (written by the run command)"),
    Field("gains", "seed", "", "", "the gains the servo used: kp [N·m/rad], ki [N·m/(rad·s)], "
          "kd [N·m·s/rad], per joint (written by the run command)"),
    Field("run_id", "summary", "", "", "the run's id, as in its folder's manifest (run command)"),
    Field("simulations", "summary", "", "", "simulations in the batch (run command)"),
    *_windowed("", "tracking"),
    Field("whole_run", "record", "", "whole_run", "the error figures again, over every tick"),
    *_windowed("whole_run.", "whole_run"),
    Field("joints", "fact", "", "", "joint names: the order of every per-joint list"),
    Field("task", "fact", "", "", "what the IK tracks: pose, position, or position+approach (the "
          "orientation figures are null unless pose)"),
    Field("saturation_fraction", "figure", "1", "whole_run",
          "per joint: fraction of the servo ticks (of those it ran) whose torque was clipped"),
    Field("joint_limit_violation_ticks", "figure", "ticks", "whole_run",
          "per joint: servo ticks with q outside the model's joint range"),
    Field("joint_limit_excess_max_rad", "figure", "rad", "whole_run",
          "per joint: the farthest q went outside that range (0 if never)"),
    Field("ik_failures", "figure", "ticks", "tracking", "IK ticks whose IK failed"),
    Field("ik_mean_iterations", "figure", "iterations", "tracking",
          "mean iterations of the per-tick solver (nr, dls; 0 for closed form and velocity IK)"),
    Field("ik_max_position_residual_m", "figure", "m", "tracking",
          "largest position error of the IK solution against the path"),
    Field("ik_max_damping", "figure", "", "tracking",
          "largest damping λ of the damped pseudoinverse (unit of J's singular values)"),
    Field("ik_min_manipulability", "figure", "", "tracking",
          "smallest Yoshikawa manipulability √det(J Jᵀ) along the path"),
    Field("peak_speed_m_s", "figure", "m/s", "whole_run",
          "largest desired tool speed (the path's)"),
    Field("simulated_seconds", "figure", "s", "whole_run", "simulated time of the run"),
    # the command's timings, on the top level only (set by sim.run_scenario)
    Field("plan_seconds", "timing", "s", "", "wall time of the planning"),
    Field("loop_seconds", "timing", "s", "", "wall time of the loop (all simulations at once)"),
    Field("metrics_seconds", "timing", "s", "", "wall time of the metrics"),
    Field("recording_seconds", "timing", "s", "", "wall time of the recording (0: none)"),
    Field("total_seconds", "timing", "s", "", "the whole command, imports included"),
    Field("realtime_factor", "timing", "1", "",
          "simulated seconds, every simulation counted, per wall second of the whole command"),
    Field("loop_realtime_factor", "timing", "1", "", "the same per wall second of the loop alone"),
    Field("disturbances", "record", "", "", "one entry per impulsive disturbance (not noise)"),
    Field("disturbances[].type", "fact", "", "", "payload or wrench"),
    Field("disturbances[].time_s", "fact", "s", "", "when it happened"),
    Field("disturbances[].peak_m", "figure", "m", "from the disturbance to the end",
          "largest end-effector position error after it"),
    Field("disturbances[].settling_time_s", "figure", "s", "from the disturbance to the end",
          "until the position error stays below twice its level of the 0.2 s before (at least "
          "0.1 mm); 0 if it never left that band, null if it never settles"),
    Field("disturbances[].steady_state_error_m", "figure", "m", "last 10 % of the run",
          "mean end-effector position error"),
    Field("observer", "record", "", "", "with a [servo.observer]: its compensation τ̂ against the "
          "torque the nominal model misses (absent without an observer)"),
    Field("observer.type", "fact", "", "", "the observer's type (momentum)"),
    Field("observer.bandwidth_hz", "fact", "Hz", "", "its first-order pole"),
    Field("observer.rms_nm", "figure", "N·m", "whole_run", "per joint: RMS of τ̂"),
    Field("observer.peak_nm", "figure", "N·m", "whole_run", "per joint: largest |τ̂|"),
    Field("observer.true_rms_nm", "figure", "N·m", "whole_run", "per joint: RMS of the torque "
          "that cancels what the nominal model misses (payload, wrench; ikservo.sim.metrics."
          "observer)"),
    Field("observer.error_rms_nm", "figure", "N·m", "whole_run", "per joint: RMS of τ̂ minus "
          "that torque (the observer's lag, and the sensor noise it passes)"),
    Field("warnings", "seed", "", "", "one line per trouble found (saturation, joint "
          "limits, IK damping at its cap, IK failures, divergence); on the top level, all of them"),
)  # fmt: skip
"""Every key of ``metrics.json``."""

FIGURES: frozenset[str] = frozenset(f.path for f in FIELDS if f.kind == "figure")
"""The paths that get a mean and statistics across seeds."""

FACTS: frozenset[str] = frozenset(f.path for f in FIELDS if f.kind == "fact")
"""The paths that are the same in every seed."""


def table() -> str:
    """The schema as a text table, one key per line: path, kind, unit, window, meaning."""
    width = max(len(f.path) for f in FIELDS)
    rows = [f"{'key':<{width}}  {'kind':<7}  {'unit':<10}  {'window':<31}  meaning"]
    rows += [
        f"{f.path:<{width}}  {f.kind:<7}  {f.unit or '-':<10}  {f.window or '-':<31}  {f.meaning}"
        for f in FIELDS
    ]
    return "\n".join(rows)


def strict_json(x: Any) -> Any:
    """``x`` with NaN and infinities (which JSON lacks) replaced by None, recursively."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: strict_json(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [strict_json(v) for v in x]
    return x


if __name__ == "__main__":
    print(table())
