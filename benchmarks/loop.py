"""The full loop against bare MuJoCo stepping on the same model, measured in the same run.

Baselines: a bare ``mj_step`` loop (one simulation) and a bare ``mujoco.batch`` step (64).
The full loop is the shipped ``circle`` scenario: closed-form IK at 1 kHz (planned before the
loop), the PID servo at 1 kHz with inverse-dynamics feedforward, and the recording. Ratios are
step rates (loop / bare): 1.0 would be as fast as bare stepping. Also printed: the tracking error
with and without feedforward, and what the recording adds to a run.

Run: ``.venv/bin/python benchmarks/loop.py``
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import mujoco.batch

# Run as a script, this folder comes first on sys.path and benchmarks/ik.py would shadow the ik
# package: put the repository root there instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])
from benchmarks._timing import per_call_seconds
from sim import metrics, recording
from sim.loop import run
from sim.plan import make_plan
from sim.scenario import load_scenario, to_tables
from sim.schema import dump_toml

MEASURED_BIAS = ['servo.feedforward.bias="measured"']


def _best(f: Callable[[], object], repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    """Print the tables."""
    base = make_plan(load_scenario("circle"))
    model = base.loaded.model
    data = mujoco.MjData(model)
    data.qpos[:] = base.q0
    bare = per_call_seconds(lambda: mujoco.mj_step(model, data), number=5000)
    batch = mujoco.batch.Batch(model, 64, nthread=0)
    batch.bind("qpos")[:] = base.q0
    bare64 = per_call_seconds(batch.step, number=200, repeat=5)
    print(f"bare mj_step: {bare * 1e6:.2f} us; bare mujoco.batch step of 64: {bare64 * 1e6:.1f} us")
    print(f"{'loop (circle, closed-form IK at 1 kHz)':<58} {'us/step':>8} {'x bare rate':>11}")
    walls = {}
    for label, overrides, nsim, ref in (
        ("1 sim, bias at the desired state (shipped)", [], 1, bare),
        ("1 sim, bias at the measured state", MEASURED_BIAS, 1, bare),
        ("64 sims, bias at the desired state (shipped)", [], 64, bare64),
        ("64 sims, bias at the measured state", MEASURED_BIAS, 64, bare64),
    ):
        plan = make_plan(load_scenario("circle", overrides))
        run(plan, nsim)  # warm up
        wall = min(run(plan, nsim).wall_seconds for _ in range(3))
        walls[label] = wall
        per_step = wall / (base.t_ik.size)
        print(f"{label:<58} {per_step * 1e6:8.1f} {ref / per_step:11.2f}")

    scenario = load_scenario("circle")
    toml = dump_toml(to_tables(scenario))
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs/benchmark")
    out.mkdir(parents=True, exist_ok=True)
    state: dict[str, Any] = {}

    def simulate() -> None:
        plan = make_plan(scenario)
        d = run(plan)
        ee = metrics.ee_track(d)
        state.update(data=d, ee=ee, metrics=metrics.compute(d, ee))

    def record() -> None:
        paths: list[Path | None] = [out / "recording.rrd"]
        recording.write(state["data"], state["metrics"], toml, paths, ["bench"], state["ee"])

    simulate()
    record()  # the first recording of a process starts rerun's threads (about 0.4 s, once)
    t_run, t_rec = _best(simulate), _best(record)
    print(
        f"recording: {t_rec * 1e3:.0f} ms for a {t_run * 1e3:.0f} ms run (plan + loop + metrics): "
        f"+{t_rec / t_run:.0%}"
    )
    with_recording = (walls["1 sim, bias at the desired state (shipped)"] + t_rec) / base.t_ik.size
    print(
        f"1 sim, shipped default, loop + recording: {with_recording * 1e6:.1f} us/step, "
        f"{bare / with_recording:.2f}x the bare step rate"
    )
    print(f"{'tracking the circle (0.25 m/s peak)':<58} {'RMS mm':>8} {'max mm':>8}")
    off = ['servo.feedforward.bias="off"', "servo.feedforward.inverse_dynamics=false"]
    for label, overrides in (
        ("PID + velocity reference + inverse dynamics (shipped)", []),
        ("PID + velocity reference + inverse dynamics, bias at measured q", MEASURED_BIAS),
        (
            "PID + velocity reference + bias at the measured q only",
            [*MEASURED_BIAS, "servo.feedforward.inverse_dynamics=false"],
        ),
        ("PID + velocity reference, no feedforward", off),
        ("PID alone (setpoints only)", [*off, "servo.velocity_reference=false"]),
    ):
        d = run(make_plan(load_scenario("circle", overrides)))
        (m,) = metrics.compute(d)
        rms, peak = m["ee_position_rms_m"] * 1e3, m["ee_position_max_m"] * 1e3
        print(f"{label:<58} {rms:8.4f} {peak:8.4f}")


if __name__ == "__main__":
    main()
