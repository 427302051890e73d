"""metrics.json: declared keys, windows, seed statistics, position-only tasks, warnings."""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
import scipy.stats  # type: ignore[import-untyped]

from ikservo.sim.loop.planned import RunData, run
from ikservo.sim.metrics.compute import aggregate, compute, ee_track, has_orientation
from ikservo.sim.metrics.run_warnings import SATURATION_LIMIT, plan_warnings
from ikservo.sim.metrics.schema import FIELDS, FIGURES, STATISTICS, table
from ikservo.sim.metrics.seed_stats import summarize, t_quantile
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import load_scenario

SEEDS = 3
WRITTEN_BY_THE_RUN_COMMAND = {
    "recording_id", "recording", "gains", "run_id", "simulations", "plan_seconds",
    "loop_seconds", "metrics_seconds", "recording_seconds", "total_seconds", "realtime_factor",
    "loop_realtime_factor",
}  # fmt: skip


@pytest.fixture(scope="module")
def batch() -> RunData:
    """disturbance_pulse (sensor noise and a wrench) for three seeds, shortened, observed."""
    observer = 'servo.observer.type="momentum"'  # its record too
    return run(make_plan(load_scenario("disturbance_pulse", ["duration=2.0", observer])), SEEDS)


@pytest.fixture(scope="module")
def runs(batch: RunData) -> list[dict[str, Any]]:
    return compute(batch, ee_track(batch))


def _paths(record: dict[str, Any], prefix: str = "") -> Iterator[str]:
    """Every key's path, in the notation of sim.metrics.schema (lists of records as a[].b)."""
    for key, value in record.items():
        path = prefix + key
        yield path
        if isinstance(value, dict):
            yield from _paths(value, path + ".")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for entry in value:
                yield from _paths(entry, path + "[].")


def _at(record: dict[str, Any], path: str) -> list[Any]:
    """The values at a path (several for a path through a list of records)."""
    head, _, rest = path.partition(".")
    if head.endswith("[]"):
        return [v for entry in record[head[:-2]] for v in _at(entry, rest)]
    return _at(record[head], rest) if rest else [record[head]]


def test_every_key_written_is_declared_once_and_every_declared_key_is_written(
    runs: list[dict[str, Any]],
) -> None:
    declared = [f.path for f in FIELDS]
    assert len(declared) == len(set(declared))
    assert [line.split()[0] for line in table().splitlines()[1:]] == declared
    summary = aggregate(runs)
    one = aggregate(runs[:1])
    top = {k: v for k, v in summary.items() if k not in ("runs", "across_seeds")}
    written = set(_paths(top)) | set(_paths(one)) | {"runs", "across_seeds"}
    for r in runs:
        written |= set(_paths(r))
    assert written <= set(declared)
    across = set(_paths(summary["across_seeds"]))
    assert across - set(declared) <= {f"{p}.{s}" for p in FIGURES for s in STATISTICS}
    assert set(declared) - written == WRITTEN_BY_THE_RUN_COMMAND
    json.dumps(summary, allow_nan=False)  # strict JSON: no NaN anywhere


def test_every_figure_has_a_unit_or_a_reason_not_to() -> None:
    for f in FIELDS:
        if f.kind == "figure":
            assert f.window, f.path
            last = f.path.rsplit(".", 1)[-1]
            unitless = {"ik_max_damping", "ik_min_manipulability", "saturation_fraction"}
            assert f.unit or last in unitless, f.path
            suffix = {"m": "_m", "rad": "_rad", "s": "_s", "m/s": "_m_s"}.get(f.unit)
            named = {"simulated_seconds"}  # kept name; unit in words
            assert suffix is None or last.endswith(suffix) or last in named, f.path


def test_the_windows_are_the_timelines(batch: RunData, runs: list[dict[str, Any]]) -> None:
    timeline = batch.plan.timeline
    m = runs[0]
    assert m["window"] == {"name": "tracking", "start_s": 1.0, "end_s": timeline.end_s}
    assert m["whole_run"]["window"] == {"name": "whole_run", "start_s": 0.0, "end_s": 2.0}
    ee = ee_track(batch)
    inside = timeline.servo_mask(timeline.tracking)
    assert m["ee_position_max_m"] == float(ee.position[0, inside].max())
    assert m["whole_run"]["ee_position_max_m"] == float(ee.position[0].max())
    assert m["whole_run"]["ee_position_rms_m"] == float(np.sqrt(np.mean(ee.position[0] ** 2)))
    assert m["joints"] == list(batch.plan.chain.joint_names)
    assert all(len(m[k]) == 6 for k in ("joint_rms_rad", "saturation_fraction"))


