"""The reach env's speed: physics steps against bare MuJoCo, and transitions against Reacher-v5.

Baselines, measured here: a bare ``mj_step`` loop and a bare ``mujoco.batch`` step of N = 16
simulations (on as many threads as the env's loop uses) of the env's PUMA 560 model, and
gymnasium's ``Reacher-v5`` (``gymnasium[mujoco]``, a test extra) against bare ``mj_step`` on its
own model. Each env runs random actions through ``gymnasium.make`` / ``make_vec`` (with their
wrappers and autoreset).

Two tables from the same rounds:

- physics steps per second: env steps/s times the physics steps per env step (``control_dt /
  timestep`` = 40 here; Reacher's ``frame_skip`` = 2), as a ratio to bare stepping of the same
  model; targets: single env >= 0.3x, vector env (N = 16) >= 0.6x;
- transitions per second, the unit RL users read (env steps times sub-envs: what a learner
  gets), of the single env, the native vector env (N = 16), ``Reacher-v5`` and gymnasium's
  ``SyncVectorEnv`` of 16 ``Reacher-v5``; each vector env's speed-up over its single env is the
  median and min-max of the rounds' ratios (the two are timed one after the other in each round).
  Target: the native vector env >= 2x the single env's transitions per second on 2 quiet cores.

Every figure is the median [min-max] of ``REPEATS`` rounds, each timing every env in turn
(alternated, so a busy spell hits all of them). The machine's load average (``uptime``) before
and after is printed with them: on shared cores the vector env's threads wait for the CPU, and
its speed-up shrinks toward 1x.

Run: ``.venv/bin/python benchmarks/env.py``
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import mujoco
import mujoco.batch
import numpy as np

sys.path[0] = str(Path(__file__).resolve().parents[1])  # the repository, not benchmarks/
import ikservo  # noqa: F401  (registers ikservo/PumaReach-v0)
from ikservo.models.loader import keyframe_qpos, load
from ikservo.sim.env import ENV_ID

N = 16
REPEATS = 7
TARGETS = {"PumaReach-v0": 0.3, f"PumaReach-v0 vector N={N}": 0.6}


def _rate(fn: Callable[[], int], seconds: float = 0.4) -> float:
    """Calls of ``fn`` for about ``seconds``; return its units (the sum of returns) per second."""
    fn()  # warm up
    done, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        done += fn()
    return done / elapsed


def _bare_step(model: mujoco.MjModel, q0: np.ndarray) -> Callable[[], int]:
    data = mujoco.MjData(model)
    data.qpos[:] = q0

    def run() -> int:
        for _ in range(200):
            mujoco.mj_step(model, data)
        return 200

    return run


def _bare_batch(model: mujoco.MjModel, q0: np.ndarray, nstep: int) -> Callable[[], int]:
    batch = mujoco.batch.Batch(model, N, nthread=min(N, os.cpu_count() or 1))
    batch.bind("qpos")[:] = q0

    def run() -> int:
        batch.step(nstep=nstep)
        return N * nstep

    return run


def _env_steps(env: gym.Env, per_step: int, seed: int = 0) -> Callable[[], int]:
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(64)]
    k = 0

    def run() -> int:
        nonlocal k
        for _ in range(20):
            _, _, terminated, truncated, _ = env.step(actions[k % 64])
            k += 1
            if terminated or truncated:
                env.reset()
        return 20 * per_step

    return run


def _vector_steps(env: gym.vector.VectorEnv, per_step: int) -> Callable[[], int]:
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(16)]
    k = 0

    def run() -> int:
        nonlocal k
        for _ in range(5):
            env.step(actions[k % 16])
            k += 1
        return 5 * N * per_step

    return run


SINGLE, VECTOR = "PumaReach-v0", f"PumaReach-v0 vector N={N}"
REACHER, REACHER_VECTOR = "Reacher-v5", f"Reacher-v5 SyncVectorEnv N={N}"
SPEEDUP_TARGET = 2.0  # the native vector env's transitions/s over the single env's


def _spread(values: list[float], fmt: str = ",.0f") -> str:
    """``median [min-max]`` of values."""
    return f"{statistics.median(values):{fmt}} [{min(values):{fmt}}-{max(values):{fmt}}]"


def _load() -> str:
    """The 1, 5 and 15 minute load averages, as ``uptime`` prints them."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    """Measure every rate in alternated rounds and print both tables."""
    model = load("puma560").model
    q0 = keyframe_qpos(model, "home")
    single = gym.make(ENV_ID)
    ticks = single.unwrapped.core.ticks  # type: ignore[attr-defined]
    vector = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point")
    runs: dict[str, Callable[[], int]] = {
        "bare mj_step (PUMA 560)": _bare_step(model, q0),
        f"bare mujoco.batch N={N} (PUMA 560)": _bare_batch(model, q0, ticks),
        SINGLE: _env_steps(single, ticks),
        VECTOR: _vector_steps(vector, ticks),
    }
    per_transition = {SINGLE: ticks, VECTOR: ticks}  # physics steps per transition
    try:
        reacher = gym.make(REACHER)
        frame_skip = int(reacher.unwrapped.frame_skip)  # type: ignore[attr-defined]
        base = reacher.unwrapped
        runs["bare mj_step (Reacher)"] = _bare_step(base.model, base.init_qpos)  # type: ignore[attr-defined]
        runs[REACHER] = _env_steps(reacher, frame_skip)
        sync = gym.make_vec(REACHER, num_envs=N, vectorization_mode="sync")
        runs[REACHER_VECTOR] = _vector_steps(sync, frame_skip)
        per_transition |= {REACHER: frame_skip, REACHER_VECTOR: frame_skip}
    except Exception as exc:  # gymnasium[mujoco] missing: imageio
        print(f"Reacher-v5 left out ({exc}); it is in the test extra: make test")
    load_before = _load()
    samples: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(REPEATS):
        for name, run in runs.items():
            samples[name].append(_rate(run))
    load_after = _load()
    rate = {name: statistics.median(v) for name, v in samples.items()}
    baseline = {
        SINGLE: "bare mj_step (PUMA 560)",
        VECTOR: f"bare mujoco.batch N={N} (PUMA 560)",
        REACHER: "bare mj_step (Reacher)",
    }
    per_env = {SINGLE: ticks, VECTOR: ticks * N, REACHER: per_transition.get(REACHER, 1)}
    print(f"physics steps per second, median of {REPEATS} alternated rounds "
          f"({os.cpu_count()} cores, {ticks} physics steps per PumaReach step)")  # fmt: skip
    for name, value in rate.items():
        if name == REACHER_VECTOR:
            continue
        line = f"  {name:34s} {value:12,.0f} physics steps/s"
        if name in baseline:
            ratio = value / rate[baseline[name]]
            line += f"  {value / per_env[name]:9,.0f} env steps/s  {ratio:5.2f}x bare"
            if name in TARGETS:
                verdict = "meets" if ratio >= TARGETS[name] else "MISSES"
                line += f"  ({verdict} the {TARGETS[name]}x target)"
        print(line)
    print(f"\ntransitions per second (env steps x sub-envs), median [min-max] of {REPEATS} "
          f"alternated rounds; load average {load_before} before, {load_after} after")  # fmt: skip
    ones = {VECTOR: SINGLE, REACHER_VECTOR: REACHER}
    for name, step in per_transition.items():
        line = f"  {name:34s} {_spread([v / step for v in samples[name]]):>26s} transitions/s"
        if name in ones:
            ratios = [v / o for v, o in zip(samples[name], samples[ones[name]], strict=True)]
            line += f"  {_spread(ratios, '.2f')}x the single env"
            if name == VECTOR:
                verdict = "meets" if statistics.median(ratios) >= SPEEDUP_TARGET else "MISSES"
                line += f" ({verdict} the {SPEEDUP_TARGET:g}x target)"
        print(line)


if __name__ == "__main__":
    main()
