"""The worker threads that run blocks of simulations (:mod:`sim.threads`)."""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sim import _tick_workers as kernels
from sim import threads
from sim._tick import Setpoints
from sim.closed_loop import ClosedLoop
from sim.loop import loop_spec
from sim.plan import Plan, make_plan
from sim.scenario import load_scenario

NSIM = 3  # three blocks: two worker threads
SHORT = ["duration=0.4", "trajectory.approach_time=0.2"]


@pytest.fixture(scope="module")
def plan() -> Plan:
    return make_plan(load_scenario("circle", SHORT))


@pytest.fixture(autouse=True)
def three_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    """One block per simulation whatever the machine has, so the workers are used."""
    monkeypatch.setattr(os, "cpu_count", lambda: NSIM)


def _step_all(plan: Plan, loop: ClosedLoop, idle: bool = False) -> np.ndarray:
    """Step every planned tick one call at a time; the measured q of each, (K, N, n)."""
    out = []
    loop.reset(plan.q0)
    for k in range(plan.setpoints.q.shape[0]):
        sp = Setpoints(*(x[k] for x in plan.setpoints))  # (n,): the same for every simulation
        out.append(loop.step(sp).measured.q[:, 0].copy())
        if idle and k % 100 == 0:
            _wait_asleep()  # every worker idle long enough to sleep
    return np.array(out)


def _alone(plan: Plan) -> np.ndarray:
    loop = ClosedLoop(loop_spec(plan), 1)
    return _step_all(plan, loop)[:, 0]


def test_blocks_split_the_simulations_evenly() -> None:
    assert threads.blocks(7) == [(0, 2), (2, 5), (5, 7)]
    assert threads.blocks(2) == [(0, 1), (1, 2)]


def test_one_tick_calls_in_threads_give_each_simulation_its_bits_alone(plan: Plan) -> None:
    loop = ClosedLoop(loop_spec(plan), NSIM)
    got = _step_all(plan, loop)
    for i in range(NSIM):
        assert np.array_equal(got[:, i], _alone(plan))


def test_workers_that_fell_asleep_wake_for_the_next_job(plan: Plan) -> None:
    loop = ClosedLoop(loop_spec(plan), NSIM)
    got = _step_all(plan, loop, idle=True)  # the next step wakes them, five times
    assert np.array_equal(got[:, 2], _alone(plan))


def _wait_asleep() -> None:
    deadline = time.monotonic() + 10
    while not all(w._asleep for w in threads._WORKERS):
        assert time.monotonic() < deadline, "the workers never went to sleep"
        time.sleep(0.005)


def test_a_failing_worker_raises_in_the_caller_and_the_workers_serve_on(
    plan: Plan, monkeypatch: pytest.MonkeyPatch
) -> None:
    loop = ClosedLoop(loop_spec(plan), NSIM)
    loop.reset(plan.q0)
    sp = Setpoints(*(x[0] for x in plan.setpoints))
    loop.step(sp)
    _wait_asleep()
    real = kernels.serve

    def broken(control: np.ndarray, spins: int) -> None:
        monkeypatch.setattr(kernels, "serve", real)  # fail once
        raise RuntimeError("worker failed")

    monkeypatch.setattr(kernels, "serve", broken)
    with pytest.raises(RuntimeError, match="worker failed"):
        loop.step(sp)
    assert np.array_equal(_step_all(plan, loop)[:, 1], _alone(plan))


def _child(plan: Plan, queue: multiprocessing.Queue[object]) -> None:
    queue.put(_step_all(plan, ClosedLoop(loop_spec(plan), NSIM))[:, 2].tolist())


def test_a_forked_child_starts_its_own_workers(plan: Plan) -> None:
    _step_all(plan, ClosedLoop(loop_spec(plan), NSIM))  # the parent's workers exist
    context = multiprocessing.get_context("fork")
    queue: multiprocessing.Queue[object] = context.Queue()
    child = context.Process(target=_child, args=(plan, queue))
    child.start()
    child.join(timeout=60)
    if child.is_alive():
        child.kill()
        pytest.fail("the forked child hung on the parent's worker threads")
    assert child.exitcode == 0
    assert np.array_equal(np.array(queue.get(timeout=5)), _alone(plan))


def test_a_script_that_ends_right_after_a_step_exits_cleanly() -> None:
    """The workers are still polling then: the exit waits for them to sleep."""
    script = (
        "import os\n"
        "os.cpu_count = lambda: 3\n"
        "from sim.closed_loop import ClosedLoop\n"
        "from sim.loop import loop_spec\n"
        "from sim.plan import make_plan\n"
        "from sim.scenario import load_scenario\n"
        f"plan = make_plan(load_scenario('circle', {SHORT!r}))\n"
        "loop = ClosedLoop(loop_spec(plan), 3)\n"
        "loop.reset(plan.q0)\n"
        "for k in range(50):\n"
        "    loop.step(type(plan.setpoints)(*(x[k] for x in plan.setpoints)))\n"
        "print('stepped')\n"
    )
    for _ in range(3):
        done = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
            cwd=Path(__file__).resolve().parents[2], check=False,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr[-2000:]
        assert done.stdout.strip() == "stepped"