def test_whole_run_shows_an_approach_the_tracking_window_leaves_out() -> None:
    """The issue's case: an unmodelled payload from t = 0 sags the arm during the approach."""
    drop = 'disturbance=[{type="payload", time=0.0, mass_kg=2.0}]'
    data = run(make_plan(load_scenario("payload_step", [drop, "duration=2.5"])))
    (m,) = compute(data)
    assert m["ee_position_max_m"] < 0.2e-3 < 1e-3 < m["whole_run"]["ee_position_max_m"]
    assert m["whole_run"]["ee_position_max_m"] == m["disturbances"][0]["peak_m"]


def test_one_seed_is_its_own_summary(runs: list[dict[str, Any]]) -> None:
    one = aggregate(runs[:1])
    assert one == {"aggregate": one["aggregate"], "seeds": [0], "diverged_seeds": [], **runs[0]}
    assert "one simulation" in one["aggregate"]
    assert "runs" not in one and "across_seeds" not in one


def test_seed_statistics_equal_numpy_on_the_per_seed_values(runs: list[dict[str, Any]]) -> None:
    summary = aggregate(runs)
    assert summary["aggregate"].startswith(f"mean over {SEEDS} seeds")
    assert summary["runs"] == runs and summary["seeds"] == [0, 1, 2]
    t = scipy.stats.t.ppf(0.975, SEEDS - 1)
    for path in sorted(FIGURES):
        values = [_at(r, path) for r in runs]  # (seeds, entries[, joints])
        for k, stats in enumerate(_at(summary["across_seeds"], path)):
            x = np.array([v[k] for v in values], dtype=np.float64)
            if np.isnan(x).any():  # null in some seed: undefined statistics
                assert all(s is None or s == [None] * len(s) for s in stats.values()), path
                continue
            mean, std = x.mean(axis=0), x.std(axis=0, ddof=1)
            half = t * std / math.sqrt(SEEDS)
            expected = (mean, std, x.min(axis=0), x.max(axis=0), mean - half, mean + half)
            for key, want in zip(STATISTICS, expected, strict=True):
                np.testing.assert_allclose(stats[key], want, rtol=1e-12, atol=1e-300, err_msg=path)
            assert _at(summary, path)[k] == stats["mean"], path  # the top level is the mean
    noisy = summary["across_seeds"]["ee_position_rms_m"]
    assert noisy["std"] > 0 and noisy["ci95_low"] < noisy["mean"] < noisy["ci95_high"]


def test_equal_values_have_their_mean_exactly_and_no_spread() -> None:
    s = summarize([6.212, 6.212, 6.212])
    assert s == {"mean": 6.212, "std": 0.0, "min": 6.212, "max": 6.212, "ci95_low": 6.212,
                 "ci95_high": 6.212}  # fmt: skip
    single = summarize([[1.0, 2.0]])
    assert single["mean"] == [1.0, 2.0] and single["std"] == [None, None]
    assert single["ci95_low"] == [None, None]
    assert summarize([None, None])["mean"] is None
    assert summarize([[1.0, None], [3.0, 4.0]])["mean"] == [2.0, None]
    counts = summarize([[0, 3], [0, 4]])  # ticks: ints stay ints where they can
    assert counts["mean"] == [0, 3.5] and type(counts["mean"][0]) is int
    assert counts["min"] == [0, 3] and all(type(v) is int for v in counts["max"])


@pytest.mark.parametrize(("df", "quantile"), [(1, 12.706), (2, 4.303), (7, 2.365), (30, 2.042)])
def test_t_quantiles_match_the_textbook_table(df: int, quantile: float) -> None:
    assert t_quantile(df, 0.975) == pytest.approx(quantile, abs=1e-3)


