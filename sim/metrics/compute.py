"""Metrics of a run, as written to ``metrics.json`` (every key's unit and window: metrics_schema).

Windows come from the plan's timeline, one place for each. The top-level error figures
(``ee_position_rms_m`` … ``joint_max_rad``) cover the ``tracking`` window, the path and the hold
(t ≥ approach time), which ``window`` states as {name, start_s, end_s}; ``whole_run`` repeats them
over every tick, the approach included. Saturation, the joint-limit figures and the desired peak
speed cover the whole run; the IK statistics the IK ticks of the tracking window (the approach is
a joint-space move without IK, whose zero iterations diluted the mean). The recovery after each
disturbance takes python-control's ``step_info`` names with their units: ``peak_m``,
``settling_time_s``, ``steady_state_error_m``.

Per-joint figures are lists in the order of ``joints``. Orientation figures are ``null`` where the
task has no orientation (:func:`has_orientation`); so is every undefined or non-finite value.
``warnings`` lists the trouble the figures would hide (:mod:`ikservo.sim.metrics.run_warnings`).

Seeds: :func:`compute` gives one record per simulation; :func:`aggregate` makes the top level of
``metrics.json``. With one seed it is that record. With several, each figure is its mean over the
seeds that ran to the end (over all of them if none did), the seeds' own records are in ``runs``
and every figure's mean, std, min, max and 95 % confidence interval of the mean in
``across_seeds`` (:mod:`ikservo.sim.metrics.seed_stats`); the key ``aggregate`` says which, in the
JSON itself.

Required keys (users' scripts read them): ``ee_position_rms_m``, ``ee_position_max_m``,
``ee_orientation_rms_rad``, ``joint_rms_rad``, ``saturation_fraction``, ``ik_failures``,
``realtime_factor``.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ikservo.ik.kinematics_many import fk_many
from ikservo.ik.result import pose_errors_many
from ikservo.sim.loop.planned import RunData
from ikservo.sim.metrics.observer import observer_figures
from ikservo.sim.metrics.run_warnings import across_seed_warnings, plan_warnings, seed_warnings
from ikservo.sim.metrics.schema import strict_json
from ikservo.sim.metrics.seed_stats import across_seeds
from ikservo.sim.planning.plan import Plan
from ikservo.sim.planning.timeline import Window
from ikservo.sim.planning.trajectory import Samples

Array = npt.NDArray[np.float64]


def desired_at(data: RunData) -> Samples:
    """The desired tool pose at every servo tick: the path's, or FK of the approach's setpoints."""
    plan = data.plan
    timeline = plan.timeline
    samples = plan.path.sample(data.t - timeline.path.start_s)
    before = timeline.servo_mask(timeline.approach)
    if before.any():
        samples.T[before] = fk_many(plan.chain, data.q_des[before])
        samples.twist[before] = 0.0
        samples.accel[before] = 0.0
    return samples


@dataclass(frozen=True)
class EETrack:
    """The end effector over a run, per servo tick.

    Attributes:
        T: actual tool poses, shape (N, K, 4, 4).
        desired: the desired tool pose, twist and acceleration per tick (:func:`desired_at`).
        position: position error [m], shape (N, K).
        rotation: rotation error angle [rad], shape (N, K).
    """

    T: Array
    desired: Samples
    position: Array
    rotation: Array

    @property
    def T_d(self) -> Array:
        """Desired tool poses, shape (K, 4, 4)."""
        return self.desired.T


def ee_track(data: RunData) -> EETrack:
    """Return the actual and desired tool poses and their errors (FK of the recorded q)."""
    desired = desired_at(data)
    T = fk_many(data.plan.chain, data.q)
    position, rotation = pose_errors_many(T, desired.T[None])
    return EETrack(T, desired, position, rotation)


def has_orientation(plan: Plan) -> bool:
    """Whether the plan's task is the whole pose (orientation figures are null otherwise).

    A ``position`` task (the planar 2R) has no orientation target; a ``position+approach`` task
    (the 4-DOF arm) holds one angle of it, which the IK's figures cover.
    """
    return bool(plan.task == "pose")


_LIMIT_SLACK = 1e-9  # [rad] a joint this close outside its range counts as inside


def _mean(x: Array, axis: int | None = None, finite: bool = False) -> Any:
    """``np.nanmean``; without NaN the same bits from ``np.mean`` (the same sum, no copy).

    ``finite``: the caller knows x has no NaN (a simulation that ran to the end), so the check
    is skipped.
    """
    return np.mean(x, axis=axis) if finite or not np.isnan(x).any() else np.nanmean(x, axis=axis)


def _max(x: Array, axis: int | None = None, finite: bool = False) -> Any:
    """``np.nanmax``, as :func:`_mean` (a maximum is exact either way)."""
    return np.max(x, axis=axis) if finite or not np.isnan(x).any() else np.nanmax(x, axis=axis)


def _rms(x: Array, axis: int | None = None, finite: bool = False) -> Any:
    return np.sqrt(_mean(np.square(x), axis=axis, finite=finite))


def _span(inside: npt.NDArray[np.bool_]) -> slice | npt.NDArray[np.bool_]:
    """The ticks of a window as a slice when they are contiguous (a view, not a copy)."""
    where = np.flatnonzero(inside)
    if where.size and where[-1] - where[0] + 1 == where.size:
        return slice(int(where[0]), int(where[-1]) + 1)
    return inside


def compute(data: RunData, ee: EETrack | None = None) -> list[dict[str, Any]]:
    """Return one metrics record per simulation (JSON-ready: non-finite values are None).

    A simulation that diverged has NaN after its last tick; its metrics cover what it ran.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices of a diverged run
        return _compute(data, ee)


