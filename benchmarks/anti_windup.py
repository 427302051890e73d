"""Anti-windup modes on scenarios whose torques saturate, against MuJoCo-free baselines in one run.

Each scenario runs with every anti-windup mode of the servo (none, clamp, conditional,
back-calculation with T_t = √(T_i·T_d) from the gains, Åström-Hägglund's rule); the table gives
the end-effector position error (RMS and max over the path window, and RMS over the whole run)
and the share of servo ticks in which some joint saturated. Lower is better; the best mode per
scenario is marked. The servo's default is the mode that wins here.

Run: ``.venv/bin/python benchmarks/anti_windup.py``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

# Run as a script, this folder comes first on sys.path and benchmarks/ik.py would shadow the ik
# package: put the repository root there instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])
from ikservo.controllers.pid import AntiWindup
from ikservo.sim.loop.planned import run
from ikservo.sim.metrics.compute import compute, ee_track
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import load_scenario

WRENCH = 'disturbance=[{type="wrench", time=1.5, duration=0.3, force=[0.0, 0.0, -250.0]}]'
PAYLOAD = 'disturbance=[{type="payload", time=1.5, mass_kg=25.0}]'
SCENARIOS = (
    ("circle at 1.5 m/s peak", "circle", ["trajectory.duration=0.785"]),
    ("figure-eight at 1.7 m/s peak", "figure_eight", ["trajectory.duration=1.2"]),
    ("hold, 250 N push for 0.3 s", "payload_step", [WRENCH, "duration=3.0"]),
    ("hold, 25 kg payload dropped on", "payload_step", [PAYLOAD]),
)


def _row(name: str, overrides: list[str]) -> dict[str, float]:
    data = run(make_plan(load_scenario(name, overrides)))
    ee = ee_track(data)
    (m,) = compute(data, ee)
    saturated = float(np.nanmean(np.nanmax(data.servo.saturated[0], axis=1)))
    whole = float(np.sqrt(np.nanmean(ee.position[0] ** 2)))
    return {"rms": m["ee_position_rms_m"], "max": m["ee_position_max_m"], "whole": whole,
            "saturated": saturated}  # fmt: skip


def main() -> None:
    """Print one table per scenario."""
    for label, name, overrides in SCENARIOS:
        rows = {
            mode.value: _row(name, [*overrides, f'servo.anti_windup="{mode.value}"'])
            for mode in AntiWindup
        }
        best = min(rows, key=lambda k: rows[k]["whole"])
        print(f"\n{label}  ({name} {' '.join(overrides)})")
        print(f"{'anti-windup':<18} {'path RMS mm':>11} {'path max mm':>11} {'run RMS mm':>10} "
              f"{'saturated':>9}")  # fmt: skip
        for mode, r in rows.items():
            mark = "  <- best" if mode == best else ""
            print(
                f"{mode:<18} {r['rms'] * 1e3:11.3f} {r['max'] * 1e3:11.3f} "
                f"{r['whole'] * 1e3:10.3f} {r['saturated']:9.1%}{mark}"
            )


if __name__ == "__main__":
    main()
