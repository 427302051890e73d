"""The light half of ``benchmarks/learn.py``: its goal set, evaluation, records, CSV, summary, plot.

Nothing here imports torch or stable-baselines3, so CI tests it without the ``rl`` extra. A
policy is anything with SB3's ``predict(obs, deterministic=True) -> (action, state)``.

The goal set is fixed and seeded: the goals the env itself draws after ``reset(seed=GOAL_SEED)``
and the resets that follow (so a set is the same for every training seed, and for two ids with
the same goal region); each evaluation episode then passes its goal back through
``reset(seed=EVAL_SEED + k, options={"goal": goal})`` and checks the env took it.
"""

from __future__ import annotations

import csv
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import astuple, dataclass, fields
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
GOAL_SEED = 20_000  # the evaluation goals' draw (training seeds are small integers)
EVAL_SEED = 10_000  # evaluation episode k resets with seed EVAL_SEED + k (as examples/reach_sb3.py)


class Policy(Protocol):
    """What the evaluation needs of a trained model (stable-baselines3's ``predict``)."""

    def predict(
        self,
        observation: Any,
        state: Any = ...,
        episode_start: Any = ...,
        deterministic: bool = ...,
    ) -> tuple[Any, Any]:
        """The action for an observation, and the recurrent state (unused)."""


@dataclass(frozen=True)
class CurvePoint:
    """One evaluation of one training run: a row of the CSV.

    Attributes:
        env_id: the gymnasium id trained and evaluated on.
        seed: the training seed.
        step: env steps trained so far.
        success_rate: share of the goal set whose episode ends with ``info["is_success"]``, [0, 1].
        final_distance_m: mean distance from the tool to the goal at the episodes' ends [m].
        final_angle_rad: mean rotation angle to the goal's orientation at the ends [rad]; NaN
            for position goals (no ``info["angle"]``).
        wall_s: wall time since the run started, evaluations included [s].
    """

    env_id: str
    seed: int
    step: int
    success_rate: float
    final_distance_m: float
    final_angle_rad: float
    wall_s: float


COLUMNS = tuple(f.name for f in fields(CurvePoint))


def goal_set(env_id: str, count: int, seed: int = GOAL_SEED) -> Array:
    """``count`` goals the env draws from ``reset(seed=seed)`` on, shape (count, G) [m, quat]."""
    env = gym.make(env_id)
    goals = [env.reset(seed=seed if k == 0 else None)[0]["desired_goal"] for k in range(count)]
    env.close()
    return np.array(goals, dtype=np.float64)


def evaluate(
    policy: Policy, env: gym.Env[Any, Any], goals: Array
) -> tuple[float, float, float]:  # fmt: skip
    """Run the deterministic policy once per goal; (success rate, mean distance [m], angle [rad]).

    Raises:
        RuntimeError: the env did not take a goal passed in ``reset(options={"goal": ...})``.
    """
    success, dist, angle = [], [], []
    for k, goal in enumerate(goals):
        obs, info = env.reset(seed=EVAL_SEED + k, options={"goal": goal})
        if not np.allclose(obs["desired_goal"], goal, rtol=0.0, atol=1e-12):
            raise RuntimeError(f"{env.spec.id if env.spec else env}: reset ignored options['goal']")
        done = False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        success.append(float(info["is_success"]))
        dist.append(float(info["distance"]))
        angle.append(float(info.get("angle", np.nan)))
    return float(np.mean(success)), float(np.mean(dist)), float(np.mean(angle))


