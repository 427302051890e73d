"""SAC + HER learning curves on the reach envs: success rate and final distance against env steps.

Trains stable-baselines3's SAC with hindsight experience replay on an env id for a budget of env
steps, once per seed, with ``examples/reach_sb3.py``'s settings (``make_model``: the RL Baselines3
Zoo's FetchReach hyperparameters, one env, a gradient step per env step). Every ``--eval-every``
env steps (and before training) the deterministic policy runs one episode per goal of a fixed,
seeded goal set (``benchmarks/_learn_curve.py``: drawn by the env from seed 20000, passed back
through ``reset(options={"goal": ...})``); an episode succeeds when its last step's
``info["is_success"]`` is set. Writes

- ``<out>/learn_<name>.csv``: env id, seed, step, success rate, mean final distance [m] (and
  angle [rad] for pose goals), wall time [s], a row per seed and evaluation;
- ``docs/images/learn_<name>.png``: success rate and final distance against env steps, median
  and min-max over the seeds;

and prints a summary. Seeds run in parallel processes (``--jobs``), each on one torch thread: the
networks are 64 x 64, and a second thread costs more than it gives (``--threads`` to measure).

Needs the ``rl`` extra (not in ``make test``, not in CI)::

    make rl
    nice .venv/bin/python benchmarks/learn.py ikservo/PumaReach-v1 --steps 20000 --eval-every 2000 \
        --seeds 0 1 2 --jobs 3     # the README's 5 cm curve (make learn: all three)

Arguments are checked before anything trains; a mistake is one line naming it, exit code 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

if sys.path[0] == str(Path(__file__).resolve().parent):  # run as a script: the repository first
    sys.path[0] = str(Path(__file__).resolve().parents[1])
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym

import ikservo  # noqa: F401  (registers the env ids)
from benchmarks._learn_curve import CurvePoint, goal_set, plot, read_csv, summary, write_csv

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data"  # the CSVs
IMAGES = ROOT / "docs" / "images"  # the PNGs, beside make pictures'


@dataclass(frozen=True)
class Plan:
    """What to train and where to write it, checked (:func:`read_plan`).

    Attributes:
        env_id: a registered gymnasium id (``ikservo/...``).
        steps: the budget: env steps per seed.
        seeds: training seeds, distinct, >= 0.
        eval_every: env steps between evaluations.
        eval_goals: goals in the evaluation set.
        jobs: seeds trained at once (processes).
        threads: torch threads per process.
        csv: the CSV written.
        png: the PNG written.
        replot: the PNG and summary from the CSV, no training.
    """

    env_id: str
    steps: int
    seeds: tuple[int, ...]
    eval_every: int
    eval_goals: int
    jobs: int
    threads: int
    csv: Path
    png: Path
    replot: bool = False


def parser() -> argparse.ArgumentParser:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("env_id", help="a registered id, e.g. ikservo/PumaReach-v1")
    p.add_argument("--steps", type=int, default=20_000, help="env steps per seed (budget)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds")
    p.add_argument("--eval-every", type=int, default=1000, help="env steps between evaluations")
    p.add_argument("--eval-goals", type=int, default=50, help="goals in the evaluation set")
    jobs = min(2, os.cpu_count() or 1)
    p.add_argument("--jobs", type=int, default=jobs, help=f"seeds trained at once (default {jobs})")
    p.add_argument("--threads", type=int, default=1, help="torch threads per process")
    p.add_argument("--name", default="", help="names the outputs (default: from the id)")
    p.add_argument("--out", type=Path, default=DATA, help="the CSV's folder (default docs/data)")
    p.add_argument("--png", type=Path, default=None, help="the PNG (default docs/images/...)")
    replot = "train nothing: the PNG and summary from the CSV already written"
    p.add_argument("--replot", action="store_true", help=replot)
    return p


def read_plan(argv: Sequence[str] | None = None) -> Plan:
    """Parse and check the command line; a mistake exits with code 2 and one line naming it."""
    p = parser()
    a = p.parse_args(argv)
    if a.env_id not in gym.registry:
        ours = sorted(k for k in gym.registry if k.startswith("ikservo/"))
        p.error(f"env_id: {a.env_id!r} is not registered; allowed: {', '.join(ours)}")
    counts = {"--steps": a.steps, "--eval-every": a.eval_every, "--eval-goals": a.eval_goals,
              "--jobs": a.jobs, "--threads": a.threads}  # fmt: skip
    for flag, value in counts.items():
        if value < 1:
            p.error(f"{flag}: {value} is not allowed; allowed: an integer >= 1")
    if a.eval_every > a.steps:
        p.error(f"--eval-every: {a.eval_every} is more than --steps {a.steps}; allowed: <= it")
    if min(a.seeds) < 0 or len(set(a.seeds)) != len(a.seeds):
        p.error(f"--seeds: {a.seeds} is not allowed; allowed: distinct integers >= 0")
    name = a.name or a.env_id.split("/")[-1]
    if not name.replace("-", "").replace("_", "").replace(".", "").isalnum():
        p.error(f"--name: {name!r} is not allowed; allowed: letters, digits, '-', '_', '.'")
    png = a.png if a.png is not None else IMAGES / f"learn_{name}.png"
    csv = a.out / f"learn_{name}.csv"
    if a.replot and not (csv.is_file() or any(part_of(csv, k).is_file() for k in a.seeds)):
        p.error(f"--replot: {csv} does not exist; allowed: after a run wrote it")
    return Plan(a.env_id, a.steps, tuple(a.seeds), a.eval_every, a.eval_goals, a.jobs, a.threads,
                csv, png, a.replot)  # fmt: skip


def threshold(env_id: str) -> float:
    """The id's ``distance_threshold`` [m], as its env has it."""
    env = gym.make(env_id)
    value = float(env.unwrapped.config.distance_threshold)  # type: ignore[attr-defined]
    env.close()
    return value


