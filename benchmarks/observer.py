"""The momentum disturbance observer against PID alone and MuJoCo's own ``<pid>``, same inputs.

Three controllers on the same MJCF, gains, setpoints and feedforward: ikservo's servo with the
observer (``[servo.observer] type = "momentum"``), without it, and MuJoCo 4's built-in
``<pid input="pos vel ff">`` actuator (fed the servo's setpoint, its rate and the feedforward each
tick; ``imax`` the torque limit over ki; the plant's integrator; it reads the true joint state, so
it has no row with sensor noise). Cases:

(a) the circle at 0.25 m/s with a 2 kg payload the controller does not know (from t = 0);
(b) ``payload_step``: a 2 kg payload dropped on at 1.5 s while holding;
(c) a 250 N push for 0.3 s while holding;
(d) the nominal circle;
(e) the circle with the shipped sensor noise (1e-5 rad, 1e-3 rad/s), ``--seeds`` seeds.

Figures: the end-effector position error, RMS over the path window [mm] (mean ± std over the
seeds for (e)); for (b) and (c) also its peak after the disturbance [mm] and the recovery time
until it stays below 10 % of that peak [s]. Then the bandwidth trade, every case over a sweep
((e) also with the measured velocity in the momentum, crossover 0); (e) over the velocity
estimate's crossover at the default bandwidth; τ̂ on the plan's nominal track (planned runs) against
the forward pass per tick; and the loop's speed with the observer against without (same process,
interleaved).

Run: ``.venv/bin/python benchmarks/observer.py [--bandwidth HZ] [--seeds N]``
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

# Run as a script, this folder comes first on sys.path and benchmarks/ik.py would shadow the ik
# package: put the repository root there instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])
from ikservo.controllers.observer import ObserverConfig, velocity_crossover
from ikservo.sim.loop import _tick as tick
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.planned import RunData, events_of, loop_spec, run
from ikservo.sim.metrics.compute import compute, ee_track
from ikservo.sim.planning.plan import Plan, make_plan
from ikservo.sim.scenario.scenario import load_scenario

PAYLOAD_AT_0 = 'disturbance=[{type="payload", time=0.0, mass_kg=2.0}]'
PUSH = 'disturbance=[{type="wrench", time=1.5, duration=0.3, force=[0.0, 0.0, -250.0]}]'
NOISE = 'disturbance=[{type="sensor_noise", position_std=1e-5, velocity_std=1e-3}]'
CASES = {
    "(a) circle, 2 kg unknown payload": ("circle", [PAYLOAD_AT_0]),
    "(b) payload_step (2 kg at 1.5 s)": ("payload_step", []),
    "(c) hold, 250 N push for 0.3 s": ("payload_step", [PUSH, "duration=3.0"]),
    "(d) circle, nominal": ("circle", []),
    "(e) circle, sensor noise": ("circle", [NOISE]),
}
SWEEP = (1.0, 2.0, 5.0, 10.0, 20.0, 40.0)  # [Hz]
CROSSOVERS = (0.0, 2.0, 5.0, 10.0, 16.0, 30.0, 60.0, 500.0)  # [Hz]
MEASURED_VELOCITY = "servo.observer.velocity_crossover=0.0"


def _observed(bandwidth: float) -> list[str]:
    return ['servo.observer.type="momentum"', f"servo.observer.bandwidth={bandwidth}"]


def _builtin_pid_model(plan: Plan) -> mujoco.MjModel:
    """The plant with each joint's actuator replaced by MuJoCo's ``<pid>`` with the plan's gains."""
    xml = plan.loaded.spec.to_xml()
    g, limit = plan.gains, plan.servo.torque_limit
    index = {name: j for j, name in enumerate(plan.chain.joint_names)}

    def pid(match: re.Match[str]) -> str:
        j = index[match["joint"]]
        kp, ki, kv, top = (repr(float(x)) for x in (g.kp[j], g.ki[j], g.kd[j], limit[j]))
        imax = repr(float(limit[j] / g.ki[j]))  # in integral units [rad·s]
        return (
            f'<pid name="{match["name"]}" joint="{match["joint"]}" kp="{kp}" ki="{ki}" kv="{kv}" '
            f'imax="{imax}" forcerange="-{top} {top}" input="pos vel ff"/>'
        )

    actuator = r'<general name="(?P<name>\w+)" joint="(?P<joint>\w+)" ctrlrange="[^"]+"/>'
    replaced, count = re.subn(actuator, pid, xml)
    if count != plan.chain.n:
        raise RuntimeError(f"found {count} joint actuators in the plant's MJCF, not {plan.chain.n}")
    model = mujoco.MjModel.from_xml_string(replaced)
    model.opt.timestep = plan.loaded.model.opt.timestep
    return model


