"""Record the metrics of every shipped scenario, alone and in a batch, as the golden files.

Run from the repository root, only when a change of results is intended, or after a dependency
bump changed the toolchain that decides the bits (``make lock``; say why in the commit):
``.venv/bin/python -m tests.sim.golden.record``. Each file records that toolchain
(:func:`tests.sim.golden.compare.toolchain`); ``tests/sim/test_golden.py`` compares against them.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from ikservo.sim.loop.planned import run
from ikservo.sim.metrics.compute import compute, ee_track
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import load_scenario, shipped
from tests.sim.golden.compare import toolchain

FOLDER = Path(__file__).parent
BATCHES = {"disturbance_pulse": 3, "circle": 2}  # scenarios also recorded as a batch of N
TIMINGS = ("wall_seconds", "realtime_factor", "plan_seconds")  # not reproducible


def _digest(x: Any) -> str:
    return hashlib.sha256(np.ascontiguousarray(x, dtype=np.float64).tobytes()).hexdigest()[:16]


def metrics_of(name: str, nsim: int) -> list[dict[str, Any]]:
    """The per-simulation metrics of a shipped scenario, timings left out.

    Each also carries digests of the measured joint trajectory and the applied torque, (K, n)
    each, so that a change below the metrics' resolution shows too.
    """
    data = run(make_plan(load_scenario(name)), nsim)
    out = []
    for i, m in enumerate(compute(data, ee_track(data))):
        kept = {k: v for k, v in m.items() if k not in TIMINGS}
        kept["digests"] = {
            "q": _digest(data.q[i]),
            "qd": _digest(data.qd[i]),
            "tau": _digest(data.servo.tau[i]),
        }
        out.append(kept)
    return out


def cases() -> list[tuple[str, int]]:
    """(scenario, simulations) of every golden file."""
    return [(name, 1) for name in sorted(shipped())] + sorted(BATCHES.items())


def path_of(name: str, nsim: int) -> Path:
    """The golden file of a case."""
    return FOLDER / f"{name}{'' if nsim == 1 else f'_x{nsim}'}.json"


def main() -> None:
    """Write every golden file."""
    for name, nsim in cases():
        record = {"toolchain": toolchain(), "runs": metrics_of(name, nsim)}
        path_of(name, nsim).write_text(json.dumps(record, indent=1) + "\n")
        print(f"wrote {path_of(name, nsim)}")


if __name__ == "__main__":
    main()