def _errors(
    window: Window, inside: slice | npt.NDArray[np.bool_], position: Array, rotation: Array,
    joint_error: Array, oriented: bool, finite: bool,
) -> dict[str, Any]:  # fmt: skip
    """The error figures over one window: position (K,) [m], rotation (K,) [rad], joints (K, n).

    ``inside``: the window's ticks (:func:`_span`); ``finite``: no NaN (see :func:`_mean`).
    """
    p, r, e = position[inside], rotation[inside], joint_error[inside]
    return {
        "window": {"name": window.name, "start_s": window.start_s, "end_s": window.end_s},
        "ee_position_rms_m": float(_rms(p, finite=finite)),
        "ee_position_max_m": float(_max(p, finite=finite)),
        "ee_orientation_rms_rad": float(_rms(r, finite=finite)) if oriented else None,
        "ee_orientation_max_rad": float(_max(r, finite=finite)) if oriented else None,
        "joint_rms_rad": _rms(e, 0, finite).tolist(),
        "joint_max_rad": _max(np.abs(e), 0, finite).tolist(),
    }


def _ik_figures(plan: Plan) -> dict[str, Any]:
    """The IK's statistics over the IK ticks of the tracking window (the approach has no IK)."""
    tr = plan.tracking
    on = plan.timeline.ik_mask(plan.timeline.tracking)
    return {
        "ik_failures": int((~tr.success[on]).sum()),
        "ik_mean_iterations": float(tr.iterations[on].mean()),
        "ik_max_position_residual_m": float(tr.position_error[on].max()),
        "ik_max_damping": float(tr.damping[on].max()),
        "ik_min_manipulability": float(np.nanmin(tr.manipulability[on])),
    }


def _compute(data: RunData, ee: EETrack | None) -> list[dict[str, Any]]:
    plan = data.plan
    chain, timeline = plan.chain, plan.timeline
    ee = ee or ee_track(data)
    oriented = has_orientation(plan)
    windows = [(w, _span(timeline.servo_mask(w))) for w in (timeline.tracking, timeline.whole_run)]
    whole = windows[1][1]
    joint_error = data.q - data.q_des[None]
    speed = float(np.linalg.norm(ee.desired.twist[whole, 3:], axis=1).max())
    shared = {**_ik_figures(plan), "peak_speed_m_s": speed, "simulated_seconds": timeline.end_s}
    notes = plan_warnings(plan)
    q = data.q[:, whole]  # every simulation at once: elementwise, counts and maxima are exact
    excess = np.nanmax(np.maximum(chain.q_lower - q, q - chain.q_upper), axis=1)  # > 0 outside
    outside = (q < chain.q_lower - _LIMIT_SLACK) | (q > chain.q_upper + _LIMIT_SLACK)
    violations = outside.sum(1)
    out = []
    for i in range(data.q.shape[0]):
        finite = bool(data.diverged[i] < 0)  # NaN only after a divergence
        on_path, over_all = (
            _errors(w, inside, ee.position[i], ee.rotation[i], joint_error[i], oriented, finite)
            for w, inside in windows
        )
        m: dict[str, Any] = {
            "seed": plan.scenario.seed + i if data.seeds is None else int(data.seeds[i]),
            "diverged": bool(data.diverged[i] >= 0),
            "divergence_reason": data.reasons[i],
            **on_path,
            "whole_run": over_all,
            "joints": list(chain.joint_names),
            "task": plan.task,
            "saturation_fraction": _mean(data.servo.saturated[i, whole], 0, finite).tolist(),
            "joint_limit_violation_ticks": violations[i].tolist(),
            "joint_limit_excess_max_rad": np.maximum(excess[i], 0.0).tolist(),
            **shared,
        }
        recovery = _recoveries(data, ee.position[i])
        if recovery:
            m["disturbances"] = recovery
        observer = observer_figures(data, i)
        if observer is not None:
            m["observer"] = observer
        m = strict_json(m)
        m["warnings"] = notes + seed_warnings(plan, m)
        out.append(m)
    return out


