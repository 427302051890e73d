"""The loop's and the env's speed in this checkout against another one's, in the same run.

For each kind — the planned fast path (``ClosedLoop.run`` of the circle scenario's setpoints,
N = 1 and N = 64 simulations), a tuning batch's simulations (``run_scenario`` of
``disturbance_pulse`` with 16 gain sets: planning, the loop, metrics) and the reach env
(``gymnasium.make`` of ``ikservo/PumaReach-v0`` with its defaults, so both checkouts run the
same task, and ``gymnasium.make_vec``, N = 16) —
two worker processes, one per checkout (each in its own ``.venv``), build the same thing, warm
up, then take turns: each in turn runs a chunk of the same work (about 0.2 s) while the other
waits on its pipe. A pair of chunks sees the same state of the machine (these cores are shared;
their speed changes on a scale of seconds, which fresh processes per round could not follow), so
the ratio of a pair is the figure (this / baseline, higher is faster): the median over many
pairs is printed, with its quartiles and range, and the rates of wall time and CPU time (the CPU
time of a threaded kind counts its threads' too).

Run: ``.venv/bin/python benchmarks/versions.py --baseline /work/main [--kinds planned1 env1]``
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
import gymnasium.logger
gymnasium.logger.min_level = gymnasium.logger.ERROR  # v0's "out of date" notice
import gymnasium as gym
import ikservo
kind, chunk = sys.argv[1], int(sys.argv[2])
if kind.startswith("planned"):
    from ikservo.sim.loop.closed_loop import ClosedLoop
    from ikservo.sim.loop.planned import loop_spec
    from ikservo.sim.planning.plan import make_plan
    from ikservo.sim.scenario.scenario import load_scenario
    plan = make_plan(load_scenario("circle"))
    nsim = int(kind.removeprefix("planned"))
    loop = ClosedLoop(loop_spec(plan), nsim)
    per = plan.setpoints.q.shape[0] * nsim  # simulation ticks per run
    def run(n):
        for _ in range(n):
            loop.reset(plan.q0)
            loop.run(plan.setpoints)
        return n * per
elif kind == "sweep16":  # what a tuning batch simulates: 16 servos through run_scenario
    import numpy as np
    from ikservo.sim.planning.plan import make_plan
    from ikservo.sim.scenario.scenario import load_scenario
    plan = make_plan(load_scenario("disturbance_pulse"))
    scale = np.linspace(0.8, 1.25, 16)[:, None]
    gains = tuple(scale * g for g in (plan.gains.kp, plan.gains.ki, plan.gains.kd))
    per = plan.setpoints.q.shape[0] * 16
    def run(n):
        for _ in range(n):
            ikservo.run_scenario("disturbance_pulse", gains=gains, record=False)
        return n * per
else:
    if kind == "env1":
        env = gym.make("ikservo/PumaReach-v0")
    else:
        env = gym.make_vec(
            "ikservo/PumaReach-v0", num_envs=16, vectorization_mode="vector_entry_point"
        )
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(4 * chunk)]
    env.reset(seed=0)
    k = 0
    def run(n):
        global k
        for _ in range(n):
            out = env.step(actions[k % len(actions)])
            k += 1
            if kind == "env1" and (out[2] or out[3]):
                env.reset()
        return n * (1 if kind == "env1" else 16)
run(chunk)  # warm up
print("ready", flush=True)
for line in sys.stdin:
    start, cpu = time.perf_counter(), time.process_time()
    done = run(chunk)
    print(done / (time.perf_counter() - start), done / (time.process_time() - cpu), flush=True)
"""
# each kind: (what its rate counts, work items per chunk: runs of the circle or env steps)
KINDS = {
    "planned1": ("simulation ticks/s", 8),
    "planned64": ("simulation ticks/s", 1),
    "sweep16": ("simulation ticks/s", 1),
    "env1": ("transitions/s", 300),
    "env16": ("transitions/s", 40),
}


class Worker:
    """One checkout's env in a process of its own virtual environment, stepping on request."""

    def __init__(self, checkout: Path, kind: str, chunk: int) -> None:
        """Start the process and wait until its work is built and warm."""
        python = checkout / ".venv" / "bin" / "python"
        self.proc = subprocess.Popen(
            ["nice", str(python), "-c", CODE, kind, str(chunk)], cwd=checkout,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        assert self.proc.stdout is not None
        assert self.proc.stdout.readline().strip() == "ready"

    def chunk(self) -> tuple[float, float]:
        """Run one chunk; its (wall, CPU) rate."""
        assert self.proc.stdin is not None
        assert self.proc.stdout is not None
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        wall, cpu = self.proc.stdout.readline().split()
        return float(wall), float(cpu)

    def close(self) -> None:
        """End the process."""
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait()


def main() -> None:
    """Alternate the two checkouts' chunks; print the rates and the pairs' ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True, help="the other checkout")
    parser.add_argument("--pairs", type=int, default=40, help="chunk pairs per kind")
    parser.add_argument("--kinds", nargs="+", choices=list(KINDS), default=list(KINDS))
    args = parser.parse_args()
    for kind in args.kinds:
        unit, chunk = KINDS[kind]
        workers = [Worker(args.baseline, kind, chunk), Worker(HERE, kind, chunk)]
        base, this = [], []
        for p in range(args.pairs):
            order = (0, 1) if p % 2 == 0 else (1, 0)  # who goes first alternates too
            got = {w: workers[w].chunk() for w in order}
            base.append(got[0])
            this.append(got[1])
        for w in workers:
            w.close()
        for clock, i in (("wall", 0), ("CPU", 1)):
            b, t = [x[i] for x in base], [x[i] for x in this]
            ratios = sorted(y / x for y, x in zip(t, b, strict=True))
            q1, q3 = ratios[len(ratios) // 4], ratios[(3 * len(ratios)) // 4]
            print(
                f"{kind:9s} ({clock:4s}): baseline {statistics.median(b):10,.0f} {unit}, this "
                f"{statistics.median(t):10,.0f}; ratio median {statistics.median(ratios):.3f} "
                f"(quartiles {q1:.3f}-{q3:.3f}, range {ratios[0]:.3f}-{ratios[-1]:.3f}, "
                f"{args.pairs} pairs)",
                flush=True,
            )


if __name__ == "__main__":
    main()
