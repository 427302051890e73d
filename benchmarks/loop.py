"""The closed loop against bare MuJoCo stepping on the same model, measured in the same run.

Baselines: a bare ``mj_step`` loop (one simulation) and a bare ``mujoco.batch`` step (64). Every
figure is a rate ratio, loop / bare (1.0: as fast as bare stepping), given as the median and the
spread (min-max) of 5 repeats, so that a change can be told from the machine's noise.

1. The fast path (``ClosedLoop.run``: K planned ticks per compiled call), the shipped ``circle``:
   closed-form IK at 1 kHz planned before, the servo at 1 kHz with inverse-dynamics feedforward.
   Beside it, the same ticks on MuJoCo's own ``mujoco.batch``: ``Batch.step`` per tick with the
   compiled PID (``controllers._servo_kernel.update``) over every simulation between the steps,
   driven from Python (the same bits: checked here); the loop's compiled tick replaces it.
2. The step API (``ClosedLoop.step``), per servo tick against the fast path per tick timed right
   before it, with 1, 4 and 40 ticks per call (40 is the reach env's 0.04 s control period).
   The setpoints are new arrays each call, which ``step`` copies; with one tick per call also
   written by the caller into ``loop.inputs``, and held there (the step API's own cost).
3. Whole runs (plan + loop + metrics, no recording), per physics step: what a user waits for.
   Against two baselines: the short-window one of sections 1-2 (the median of three batches of
   2000 or 50 steps), and as many bare steps as the run simulates, timed in one window right
   before it. A run of about a second is more exposed to the host's bursts than a window of a
   few milliseconds; the second baseline is exposed the same way.
4. Tracking of the circle by the feedforward options (EE position RMS and max, path window).
What the recording adds is ``benchmarks/recording.py``'s.

Run: ``.venv/bin/python benchmarks/loop.py``
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import mujoco.batch
import numpy as np

# Run as a script, this folder comes first on sys.path and benchmarks/ik.py would shadow the ik
# package: put the repository root there instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])
from benchmarks._timing import per_call_seconds
from ikservo.controllers import _servo_kernel as servo
from ikservo.controllers.pid import ServoTerms
from ikservo.sim.loop._tick import Setpoints
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.planned import loop_spec, run
from ikservo.sim.metrics import compute as metrics
from ikservo.sim.planning.plan import Plan, make_plan
from ikservo.sim.scenario.scenario import load_scenario

MEASURED_BIAS = ['servo.feedforward.bias="measured"']
REPEATS = 5


def _spread(samples: list[float]) -> str:
    """``median [min-max]`` of ratios."""
    return f"{statistics.median(samples):5.2f} [{min(samples):.2f}-{max(samples):.2f}]"


def _timed(f: Callable[[], object]) -> float:
    start = time.perf_counter()
    f()
    return time.perf_counter() - start


def _fast_path(plan: Plan, nsim: int) -> float:
    """Seconds per servo tick of the fast path (reset excluded)."""
    loop = ClosedLoop(loop_spec(plan), nsim)
    loop.reset(plan.q0)
    loop.run(plan.setpoints)  # warm up
    loop.reset(plan.q0)
    return _timed(lambda: loop.run(plan.setpoints)) / int(plan.setpoints.q.shape[0])


def _batch_pid(plan: Plan, nsim: int) -> float:
    """Seconds per servo tick of ``Batch.step`` + the compiled PID between steps, from Python.

    The planned setpoints and feedforward of every tick, no events, noise or measured bias (the
    shipped circle has none); the servo is the closed loop's, reset. The result is checked
    against the fast path's, bit for bit.
    """
    loop = ClosedLoop(loop_spec(plan), nsim)
    loop.reset(plan.q0)
    K, n = plan.setpoints.q.shape
    batch = mujoco.batch.Batch(loop._shared, nsim, nthread=0)
    qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
    adr, dof, act = plan.chain.qpos_adr, plan.chain.dof_adr, np.asarray(plan.actuators)
    qpos[:, adr] = plan.q0
    substeps = plan.timeline.rates.substeps
    x = servo.ServoInput(*(np.zeros((nsim, n)) for _ in servo.ServoInput._fields))
    out = ServoTerms(*(np.zeros((nsim, n)) for _ in ServoTerms._fields))
    s = loop.servo
    last = np.zeros((nsim, n))

    def ticks() -> None:
        for k in range(K):
            x.q_des[:], x.qd_ref[:], x.tau_ff[:] = (y[k] for y in plan.setpoints)
            x.q[:], x.qd[:] = qpos[:, adr], qvel[:, dof]
            servo.update(s.params, s.state, x, out, s.anti_windup_code, s.on_error)
            if k == K - 1:  # the fast path ends on a measurement
                last[:] = x.q
                break
            ctrl[:, act] = out.tau
            batch.step(nstep=substeps)

    seconds = _timed(ticks)
    loop.reset(plan.q0)
    assert np.array_equal(last, loop.run(plan.setpoints).trace.q[:, -1]), "Batch + PID differs"
    return seconds / int(K)


def _step_api(plan: Plan, nsim: int, ticks: int, feed: str = "new") -> float:
    """Seconds per servo tick of the step API, ``ticks`` ticks per call.

    ``feed``: "new", each call's setpoints are new arrays, which ``step`` copies; "written", the
    caller writes them into ``loop.inputs`` (that copy is timed) and passes it; "held", it
    passes ``loop.inputs`` as it is (the setpoint of the first call held): the step API's own
    cost, as for a caller that computes its setpoints in ``loop.inputs``.
    """
    loop = ClosedLoop(loop_spec(plan), nsim)
    K = plan.setpoints.q.shape[0]

    def row(k: int) -> Setpoints:
        """The planned setpoint of tick k, for every simulation."""
        return Setpoints(*(np.ascontiguousarray(np.broadcast_to(x[k], (nsim, x.shape[1])))
                           for x in plan.setpoints))  # fmt: skip

    rows = [row(k) for k in range(0, K - ticks, ticks)]
    loop.reset(plan.q0)
    loop.step(rows[0], ticks)  # warm up (compiles, resolves the entry point)
    loop.reset(plan.q0)
    inputs = loop.inputs

    def written(r: Setpoints) -> None:
        inputs.q[:], inputs.qd[:], inputs.tau_ff[:] = r
        loop.step(inputs, ticks)

    calls: dict[str, Callable[[Setpoints], object]] = {
        "new": lambda r: loop.step(r, ticks),
        "written": written,
        "held": lambda r: loop.step(inputs, ticks),
    }
    call = calls[feed]

    def every_row() -> None:  # the states are dropped, as a caller's loop drops them
        for r in rows:
            call(r)

    return _timed(every_row) / (len(rows) * ticks)


def _whole_run(
    overrides: list[str], nsim: int, bare_steps: Callable[[int], float]
) -> tuple[float, float]:
    """Seconds per physics step of the run and of as many bare steps timed just before it.

    The run is plan + loop + metrics, as ``ikservo run --no-record``; ``bare_steps(steps)``
    gives the seconds of that many bare steps.
    """
    scenario = load_scenario("circle", overrides)

    def once() -> Plan:
        plan = make_plan(scenario)
        metrics.compute(run(plan, nsim))
        return plan

    timeline = once().timeline  # warm up
    steps = timeline.t_servo.size * timeline.rates.substeps
    bare = bare_steps(steps)
    return _timed(once) / steps, bare / steps


def main() -> None:
    """Print the tables."""
    base = make_plan(load_scenario("circle"))
    model = base.loaded.model
    data = mujoco.MjData(model)
    data.qpos[base.chain.qpos_adr] = base.q0
    batch = mujoco.batch.Batch(model, 64, nthread=0)
    batch.bind("qpos")[:, base.chain.qpos_adr] = base.q0

    def bare() -> float:
        return per_call_seconds(lambda: mujoco.mj_step(model, data), number=2000, repeat=3)

    def bare64() -> float:
        return per_call_seconds(batch.step, number=50, repeat=3)

    def bare_steps(nsim: int) -> Callable[[int], float]:
        """Seconds of ``steps`` bare steps of nsim simulations, in one window."""
        if nsim == 1:
            return lambda steps: _timed(lambda: [mujoco.mj_step(model, data) for _ in range(steps)])
        return lambda steps: _timed(lambda: [batch.step() for _ in range(steps)])

    measured = make_plan(load_scenario("circle", MEASURED_BIAS))
    rows: dict[str, list[float]] = {}
    step_rows: dict[str, list[float]] = {}
    whole: dict[str, list[float]] = {}
    same: dict[str, list[float]] = {}  # against as many bare steps, timed just before
    for _ in range(REPEATS):  # each repeat measures its own baselines: the machine drifts
        b1, b64 = bare(), bare64()
        for label, plan, nsim, ref in (
            ("1 sim, bias at the desired state (shipped)", base, 1, b1),
            ("1 sim, bias at the measured state", measured, 1, b1),
            ("64 sims, bias at the desired state (shipped)", base, 64, b64),
            ("64 sims, bias at the measured state", measured, 64, b64),
        ):
            rows.setdefault(label, []).append(ref / _fast_path(plan, nsim))
        for label, nsim, ref in (
            ("1 sim, Batch.step + compiled PID (shipped circle)", 1, b1),
            ("64 sims, Batch.step + compiled PID (shipped circle)", 64, b64),
        ):
            rows.setdefault(label, []).append(ref / _batch_pid(base, nsim))
        for nsim in (1, 64):
            for ticks, feed in ((1, "new"), (1, "written"), (1, "held"), (4, "new"), (40, "new")):
                how = {"new": "", "written": ", written into loop.inputs",
                       "held": ", held in loop.inputs"}[feed]  # fmt: skip
                label = f"{nsim} simulation(s), {ticks} tick(s) per call{how}"
                fast = _fast_path(base, nsim)  # right before: a pair sees the same load
                per_tick = _step_api(base, nsim, ticks, feed)
                step_rows.setdefault(label, []).append(per_tick / fast)
        for label, overrides, nsim, ref in (
            ("1 sim, IK at 1 kHz (shipped)", [], 1, b1),
            ("1 sim, IK at 250 Hz (ik_dt = 0.004)", ["rates.ik_dt=0.004"], 1, b1),
            ("--seeds 64, IK at 1 kHz (the plan shared)", [], 64, b64),
        ):
            per_step, bare_same = _whole_run(overrides, nsim, bare_steps(nsim))
            whole.setdefault(label, []).append(ref / per_step)  # both: one step of every sim
            same.setdefault(label, []).append(bare_same / per_step)

    print(f"bare mj_step {bare() * 1e6:.2f} us; mujoco.batch step of 64 {bare64() * 1e6:.1f} us")
    print(f"\n1. fast path, circle{'':<34} {'x bare step rate, median [min-max]':>36}")
    for label, samples in rows.items():
        print(f"{label:<56} {_spread(samples):>16}")
    print(f"\n2. step API per tick{'':<43} {'x the fast path per tick':>28}")
    for label, samples in step_rows.items():
        print(f"{label:<64} {_spread(samples):>16}")
    print(f"\n3. whole run: plan + loop + metrics{'':<20} {'x bare rate per physics step':>36}")
    print(f"{'':<56} {'short windows':>16}   {'as many steps':>16}")
    for label, samples in whole.items():
        print(f"{label:<56} {_spread(samples):>16}   {_spread(same[label]):>16}")
    print(f"\n4. tracking the circle (0.25 m/s peak){'':<17} {'RMS mm':>8} {'max mm':>8}")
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
        (m,) = metrics.compute(run(make_plan(load_scenario("circle", overrides))))
        rms, peak = m["ee_position_rms_m"] * 1e3, m["ee_position_max_m"] * 1e3
        print(f"{label:<64} {rms:8.4f} {peak:8.4f}")


if __name__ == "__main__":
    main()
