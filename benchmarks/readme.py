"""Rerun the benchmarks and rewrite the README's performance section from their output.

The section between ``<!-- perf:start -->`` and ``<!-- perf:end -->`` gets, for each benchmark
below, the command and what it printed (every figure there is a ratio against a baseline measured
in the same run). Nothing is typed by hand, so the README cannot drift from the code.

Run: ``.venv/bin/python benchmarks/readme.py`` (about 10 minutes on 2 cores).
"""

from __future__ import annotations

import datetime
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ("startup.py", "loop.py", "env.py", "tuning.py", "ik_peers.py", "recording.py")
START, END = "<!-- perf:start -->", "<!-- perf:end -->"


def section() -> str:
    """The performance section's body: each benchmark's command and output."""
    day = datetime.datetime.now(datetime.UTC).date().isoformat()
    parts = [f"Measured {day} on this machine (2 shared cores) by `benchmarks/readme.py`."]
    for name in BENCHMARKS:
        done = subprocess.run(
            [sys.executable, str(ROOT / "benchmarks" / name)],
            capture_output=True, text=True, cwd=ROOT, check=False,
        )  # fmt: skip
        text = done.stdout.strip() if done.returncode == 0 else f"failed: {done.stderr.strip()}"
        parts.append(f"`python benchmarks/{name}`:\n\n```\n{text}\n```")
    return "\n\n".join(parts)


def main() -> None:
    """Rewrite the section in README.md."""
    readme = ROOT / "README.md"
    body = section()  # first: the README is read after the benchmarks, with any edit made meanwhile
    head, rest = readme.read_text().split(START, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(f"{head}{START}\n{body}\n{END}{tail}")
    print(f"wrote the performance section of {readme}")


if __name__ == "__main__":
    main()