def builtin_pid(plan: Plan, like: RunData) -> RunData:
    """The plan run on MuJoCo's ``<pid>``, events at their ticks: ``like`` with its q and q̇."""
    model = _builtin_pid_model(plan)
    data, scratch = mujoco.MjData(model), mujoco.MjData(model)  # mj_setConst overwrites its data
    chain, sp, events = plan.chain, plan.setpoints, events_of(plan)
    data.qpos[chain.qpos_adr] = plan.q0
    mujoco.mj_forward(model, data)
    K, n = sp.q.shape
    q, qd = np.empty((K, n)), np.empty((K, n))
    ctrl = data.ctrl.reshape(n, 3)  # (position, velocity, feedforward) per actuator
    order = np.asarray(plan.actuators)
    cursor = 0
    for k in range(K):
        while cursor < events.tick.size and events.tick[cursor] <= k:
            body, value = int(events.body[cursor]), events.value[cursor]
            if events.kind[cursor] == tick.PAYLOAD:
                model.body_mass[body], model.body_inertia[body] = value[0], value[1]
                mujoco.mj_setConst(model, scratch)
            else:
                data.xfrc_applied[body] = value
            cursor += 1
        q[k], qd[k] = data.qpos[chain.qpos_adr], data.qvel[chain.dof_adr]
        ctrl[order, 0], ctrl[order, 1], ctrl[order, 2] = sp.q[k], sp.qd[k], sp.tau_ff[k]
        if k < K - 1:
            for _ in range(plan.timeline.rates.substeps):
                mujoco.mj_step(model, data)
    return dataclasses.replace(like, q=q[None], qd=qd[None])


def figures(data: RunData, band: float | None = None) -> dict[str, float]:
    """The EE position error's figures.

    RMS over the path window [mm], mean and std over the simulations. After the first impulsive
    disturbance: the peak [mm]; ``recovery``, the time until the error stays below 10 % of that
    peak [s]; ``back``, until it stays below ``band`` [mm] (10 % of the PID alone's peak).
    """
    ee = ee_track(data)
    rms = [m["ee_position_rms_m"] * 1e3 for m in compute(data, ee)]
    out = {"rms": statistics.fmean(rms), "std": statistics.stdev(rms) if len(rms) > 1 else 0.0}
    kicks = [d for d in data.plan.scenario.disturbances if d.type != "sensor_noise"]
    if kicks and kicks[0].time > 0:
        t = data.t
        k0 = int(np.searchsorted(t, kicks[0].time))
        error = ee.position[0, k0:] * 1e3

        def until_below(level: float) -> float:
            outside = np.flatnonzero(error > level)
            if outside.size == 0:
                return 0.0
            last = k0 + int(outside[-1]) + 1
            return float(t[last] - t[k0]) if last < t.size else float("nan")

        out["peak"] = float(error.max())
        out["recovery"] = until_below(0.1 * out["peak"])
        out["back"] = until_below(0.1 * out["peak"] if band is None else band)
    return out


def _cell(f: dict[str, float] | None) -> str:
    if f is None:
        return f"{'n/a':>30}"
    text = f"{f['rms']:.4f}" + (f" ± {f['std']:.4f}" if f["std"] else "")
    if "peak" in f:
        text += f" | {f['peak']:.3f}, {f['recovery']:.3f}, {f['back']:.3f}"
    return f"{text:>30}"


def comparison(bandwidth: float, seeds: int) -> None:
    """The table of the five cases."""
    print("\nEE position error [mm]: RMS over the path window | after the disturbance: peak [mm],")
    print("recovery [s] to 10 % of that peak, and to 10 % of the PID alone's peak")
    print(f"{'case':34}{'observer ' + str(bandwidth) + ' Hz':>30}{'ikservo PID':>30}"
          f"{'MuJoCo <pid>':>30}{'<pid> / observer':>18}")  # fmt: skip
    for label, (name, overrides) in CASES.items():
        n = seeds if "noise" in label else 1
        plan = make_plan(load_scenario(name, overrides))
        without = run(plan, n)
        alone = figures(without)
        band = 0.1 * alone["peak"] if "peak" in alone else None
        observed = run(make_plan(load_scenario(name, [*overrides, *_observed(bandwidth)])), n)
        theirs = None if "noise" in label else figures(builtin_pid(plan, without), band)
        ours = figures(observed, band)
        ratio = f"{theirs['rms'] / ours['rms']:18.2f}" if theirs else f"{'-':>18}"
        print(f"{label:34}{_cell(ours)}{_cell(alone)}{_cell(theirs)}{ratio}")


