"""Start-up: whole commands against ``python -c "import mujoco, numpy"`` measured in the same run.

Each command runs as a user runs it (a fresh process, warm caches: the numba kernels compiled at
install), 5 times interleaved with the baseline so that both see the same machine load; the table
gives each command's median wall time and its ratio to the baseline's median, with the spread of
the per-round ratios. Targets (issue 17): ``--help`` <= 1.5x, ``ik`` <= 3x, ``run circle
--no-record`` <= 5x, ``run circle`` <= 7x. Last, what the recording adds to the whole ``ikservo
run circle`` (its recording process, :mod:`ikservo.sim.runs.background_recording`, included): target
<= 10%.

Run: ``.venv/bin/python benchmarks/startup.py``
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROUNDS = 5
BIN = Path(sys.executable).parent


def _seconds(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    """Print the table."""
    ikservo = str(BIN / "ikservo")
    with tempfile.TemporaryDirectory() as tmp:
        commands = {
            'python -c "import mujoco, numpy"': [sys.executable, "-c", "import mujoco, numpy"],
            "ikservo --help": [ikservo, "--help"],
            "ikservo ik puma560 --pose 0.4 0.15 0.3 0 90 0": [
                ikservo, "ik", "puma560", "--pose", "0.4", "0.15", "0.3", "0", "90", "0",
            ],
            "ikservo run circle --no-record": [
                ikservo, "run", "circle", "--no-record", "--out", f"{tmp}/a",
            ],
            "ikservo run circle": [ikservo, "run", "circle", "--out", f"{tmp}/b"],
        }  # fmt: skip
        targets = {"ikservo --help": 1.5, "ikservo run circle --no-record": 5.0,
                   "ikservo run circle": 7.0}  # fmt: skip
        times: dict[str, list[float]] = {label: [] for label in commands}
        for argv in commands.values():
            _seconds(argv)  # warm the file system caches
        for _ in range(ROUNDS):
            for label, argv in commands.items():
                times[label].append(_seconds(argv))
    base = times['python -c "import mujoco, numpy"']
    print(f"{'command':<52} {'median s':>9} {'x baseline':>11} {'[min-max]':>12} {'target':>7}")
    for label, samples in times.items():
        ratios = [t / b for t, b in zip(samples, base, strict=True)]
        target = targets.get(label, 3.0 if label.startswith("ikservo ik") else None)
        print(
            f"{label:<52} {statistics.median(samples):9.2f} {statistics.median(ratios):11.2f} "
            f"{f'[{min(ratios):.2f}-{max(ratios):.2f}]':>12} "
            f"{'' if target is None else f'<= {target:g}':>7}"
        )
    pairs = zip(times["ikservo run circle"], times["ikservo run circle --no-record"], strict=True)
    added = [r / b - 1 for r, b in pairs]
    print(
        f"the recording adds {statistics.median(added):+.1%} [{min(added):+.0%} to "
        f"{max(added):+.0%}] to the whole command (the rounds' ratios; target <= 10%)"
    )


if __name__ == "__main__":
    main()
