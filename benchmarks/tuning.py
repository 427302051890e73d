"""Tuning throughput against bare ``mujoco.batch`` stepping of the same model, in the same run.

The figure is physics steps per second. The baseline steps the model bare in a
``mujoco.batch.Batch`` of the tuning batch's size, 100 steps per call, on every core (its best
rate: no servo, no setpoints, no metrics). The tuning run is :func:`sim.tune` as ``ikservo tune``
runs it: the default space, objective and TPE sampler, the journal-file storage in a fresh
folder, B trials per batched simulation, every trial on the scenarios below; its rate counts the
physics steps of the trials per wall second of the worker loop — sampler, storage, heartbeat,
metrics and objective included (the planning, baselines and outputs before and after are not).
Bare and tuning runs alternate, and each rate is the median of its repeats (the machine is
shared). Target: ratio >= 0.6.

Run: ``.venv/bin/python benchmarks/tuning.py``
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import mujoco.batch
import numpy as np

sys.path[0] = str(Path(__file__).resolve().parents[1])  # benchmarks/ik.py would shadow ik
import optuna

from ikservo import sim
from ikservo.sim.loop.planned import run
from ikservo.sim.planning.plan import Plan, make_plan
from ikservo.sim.scenario.scenario import load_scenario

SCENARIOS = ["circle", "payload_step", "disturbance_pulse"]  # 7.2 + 4 + 3 s per trial
TRIALS, BATCH, REPEATS = 48, 16, 3
TARGET = 0.6


def bare_rate(model: mujoco.MjModel, q0: np.ndarray, nsim: int, steps: int) -> float:
    """Bare mujoco.batch steps per second for nsim simulations (100 steps per call)."""
    batch = mujoco.batch.Batch(model, nsim, nthread=os.cpu_count() or 1)
    batch.bind("qpos")[:] = q0
    batch.step(nstep=100)
    start = time.perf_counter()
    for _ in range(steps // (100 * nsim)):
        batch.step(nstep=100)
    return (steps // (100 * nsim)) * 100 * nsim / (time.perf_counter() - start)


def loop_rate(plans: list[Plan], nsim: int) -> float:
    """The closed loop alone (sim.loop.planned.run, no sampler or metrics), steps per second."""
    steps = seconds = 0.0
    for plan in plans:
        data = run(plan, nsim)
        steps += data.q.shape[0] * data.q.shape[1] * plan.timeline.rates.substeps
        seconds += data.wall_seconds
    return steps / seconds


def tuning_rate(folder: Path, trials: int, batch: int) -> tuple[float, float]:
    """(physics steps per second of the worker loop, seconds per trial of it)."""
    shutil.rmtree(folder, ignore_errors=True)
    result = sim.tune(SCENARIOS, trials, batch=batch, out=folder, seed=0, say=lambda s: None)
    p = result.progress
    return p.steps_per_second, p.physics_steps / p.steps_per_second / p.told


def main() -> None:
    """Print the table."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    plans = [make_plan(load_scenario(s)) for s in SCENARIOS]
    plan = plans[0]
    model = plan.loaded.model
    scratch = Path(tempfile.mkdtemp(prefix="ikservo-tune-bench-"))
    sim.tune(SCENARIOS, BATCH, batch=BATCH, out=scratch / "warm", say=lambda s: None)  # caches
    bare, loop, tuned, per_trial = [], [], [], []
    for r in range(REPEATS):
        bare.append(bare_rate(model, plan.q0, BATCH, 2_000_000))
        loop.append(loop_rate(plans, BATCH))
        rate, seconds = tuning_rate(scratch / f"run{r}", TRIALS, BATCH)
        tuned.append(rate)
        per_trial.append(seconds)
    shutil.rmtree(scratch)
    b, t = float(np.median(bare)), float(np.median(tuned))
    steps = sum(p.timeline.t_servo.size * p.timeline.rates.substeps for p in plans)
    print(
        f"model {plan.loaded.name}, {os.cpu_count()} cores; tuning scenarios {', '.join(SCENARIOS)}"
        f" ({steps} physics steps per trial); {TRIALS} trials, batch {BATCH}, TPE, journal file"
    )
    print(f"{'bare mujoco.batch step (' + str(BATCH) + ' simulations)':<52} {b:>12,.0f} steps/s")
    lr = float(np.median(loop))
    label = "closed loop alone (ikservo.sim.loop.planned.run, same batch)"
    print(f"{label:<52} {lr:>12,.0f} steps/s  ({lr / b:.2f}x bare)")
    print(
        f"{'tuning (sampler, storage, metrics included)':<52} {t:>12,.0f} steps/s"
        f"  ({np.median(per_trial) * 1e3:.0f} ms per trial)"
    )
    print(f"ratio tuning / bare: {t / b:.2f} (target >= {TARGET})")


if __name__ == "__main__":
    main()