def sweep(seeds: int) -> None:
    """Every case over observer bandwidths, each figure as a ratio to no observer."""
    columns = [  # (case, figure)
        ("(a)", "rms"), ("(b)", "peak"), ("(b)", "recovery"), ("(b)", "back"), ("(c)", "rms"),
        ("(d)", "rms"), ("(e)", "rms"), ("(e) q̇", "rms"),
    ]  # fmt: skip
    cases = {label[:3]: spec for label, spec in CASES.items()}
    name, overrides = cases["(e)"]
    cases["(e) q̇"] = (name, [*overrides, MEASURED_VELOCITY])
    print("\nthe bandwidth trade: each figure with the observer / without (targets: a, b <= 0.5;")
    print("c: see the table; d <= 1.05; e <= 1.10)")
    print(f"{'bandwidth':>10}" + "".join(f"{c + ' ' + f:>14}" for c, f in columns))

    def measured(case: str, extra: list[str], band: float | None = None) -> dict[str, float]:
        name, overrides = cases[case]
        n = seeds if case.startswith("(e)") else 1
        return figures(run(make_plan(load_scenario(name, [*overrides, *extra])), n), band)

    base = {case: measured(case, []) for case in cases if case != "(e) q̇"}
    base["(e) q̇"] = base["(e)"]  # the same run without an observer
    band = {case: 0.1 * b["peak"] if "peak" in b else None for case, b in base.items()}
    for hz in SWEEP:
        got = {case: measured(case, _observed(hz), band[case]) for case in cases}
        row = [got[c][f] / base[c][f] for c, f in columns]
        print(f"{hz:>7.1f} Hz" + "".join(f"{x:>14.3f}" for x in row))


def crossover(bandwidth: float, seeds: int) -> None:
    """(e) over the velocity estimate's crossover, as a ratio to no observer (same seeds)."""
    name, overrides = CASES["(e) circle, sensor noise"]
    plan = make_plan(load_scenario(name, overrides))
    base = figures(run(plan, seeds))["rms"]
    spec = loop_spec(plan)
    default = velocity_crossover(spec.observer, spec.noise, plan.timeline.rates.servo_dt)
    print(f"\n(e) over the velocity crossover, observer at {bandwidth} Hz (default crossover "
          f"{default:.1f} Hz; 0: the measured velocity): with / without the observer")  # fmt: skip
    cells = []
    for hz in CROSSOVERS:
        extra = [*_observed(bandwidth), f"servo.observer.velocity_crossover={hz}"]
        got = figures(run(make_plan(load_scenario(name, [*overrides, *extra])), seeds))["rms"]
        cells.append(f"{hz:g} Hz {got / base:.3f}")
    print("  " + ", ".join(cells))


def track_error(bandwidth: float) -> None:
    """τ̂ on the plan's nominal track against the forward pass at the measured state, (a)-(c)."""
    print(
        f"\nτ̂ on the nominal track against the forward pass per tick, observer at {bandwidth} Hz:"
    )
    print("largest difference / τ̂'s peak")
    for label, (name, overrides) in list(CASES.items())[:3]:
        plan = make_plan(load_scenario(name, [*overrides, *_observed(bandwidth)]))
        loop = ClosedLoop(loop_spec(plan), 1)
        tau = []
        for along in (None, plan.nominal_track):
            loop.reset(plan.q0)
            tau.append(loop.run(plan.setpoints, along=along).servo.observer[0])
        share = np.abs(tau[1] - tau[0]).max() / np.abs(tau[0]).max()
        print(f"  {label:34} {share:.2e}")


def speed(repeats: int = 7) -> None:
    """µs per servo tick of the fast path, observer on against off, interleaved (median, range)."""
    print("\nloop speed, the circle's fast path: observer on / off (median and range of repeats)")
    for nsim in (1, 16):
        loops = {}
        for on in (False, True):
            plan = make_plan(load_scenario("circle", _observed(5.0) if on else []))
            loop = ClosedLoop(loop_spec(plan), nsim)
            loops[on] = (loop, plan)
        ratios = []
        for _ in range(repeats):
            per = {}
            for on, (loop, plan) in loops.items():
                loop.reset(plan.q0)
                along = plan.nominal_track if on else None  # as planned runs pass it
                start = time.perf_counter()
                loop.run(plan.setpoints, along=along)
                per[on] = time.perf_counter() - start
            ratios.append(per[True] / per[False])
        ratios.sort()
        print(
            f"  N = {nsim:2d}: {ratios[len(ratios) // 2]:.3f}x ({ratios[0]:.3f}-{ratios[-1]:.3f})"
        )


def main() -> None:
    """Print the comparison, the bandwidth sweep and the speed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bandwidth", type=float, default=ObserverConfig.bandwidth, help="[Hz]")
    parser.add_argument("--seeds", type=int, default=8, help="seeds of the noise case")
    args = parser.parse_args()
    comparison(args.bandwidth, args.seeds)
    sweep(args.seeds)
    crossover(args.bandwidth, args.seeds)
    track_error(args.bandwidth)
    speed()


if __name__ == "__main__":
    main()