def write_csv(path: Path, points: Iterable[CurvePoint]) -> None:
    """Write the points as CSV (a header of :data:`COLUMNS`), creating the folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        out = csv.writer(f)
        out.writerow(COLUMNS)
        for p in points:
            out.writerow(f"{v:.6g}" if isinstance(v, float) else v for v in astuple(p))


def read_csv(path: Path) -> list[CurvePoint]:
    """The points of a CSV written by :func:`write_csv`."""
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    kinds = {f.name: f.type for f in fields(CurvePoint)}
    cast = {"str": str, "int": int, "float": float}
    return [CurvePoint(**{k: cast[str(kinds[k])](v) for k, v in r.items()}) for r in rows]


@dataclass(frozen=True)
class Band:
    """A statistic over seeds at each evaluation step: median with min and max.

    Attributes:
        steps: env steps, shape (S,).
        median: shape (S,).
        low: the minimum over seeds, shape (S,).
        high: the maximum over seeds, shape (S,).
    """

    steps: npt.NDArray[np.int64]
    median: Array
    low: Array
    high: Array


def band(points: Sequence[CurvePoint], column: str) -> Band:
    """``column``'s median and min-max over the seeds, at the steps every seed evaluated."""
    by_step: dict[int, list[float]] = {}
    for p in points:
        by_step.setdefault(p.step, []).append(float(getattr(p, column)))
    seeds = len({p.seed for p in points})
    steps = sorted(s for s, v in by_step.items() if len(v) == seeds)
    values = [by_step[s] for s in steps]
    return Band(
        np.array(steps, np.int64), np.array([statistics.median(v) for v in values]),
        np.array([min(v) for v in values]), np.array([max(v) for v in values]),
    )  # fmt: skip


def summary(points: Sequence[CurvePoint], budget: int, target: float = 0.9) -> str:
    """One paragraph: the final success rate and distance (median, min-max over the seeds).

    And the first step where the median success rate reaches ``target``, and the wall time.
    """
    env_id = points[0].env_id
    seeds = sorted({p.seed for p in points})
    ok, dist = band(points, "success_rate"), band(points, "final_distance_m")
    reached = [int(s) for s, m in zip(ok.steps, ok.median, strict=True) if m >= target]
    first = f"from {reached[0]} steps" if reached else "not reached"
    walls = [max(p.wall_s for p in points if p.seed == s) for s in seeds]
    line = (
        f"{env_id}, SAC + HER, {budget} env steps, seeds {', '.join(map(str, seeds))}: "
        f"at {int(ok.steps[-1])} steps success {ok.median[-1]:.0%} median "
        f"({ok.low[-1]:.0%}-{ok.high[-1]:.0%} over seeds), final distance "
        f"{dist.median[-1] * 100:.1f} cm ({dist.low[-1] * 100:.1f}-{dist.high[-1] * 100:.1f}); "
        f"median success >= {target:.0%} {first}; "
        f"{statistics.median(walls):.0f} s per seed"
    )
    angle = band(points, "final_angle_rad")
    if np.isfinite(angle.median[-1]):
        line += f"; final angle {angle.median[-1]:.3f} rad median"
    return line


def plot(points: Sequence[CurvePoint], path: Path, title: str, threshold_m: float) -> None:
    """Success rate and final distance against env steps (median and min-max over seeds), PNG.

    Args:
        points: the curve's points, every seed's.
        path: the PNG written.
        title: its title.
        threshold_m: the env's ``distance_threshold``, drawn on the distance plot [m].
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter
    from PIL import Image

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 5.2), sharex=True)
    for axis, column, scale, label in (
        (top, "success_rate", 100.0, "success rate [%]"),
        (bottom, "final_distance_m", 100.0, "final distance [cm]"),
    ):
        b = band(points, column)
        axis.plot(b.steps, b.median * scale, color="C0", label="median over seeds")
        axis.fill_between(b.steps, b.low * scale, b.high * scale, color="C0", alpha=0.25,
                          label="min-max over seeds")  # fmt: skip
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
    top.set_ylim(-2, 102)
    line = bottom.axhline(threshold_m * 100.0, color="k", linestyle="--", linewidth=0.8,
                          label=f"distance_threshold {threshold_m * 100:g} cm")  # fmt: skip
    bottom.set_yscale("log")
    bottom.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    bottom.yaxis.set_major_formatter(FormatStrFormatter("%g"))
    bottom.yaxis.set_minor_formatter(NullFormatter())
    bottom.legend(handles=[line], loc="lower left", fontsize=8)
    bottom.set_xlabel("env steps")
    top.legend(loc="lower right", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    Image.open(path).convert("RGB").quantize(256).save(path, optimize=True)  # as make pictures
