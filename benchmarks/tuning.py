"""Tuning against two baselines measured in the same run: bare stepping, and a bare-Optuna script.

1. **Throughput** (physics steps per second). The baseline steps the model bare in a
   ``mujoco.batch.Batch`` of the tuning batch's size (a noisy scenario runs it times the noise
   seeds, a larger batch), 100 steps per call, on every core (its best rate: no servo, no
   setpoints, no metrics). The tuning run is
   :func:`sim.tune` as ``ikservo tune`` runs it (the default space, objective, noise seeds and
   TPE sampler, the journal file in a fresh folder, B trials per batch) on the scenarios below;
   its rate counts the trials' physics steps per wall second of the worker loop — sampler,
   storage, heartbeat, metrics, margins and objective included. Target: ratio >= 0.6.
2. **End to end** (wall seconds of a whole process, imports included). The README's study,
   ``ikservo tune disturbance_pulse --trials 48 --batch 16 --holdout payload_step --seed S``,
   against :func:`bare_optuna`: what a user would write with Optuna alone (about 40 lines,
   TPE multivariate + constant liar, 48 trials in batches of 16) through
   ``sim.run_scenario(gains=(B·S, n), noise_seed=...)``, scoring the same default objective on
   the same noise seeds. Its space is the tool's gains (placement bandwidth and damping per
   joint); ``run_scenario`` cannot sweep the filter and the anti-windup mode, which the tool
   also searches. The tool's time includes what the script does not do: the baselines, the
   margins, the choice on the held-out scenario and the outputs. Target: tool <= 1.2x.

0. **A bad number** (``--trials -1``) answers before Optuna and MuJoCo are imported: the wall time
   of the whole command, median of 5.

Both comparisons alternate their two sides (the machine is shared) and report medians and the
spread of the per-round ratios.

Part 2 runs the tool twice per seed: with an empty baselines cache (``XDG_CACHE_HOME``, a first
study of this arm: the baselines are computed) and again with the cache it filled (a later study:
they are read), each against the bare script of the same round; and a third time warm with its
PNG writer replaced by a no-op (``--no-pngs SEED DIR``: what everything but the pictures costs).

Run: ``.venv/bin/python benchmarks/tuning.py`` (``--bare SEED``: the script alone, printing its
best value; ``--end-to-end``: parts 0 and 2 only; ``--phases CACHE_DIR``: part 3 alone, where
one run spends its time, with that baselines cache: an empty folder computes them).
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])  # benchmarks/ik.py would shadow ik

SCENARIOS = ["circle", "payload_step", "disturbance_pulse"]  # 7.2 + 4 + 3 s per trial
TRIALS, BATCH, REPEATS = 48, 16, 3
STUDY = ["disturbance_pulse", "--trials", "48", "--batch", "16", "--holdout", "payload_step"]
TARGET, TARGET_END_TO_END = 0.6, 1.2


def bare_optuna(seed: int, scenario: str = "disturbance_pulse") -> float:
    """The bare-Optuna tuner (see the module docstring); returns the best objective value."""
    import numpy as np
    import optuna

    import ikservo
    from ikservo.controllers.placement import joint_plants, place_gains
    from ikservo.sim.planning.plan import make_plan
    from ikservo.sim.scenario.scenario import load_scenario
    from ikservo.sim.tuning.settings import Settings
    from ikservo.sim.tuning.space import DEFAULTS

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    plan = make_plan(load_scenario(scenario))
    plants = joint_plants(plan.nominal, plan.chain, plan.q0, plan.timeline.rates.servo_dt)
    S, limit = Settings.noise_seeds, plan.servo.torque_limit  # the tool's default noise seeds
    space: dict[str, optuna.distributions.BaseDistribution] = {}
    (hz_low, hz_high), (z_low, z_high) = DEFAULTS["bandwidth_hz"], DEFAULTS["damping"]  # the tool's
    for p in plants:
        space[f"{p.joint}.bandwidth_hz"] = optuna.distributions.FloatDistribution(
            hz_low, hz_high, log=True
        )
        space[f"{p.joint}.damping"] = optuna.distributions.FloatDistribution(z_low, z_high)
    sampler = optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True)
    study = optuna.create_study(sampler=sampler)
    for _ in range(TRIALS // BATCH):
        trials = [study.ask(space) for _ in range(BATCH)]
        gains = np.array(
            [
                [place_gains(p, t.params[f"{p.joint}.bandwidth_hz"], t.params[f"{p.joint}.damping"])
                 for p in plants]
                for t in trials
            ]
        )  # fmt: skip  # (B, n, 3)
        kp, ki, kd = np.repeat(gains, S, axis=0).transpose(2, 0, 1)  # each trial S times
        seeds = [plan.scenario.seed + k for k in range(S)] * BATCH
        r = ikservo.run_scenario(scenario, gains=(kp, ki, kd), noise_seed=seeds, record=False)
        rate = np.diff(r.data.servo.tau - r.data.servo.ff, axis=1) / (
            limit * plan.timeline.rates.servo_dt
        )
        effort = np.sqrt(np.nanmean(rate**2, axis=(1, 2)))
        value = [
            1000 * m["whole_run"]["ee_position_rms_m"]
            + 10 * np.mean(m["saturation_fraction"])
            + 0.01 * e
            for m, e in zip(r.runs, effort, strict=True)
        ]
        for b, t in enumerate(trials):
            study.tell(t, float(np.mean(value[b * S : (b + 1) * S])))
    return float(study.best_value)


def _bare_rate(nsim: int, steps: int) -> float:
    """Bare mujoco.batch steps per second for nsim simulations (100 steps per call)."""
    import mujoco.batch

    from ikservo.sim.planning.plan import make_plan
    from ikservo.sim.scenario.scenario import load_scenario

    plan = make_plan(load_scenario(SCENARIOS[0]))
    batch = mujoco.batch.Batch(plan.loaded.model, nsim, nthread=os.cpu_count() or 1)
    batch.bind("qpos")[:] = plan.q0
    batch.step(nstep=100)
    start = time.perf_counter()
    for _ in range(steps // (100 * nsim)):
        batch.step(nstep=100)
    return (steps // (100 * nsim)) * 100 * nsim / (time.perf_counter() - start)


def _tuning_rate(folder: Path) -> tuple[float, float]:
    """(physics steps per second of the worker loop, seconds per trial of it)."""
    from ikservo import sim

    shutil.rmtree(folder, ignore_errors=True)
    result = sim.tune(SCENARIOS, TRIALS, batch=BATCH, out=folder, seed=0, say=lambda s: None)
    p = result.progress
    return p.steps_per_second, p.physics_steps / p.steps_per_second / p.told


def _seconds(argv: list[str], env: dict[str, str] | None = None) -> tuple[float, str]:
    """Wall seconds of a command, and its standard output."""
    start = time.perf_counter()
    done = subprocess.run(argv, check=True, capture_output=True, text=True, env=env)
    return time.perf_counter() - start, done.stdout


def throughput() -> None:
    """Print part 1."""
    from ikservo.sim.tuning.settings import Settings

    nsim = BATCH  # the batch of a scenario without noise (circle, payload_step); a noisy one: x3
    scratch = Path(tempfile.mkdtemp(prefix="ikservo-tune-bench-"))
    bare, tuned, per_trial = [], [], []
    for r in range(REPEATS):
        bare.append(_bare_rate(nsim, 2_000_000))
        rate, seconds = _tuning_rate(scratch / f"run{r}")
        tuned.append(rate)
        per_trial.append(seconds)
    shutil.rmtree(scratch)
    b, t = statistics.median(bare), statistics.median(tuned)
    ratios = [x / y for x, y in zip(tuned, bare, strict=True)]
    print(
        f"1. throughput, {os.cpu_count()} cores; tuning scenarios {', '.join(SCENARIOS)}; "
        f"{TRIALS} trials, batch {BATCH} (x {Settings.noise_seeds} noise seeds where noisy), "
        "TPE, journal file"
    )
    print(f"   {'bare mujoco.batch step (' + str(nsim) + ' simulations)':<50} {b:>12,.0f} steps/s")
    print(
        f"   {'tuning (sampler, storage, metrics included)':<50} {t:>12,.0f} steps/s"
        f"  ({statistics.median(per_trial) * 1e3:.0f} ms per trial)"
    )
    print(
        f"   ratio tuning / bare: {t / b:.2f} (rounds {min(ratios):.2f}-{max(ratios):.2f}; "
        f"target >= {TARGET})"
    )


def end_to_end(seeds: tuple[int, ...] = (0, 1, 2)) -> None:
    """Print part 2: the tool (cold and warm cache) and the bare script, alternating, per seed."""
    ikservo = str(Path(sys.executable).parent / "ikservo")
    scratch = Path(tempfile.mkdtemp(prefix="ikservo-tune-e2e-"))
    times: dict[str, list[float]] = {"cold": [], "warm": [], "warm, no PNGs": [], "bare": []}
    rows = []
    for seed in seeds:
        cache = scratch / f"cache{seed}"  # empty: the baselines are computed (a first study)
        env = {**os.environ, "XDG_CACHE_HOME": str(cache)}
        run = [ikservo, "tune", *STUDY, "--seed", str(seed), "--out"]
        cold, stdout = _seconds([*run, str(scratch / f"cold{seed}")], env)
        bare, best = _seconds([sys.executable, __file__, "--bare", str(seed)])
        warm, _ = _seconds([*run, str(scratch / f"warm{seed}")], env)  # the cache filled
        plain = [sys.executable, __file__, "--no-pngs", str(seed), str(scratch / f"plain{seed}")]
        no_pngs, _ = _seconds(plain, env)  # warm, its PNG writer a no-op
        line = next(x for x in stdout.splitlines() if x.startswith("top trials:"))
        tool_best = line.split("(")[1].split(")")[0]
        for key, value in (("cold", cold), ("warm", warm), ("warm, no PNGs", no_pngs),
                           ("bare", bare)):  # fmt: skip
            times[key].append(value)
        rows.append(f"   seed {seed}: tool {cold:.1f} s cold, {warm:.1f} s warm "
                    f"(best {tool_best}), {no_pngs:.1f} s warm without PNGs, bare {bare:.1f} s "
                    f"(best {float(best):.5g}); ratios {cold / bare:.2f}, {warm / bare:.2f}, "
                    f"{no_pngs / bare:.2f}")  # fmt: skip
    shutil.rmtree(scratch)
    print(f"2. end to end: ikservo tune {' '.join(STUDY)} --seed S against the bare-Optuna script")
    print(
        "   (cold: a fresh baselines cache, XDG_CACHE_HOME; warm: the same study again, new --out;"
        "\n   without PNGs: warm, the PNG writer a no-op: what the rest of the tool costs)"
    )
    print("\n".join(rows))
    bare_median = statistics.median(times["bare"])
    print(f"   median: bare {bare_median:.1f} s")
    for key in ("cold", "warm", "warm, no PNGs"):
        ratios = [t / b for t, b in zip(times[key], times["bare"], strict=True)]
        print(
            f"   tool {key}: {statistics.median(times[key]):.1f} s; ratio "
            f"{statistics.median(ratios):.2f} (rounds {min(ratios):.2f}-{max(ratios):.2f}; "
            f"target <= {TARGET_END_TO_END})"
        )


def bad_number(rounds: int = 5) -> None:
    """Print part 0: how fast ``ikservo tune circle --trials -1`` answers (exit 2, one line)."""
    ikservo = str(Path(sys.executable).parent / "ikservo")
    seconds = []
    for _ in range(rounds):
        start = time.perf_counter()
        done = subprocess.run([ikservo, "tune", "circle", "--trials", "-1"], capture_output=True)
        seconds.append(time.perf_counter() - start)
        assert done.returncode == 2, done.stderr
    print(
        f"0. ikservo tune circle --trials -1 (exit 2): {statistics.median(seconds):.2f} s "
        f"(median of {rounds}, {min(seconds):.2f}-{max(seconds):.2f}; target well under 1 s)"
    )


def phases(cache: str) -> None:
    """Print part 3: where one run of the README's study spends its wall time (one process).

    Args:
        cache: the baselines cache folder (``XDG_CACHE_HOME``); empty: they are computed.
    """
    start = time.perf_counter()
    os.environ["XDG_CACHE_HOME"] = cache
    import ikservo
    from ikservo.controllers import step_test
    from ikservo.sim.tuning import api, outputs, plots, study

    spent: dict[str, float] = {}

    def timed(module: object, name: str, label: str) -> None:
        inner = getattr(module, name)
        spent[label] = 0.0  # printed in this order

        def wrapper(*args: object, **kwargs: object) -> object:
            t = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                spent[label] += time.perf_counter() - t

        setattr(module, name, wrapper)

    timed(api, "_check", "checks and planning")
    timed(study, "cached_baselines", "baselines (pole placement, manual procedure)")
    timed(step_test, "simulate_joint_steps", "step simulations (the manual procedure, step plot)")
    timed(api, "work", "the search (48 trials)")
    timed(outputs, "compare", "outputs: the held-out choice (its simulations)")
    timed(plots, "send_step_plot", "outputs: step_response.png's 6 steps and curves")
    timed(plots.Drawer, "finish", "outputs: waiting for the drawing processes' PNGs")
    timed(outputs, "write_all", "outputs in all (summary, CSV, TOML, PNGs)")
    imported = time.perf_counter() - start
    out = Path(tempfile.mkdtemp(prefix="ikservo-tune-phases-"))
    study_args = dict(batch=BATCH, holdout="payload_step", seed=0, out=out / "s")
    ikservo.tune(["disturbance_pulse"], TRIALS, say=lambda s: None, **study_args)  # type: ignore[arg-type]
    total = time.perf_counter() - start
    shutil.rmtree(out)
    print(f"3. phases of ikservo tune {' '.join(STUDY)} --seed 0, one process, cache {cache}:")
    print(f"   {'imports (ikservo.tune, optuna, mujoco, numba ...)':<58} {imported:6.2f} s")
    for label, seconds in spent.items():
        print(f"   {label:<58} {seconds:6.2f} s")
    print(f"   {'whole process until tune() returned':<58} {total:6.2f} s")


def main() -> None:
    """Print the three parts (``--bare SEED``: the bare script alone; ``--bad-number``: part 0)."""
    if sys.argv[1:2] == ["--bare"]:
        print(bare_optuna(int(sys.argv[2])))
        return
    if sys.argv[1:2] == ["--no-pngs"]:  # the README's study through the library, no PNGs drawn
        import ikservo
        from ikservo.sim.tuning import plots

        class NoPictures(plots.Drawer):
            def __init__(self) -> None:
                super().__init__(children=0)

            def draw(self, picture: object, folder: object) -> None:
                pass

        plots.Drawer = NoPictures  # type: ignore[misc,assignment]
        seed, out = int(sys.argv[2]), sys.argv[3]
        ikservo.tune(["disturbance_pulse"], TRIALS, batch=BATCH, holdout="payload_step", seed=seed,
                     out=out, say=lambda s: None)  # fmt: skip
        return
    if sys.argv[1:2] == ["--phases"]:
        phases(sys.argv[2])
        return
    bad_number()
    if sys.argv[1:2] == ["--bad-number"]:
        return
    end_to_end()
    if sys.argv[1:2] == ["--end-to-end"]:
        return
    throughput()
    with tempfile.TemporaryDirectory(prefix="ikservo-tune-cache-") as cache:
        for _ in range(2):  # cold, then warm: each a fresh process
            subprocess.run([sys.executable, __file__, "--phases", cache], check=True)


if __name__ == "__main__":
    main()
