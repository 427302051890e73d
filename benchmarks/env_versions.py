"""The reach env's step rate in this checkout against another one (e.g. main), in the same run.

Each round runs, in a fresh process per checkout (its own ``.venv``), the same seeded loop of
random actions through ``gymnasium.make`` (``ikservo/PumaReach-v0`` defaults, so both checkouts
run the same task) and ``gymnasium.make_vec`` (N = 16); the rounds alternate checkouts, so the
machine's load falls on both alike. Printed: each checkout's median env steps per second of wall
time and of the process's CPU time (less disturbed by other processes on shared cores), and the
ratio this / baseline (median and range over the rounds).

Run: ``.venv/bin/python benchmarks/env_versions.py --baseline /work/main``
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
CODE = """
import sys, time, warnings
warnings.simplefilter("ignore")
import gymnasium as gym, numpy as np
import ikservo
kind, steps = sys.argv[1], int(sys.argv[2])
if kind == "single":
    env = gym.make("ikservo/PumaReach-v0")
else:
    env = gym.make_vec("ikservo/PumaReach-v0", num_envs=16, vectorization_mode="vector_entry_point")
env.action_space.seed(0)
actions = [env.action_space.sample() for _ in range(steps)]
env.reset(seed=0)
for a in actions[:50]:  # warm up
    out = env.step(a)
start, cpu = time.perf_counter(), time.process_time()
for a in actions:
    out = env.step(a)
    if kind == "single" and (out[2] or out[3]):
        env.reset()
print(steps / (time.perf_counter() - start), steps / (time.process_time() - cpu))
"""


def rate(checkout: Path, kind: str, steps: int) -> tuple[float, float]:
    """(wall, CPU) env steps per second of ``checkout``'s env (``kind``: single or vector).

    Measured in a fresh process of the checkout's own virtual environment.
    """
    python = checkout / ".venv" / "bin" / "python"
    out = subprocess.run(
        ["nice", str(python), "-c", CODE, kind, str(steps)], cwd=checkout, check=True,
        capture_output=True, text=True,
    )  # fmt: skip
    wall, cpu = out.stdout.split()[-2:]
    return float(wall), float(cpu)


def main() -> None:
    """Alternate the checkouts over the rounds; print the rates and their ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True, help="the other checkout")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--steps", type=int, default=2000, help="single-env steps per round")
    args = parser.parse_args()
    for kind, steps in (("single", args.steps), ("vector", args.steps // 8)):
        base, this = [], []
        for _ in range(args.rounds):
            base.append(rate(args.baseline, kind, steps))
            this.append(rate(HERE, kind, steps))
        for clock, i in (("wall", 0), ("CPU", 1)):
            b, t = [x[i] for x in base], [x[i] for x in this]
            ratios = [y / x for y, x in zip(t, b, strict=True)]
            print(
                f"{kind:6s} ({clock:4s}): baseline {statistics.median(b):7,.0f} env steps/s, this "
                f"{statistics.median(t):7,.0f}; ratio median {statistics.median(ratios):.3f} "
                f"(range {min(ratios):.3f}-{max(ratios):.3f}, {args.rounds} rounds)"
            )


if __name__ == "__main__":
    main()