def _recoveries(data: RunData, position: Array) -> list[dict[str, Any]]:
    """Peak, settling time and steady-state error of the EE position error after disturbances."""
    t, dt = data.t, data.plan.timeline.rates.servo_dt
    out = []
    for d in data.plan.scenario.disturbances:
        if d.type == "sensor_noise":
            continue
        k = int(np.searchsorted(t, d.time))
        before = position[max(0, k - round(0.2 / dt)) : k]
        level = max(2 * float(np.nanmax(before)) if before.size else 0.0, 1e-4)
        after = position[k:]
        outside = np.flatnonzero(after > level)
        settling = 0.0
        if outside.size:
            last = k + int(outside[-1]) + 1
            settling = float(t[last] - t[k]) if last < t.size else float("nan")  # nan: never
        tail = position[int(0.9 * t.size) :]
        out.append(
            {
                "type": d.type,
                "time_s": d.time,
                "peak_m": float(np.nanmax(after)) if after.size else float("nan"),
                "settling_time_s": settling,
                "steady_state_error_m": float(np.nanmean(tail)),
            }
        )
    return out


def aggregate(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The top level of ``metrics.json`` from the records of :func:`compute`, one per seed.

    One seed: its record, with ``aggregate``, ``seeds`` and ``diverged_seeds``. Several: each
    figure's mean over the seeds that ran to the end (all of them if none did), ``diverged`` if
    any did, every warning once, the records in ``runs`` and the statistics in ``across_seeds``.
    Timings are the command's, not a simulation's: :func:`sim.run_scenario` adds them.
    Like the records, the result is strict JSON: no NaN or infinity, None instead.
    """
    seeds = [r["seed"] for r in runs]
    diverged = [r["seed"] for r in runs if r["diverged"]]
    head = {"aggregate": _describe(seeds, diverged), "seeds": seeds, "diverged_seeds": diverged}
    if len(runs) == 1:
        return {**head, **runs[0]}
    kept = [r for r in runs if not r["diverged"]] or list(runs)
    means, stats = across_seeds(kept)
    notes = [w for r in runs for w in r["warnings"]] + across_seed_warnings(runs)
    summary = {
        **head,
        "diverged": bool(diverged),
        **means,
        "warnings": list(dict.fromkeys(notes)),  # the plan's warnings once
        "runs": list(runs),
        "across_seeds": stats,
    }
    return dict(strict_json(summary))


def _describe(seeds: list[int], diverged: list[int]) -> str:
    """What the top-level figures are, in words."""
    n = len(seeds)
    if n == 1:
        return f"seed {seeds[0]} alone: one simulation"
    span = f"seeds {seeds[0]}-{seeds[-1]}"
    if not diverged:
        return f"mean over {n} seeds ({span}); per seed in runs, statistics in across_seeds"
    if len(diverged) == n:
        return f"mean over {n} seeds ({span}), all diverged: each figure covers what its seed ran"
    left = ", ".join(map(str, diverged))
    return (
        f"mean over the {n - len(diverged)} of {n} seeds ({span}) that ran to the end; "
        f"diverged and left out: {left} (in runs); statistics in across_seeds"
    )
