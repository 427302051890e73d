"""The reach env's step rate in this checkout against another one (e.g. main), in the same run.

Each round runs, in a fresh process per checkout (its own ``.venv``), the same seeded loop of
random actions through ``gymnasium.make`` (``ikservo/PumaReach-v0`` defaults, so both checkouts
run the same task) and ``gymnasium.make_vec`` (N = 16); the rounds alternate checkouts, so the
machine's load falls on both alike. Printed: each checkout's median env steps/s and the ratio
this / baseline (median and range over the rounds).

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
start = time.perf_counter()
for a in actions:
    out = env.step(a)
    if kind == "single" and (out[2] or out[3]):
        env.reset()
print(steps / (time.perf_counter() - start))
"""


def rate(checkout: Path, kind: str, steps: int) -> float:
    """Env steps/s of ``checkout``'s env (``kind``: single or vector), in a fresh process."""
    python = checkout / ".venv" / "bin" / "python"
    out = subprocess.run(
        ["nice", str(python), "-c", CODE, kind, str(steps)], cwd=checkout, check=True,
        capture_output=True, text=True,
    )  # fmt: skip
    return float(out.stdout.split()[-1])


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
        ratios = [t / b for t, b in zip(this, base, strict=True)]
        print(
            f"{kind:6s}: baseline {statistics.median(base):8,.0f} env steps/s, this "
            f"{statistics.median(this):8,.0f}; ratio median {statistics.median(ratios):.3f} "
            f"(range {min(ratios):.3f}-{max(ratios):.3f}, {args.rounds} rounds)"
        )


if __name__ == "__main__":
    main()