def part_of(csv: Path, seed: int) -> Path:
    """Where a seed trained in its own process writes its points as it goes."""
    return csv.with_name(f"{csv.stem}.seed{seed}.csv")


def train_apart(plan: Plan, seed: int) -> list[CurvePoint]:
    """:func:`train` in a worker process: its points go to its own part file as it goes."""
    return train(plan, seed, [], part_of(plan.csv, seed))


def train(
    plan: Plan, seed: int, written: list[CurvePoint] | None = None, path: Path | None = None
) -> list[CurvePoint]:  # fmt: skip
    """Train one seed for the budget, evaluating on the goal set as it goes; the curve's points.

    Args:
        plan: what to train.
        seed: the training seed.
        written: the points to write before this seed's (the seeds before, in one process);
            with it, the CSV is rewritten after every evaluation, so an interrupted run keeps
            its curve so far.
        path: where to write them (default: the plan's CSV).
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from benchmarks._learn_curve import evaluate
    from examples.reach_sb3 import make_model

    torch.set_num_threads(plan.threads)
    goals = goal_set(plan.env_id, plan.eval_goals)
    eval_env = gym.make(plan.env_id)
    model = make_model(gym.make(plan.env_id), seed)
    start = time.perf_counter()
    points: list[CurvePoint] = []

    def record(step: int) -> None:
        rate, dist, angle = evaluate(model, eval_env, goals)
        wall = time.perf_counter() - start
        points.append(CurvePoint(plan.env_id, seed, step, rate, dist, angle, wall))
        if written is not None:
            write_csv(path or plan.csv, written + points)
        print(f"  {plan.env_id} seed {seed} step {step}: success {rate:.0%}, "
              f"final distance {dist * 100:.2f} cm ({wall:.0f} s)", flush=True)  # fmt: skip

    class Every(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % plan.eval_every == 0:
                record(self.num_timesteps)
            return True

    record(0)
    model.learn(total_timesteps=plan.steps, callback=Every())
    if points[-1].step != plan.steps:
        record(plan.steps)
    eval_env.close()
    return points


def main(argv: Sequence[str] | None = None) -> None:
    """Check the arguments, train every seed, write the CSV and PNG, print the summary."""
    plan = read_plan(argv)
    if plan.replot:
        parts = [part_of(plan.csv, seed) for seed in plan.seeds]
        saved = read_csv(plan.csv) if plan.csv.is_file() else []
        saved += [p for part in parts if part.is_file() for p in read_csv(part)]
        seeds = sorted({p.seed for p in saved})
        plot(saved, plan.png, f"{plan.env_id}: SAC + HER, seeds {seeds}", threshold(plan.env_id))
        print(summary(saved, max(p.step for p in saved)))
        return
    jobs = min(plan.jobs, len(plan.seeds))
    print(f"{plan.env_id}: {len(plan.seeds)} seed(s) x {plan.steps} env steps, "
          f"{jobs} at once, {plan.threads} torch thread(s) each", flush=True)  # fmt: skip
    points: list[CurvePoint] = []
    if jobs == 1:
        for seed in plan.seeds:
            points += train(plan, seed, points)
    else:
        with ProcessPoolExecutor(jobs, mp_context=get_context("spawn")) as pool:
            for curve in pool.map(train_apart, [plan] * len(plan.seeds), plan.seeds):
                points += curve
    write_csv(plan.csv, points)
    for seed in plan.seeds:
        part_of(plan.csv, seed).unlink(missing_ok=True)
    plot(
        points,
        plan.png,
        f"{plan.env_id}: SAC + HER, seeds {list(plan.seeds)}",
        threshold(plan.env_id),
    )
    print(summary(points, plan.steps))
    shown = [p.relative_to(ROOT) if p.is_relative_to(ROOT) else p for p in (plan.csv, plan.png)]
    print(f"wrote {shown[0]}, {shown[1]}")


if __name__ == "__main__":
    main()
