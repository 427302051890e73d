"""The reach env's step rate against bare MuJoCo stepping of the same model, in the same run.

Baselines, measured here: a bare ``mj_step`` loop and a bare ``mujoco.batch`` step of N = 16
simulations (on as many threads as the env's loop uses) of the env's PUMA 560 model, and
gymnasium's ``Reacher-v5`` (``gymnasium[mujoco]``, a test extra) against bare ``mj_step`` on its
own model. Each env runs random actions through ``gymnasium.make`` / ``make_vec`` (with their
wrappers and autoreset) and is counted in physics steps per second: env steps/s times the
physics steps per env step (``control_dt / timestep`` = 40 here; Reacher's ``frame_skip`` = 2).
The ratio to bare stepping of the same model is what the targets are set on: single env ≥ 0.3x,
vector env (N = 16) ≥ 0.6x. Every figure is the median of ``REPEATS`` interleaved rounds.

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


def main() -> None:
    """Measure every rate in interleaved rounds and print them with their ratios."""
    model = load("puma560").model
    q0 = keyframe_qpos(model, "home")
    single = gym.make(ENV_ID)
    ticks = single.unwrapped.core.ticks  # type: ignore[attr-defined]
    vector = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point")
    runs: dict[str, Callable[[], int]] = {
        "bare mj_step (PUMA 560)": _bare_step(model, q0),
        f"bare mujoco.batch N={N} (PUMA 560)": _bare_batch(model, q0, ticks),
        "PumaReach-v0": _env_steps(single, ticks),
        f"PumaReach-v0 vector N={N}": _vector_steps(vector, ticks),
    }
    try:
        reacher = gym.make("Reacher-v5")
        frame_skip = int(reacher.unwrapped.frame_skip)  # type: ignore[attr-defined]
        base = reacher.unwrapped
        runs["bare mj_step (Reacher)"] = _bare_step(base.model, base.init_qpos)  # type: ignore[attr-defined]
        runs["Reacher-v5"] = _env_steps(reacher, frame_skip)
    except Exception as exc:  # gymnasium[mujoco] missing: imageio
        print(f"Reacher-v5 left out ({exc}); it is in the test extra: make test")
    samples: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(REPEATS):
        for name, run in runs.items():
            samples[name].append(_rate(run))
    rate = {name: statistics.median(v) for name, v in samples.items()}
    baseline = {
        "PumaReach-v0": "bare mj_step (PUMA 560)",
        f"PumaReach-v0 vector N={N}": f"bare mujoco.batch N={N} (PUMA 560)",
        "Reacher-v5": "bare mj_step (Reacher)",
    }
    per_env = {"PumaReach-v0": ticks, f"PumaReach-v0 vector N={N}": ticks * N}
    if "Reacher-v5" in rate:
        per_env["Reacher-v5"] = frame_skip
    print(f"physics steps per second, median of {REPEATS} interleaved rounds "
          f"({os.cpu_count()} cores, {ticks} physics steps per PumaReach step)")  # fmt: skip
    for name, value in rate.items():
        line = f"  {name:34s} {value:12,.0f} physics steps/s"
        if name in baseline:
            ratio = value / rate[baseline[name]]
            line += f"  {value / per_env[name]:9,.0f} env steps/s  {ratio:5.2f}x bare"
            if name in TARGETS:
                verdict = "meets" if ratio >= TARGETS[name] else "MISSES"
                line += f"  ({verdict} the {TARGETS[name]}x target)"
        print(line)


if __name__ == "__main__":
    main()