def test_diverged_seeds_are_left_out_of_the_mean_and_said_so(runs: list[dict[str, Any]]) -> None:
    broken = copy.deepcopy(runs)
    broken[1].update(diverged=True, divergence_reason="diverged at t = 0.5 s: joint speed")
    broken[1]["ee_position_rms_m"] = 1.0
    summary = aggregate(broken)
    assert summary["diverged"] and summary["diverged_seeds"] == [1]
    kept = [runs[0]["ee_position_rms_m"], runs[2]["ee_position_rms_m"]]
    assert summary["ee_position_rms_m"] == pytest.approx(np.mean(kept), rel=1e-15)
    assert summary["across_seeds"]["ee_position_rms_m"]["max"] == max(kept)
    assert "2 of 3 seeds" in summary["aggregate"] and "1" in summary["aggregate"]
    assert any(w.startswith("1 of 3 seeds diverged (1)") for w in summary["warnings"])
    for r in broken:
        r["diverged"] = True
    everything = aggregate(broken)
    assert "all diverged" in everything["aggregate"]
    assert everything["across_seeds"]["ee_position_rms_m"]["max"] == 1.0


def test_position_only_tasks_have_no_orientation_figures() -> None:
    plan = make_plan(load_scenario("planar_2r", ["trajectory.duration=1.0", "duration=2.5"]))
    assert not has_orientation(plan)
    (m,) = compute(run(plan))
    for block in (m, m["whole_run"]):
        assert block["ee_orientation_rms_rad"] is None and block["ee_orientation_max_rad"] is None
        assert block["ee_position_rms_m"] > 0
    assert has_orientation(make_plan(load_scenario("circle")))


def test_saturation_over_the_limit_warns_with_the_joint_and_the_figure() -> None:
    fast = ["trajectory.duration=0.785", "duration=2.0"]  # 1.5 m/s peak on a 0.1 m circle
    (m,) = compute(run(make_plan(load_scenario("circle", fast))))
    over = [j for j, f in zip(m["joints"], m["saturation_fraction"], strict=True)
            if f > SATURATION_LIMIT]  # fmt: skip
    assert over  # the run saturates ...
    for joint in over:  # ... and says where, by how much
        fraction = m["saturation_fraction"][m["joints"].index(joint)]
        line = f"seed 0: joint {joint}: torque saturated in {fraction:.1%} of the servo ticks"
        assert any(w.startswith(line) for w in m["warnings"]), m["warnings"]
    assert len(m["warnings"]) == len(over)


def test_joint_limit_violations_warn_with_the_joint_ticks_and_excess(batch: RunData) -> None:
    chain = batch.plan.chain
    q = batch.q.copy()
    q[1, 100:150, 2] = chain.q_upper[2] + 0.05  # seed 1, joint j3, 50 ticks
    m = compute(replace(batch, q=q))[1]
    assert m["joint_limit_violation_ticks"] == [0, 0, 50, 0, 0, 0]
    assert m["joint_limit_excess_max_rad"][2] == pytest.approx(0.05, rel=1e-9)
    (line,) = [w for w in m["warnings"] if "outside its range" in w]
    assert line.startswith("seed 1: joint j3: outside its range [")
    assert "in 50 servo ticks (0.05 s), by up to 0.05 rad" in line


def test_a_diverged_seed_warns(batch: RunData) -> None:
    diverged = batch.diverged.copy()
    diverged[2] = 1500
    reasons = (*batch.reasons[:2], "diverged at t = 1.500 s: joint speed 99 rad/s (bound 50)")
    q = batch.q.copy()
    q[2, 1500:] = np.nan
    m = compute(replace(batch, q=q, diverged=diverged, reasons=reasons))
    assert m[2]["diverged"] and not m[0]["diverged"]
    assert m[2]["warnings"][-1] == f"seed 2: {reasons[2]}; its figures cover what it ran"
    e = q[2, 1000:1500] - batch.q_des[1000:1500]  # the tracking window, up to the stop
    np.testing.assert_allclose(m[2]["joint_rms_rad"], np.sqrt(np.mean(e**2, 0)), rtol=1e-12)


def test_ik_damping_at_its_cap_and_ik_failures_warn() -> None:
    plan = make_plan(load_scenario("wrist_singularity"))
    (line,) = plan_warnings(plan)
    assert line.startswith("IK damping at its cap (λ ≥ 99% of 0.04) in ")
    assert "between t = 1.4" in line  # θ5 = 0 halfway along the 2 s line that starts at 0.5 s
    tr = plan.tracking
    success = tr.success.copy()
    on = np.flatnonzero(plan.timeline.ik_mask(plan.timeline.tracking))
    success[on[[10, 20]]] = False
    failing = replace(plan, tracking=replace(tr, success=success))
    first = plan.timeline.t_ik[on[10]]
    assert f"IK failed in 2 of {on.size} IK ticks, first at t = {first:.3f} s" in plan_warnings(
        failing
    )
    assert plan_warnings(make_plan(load_scenario("circle"))) == []
