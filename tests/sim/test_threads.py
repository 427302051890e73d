"""The worker threads that run blocks of simulations (:mod:`ikservo.sim.loop.threads`)."""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ikservo.sim.loop import _tick_table, threads
from ikservo.sim.loop import _tick_workers as kernels
from ikservo.sim.loop._tick import Setpoints
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.planned import loop_spec
from ikservo.sim.planning.plan import Plan, make_plan
from ikservo.sim.scenario.scenario import load_scenario

NSIM = 3  # three blocks: two worker threads
SHORT = ["duration=0.4", "trajectory.approach_time=0.2"]


@pytest.fixture(scope="module")
def plan() -> Plan:
    return make_plan(load_scenario("circle", SHORT))


@pytest.fixture(autouse=True)
def three_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    """One block per simulation whatever the machine has, so the workers are used."""
    monkeypatch.setattr(os, "cpu_count", lambda: NSIM)


FORMS = ("each", "shared")  # setpoints (N, n): taken by one compiled call; (n,): copied first


def _step_all(plan: Plan, loop: ClosedLoop, idle: bool = False, form: str = "each") -> np.ndarray:
    """Step every planned tick one call at a time; the measured q of each, (K, N, n)."""
    out = []
    loop.reset(plan.q0)
    shape = (loop.nsim, plan.chain.n)
    for k in range(plan.setpoints.q.shape[0]):
        if form == "each":
            sp = Setpoints(*(np.broadcast_to(x[k], shape).copy() for x in plan.setpoints))
        else:
            sp = Setpoints(*(x[k] for x in plan.setpoints))  # (n,): the same for every simulation
        out.append(loop.step(sp).measured.q[:, 0].copy())
        if idle and k % 100 == 0:
            _wait_asleep()  # every worker idle long enough to sleep
    return np.array(out)


def _alone(plan: Plan) -> np.ndarray:
    loop = ClosedLoop(loop_spec(plan), 1)
    return _step_all(plan, loop)[:, 0]


def test_one_thread_per_core_claims_a_few_simulations_at_a_time() -> None:
    assert (threads.count(1), threads.chunk(1)) == (1, 1)
    assert (threads.count(2), threads.chunk(2)) == (2, 1)
    assert (threads.count(96), threads.chunk(96)) == (3, 2)  # 16 claims of 2 per thread
    assert threads.chunk(40) == 1


@pytest.mark.parametrize("chunk", [1, 2, 3])
def test_whatever_the_claims_each_simulation_gets_its_bits_alone(
    plan: Plan, chunk: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(threads, "chunk", lambda nsim: chunk)
    nsim = 5
    loop = ClosedLoop(loop_spec(plan), nsim)
    got = _step_all(plan, loop)
    alone = _alone(plan)
    for i in range(nsim):
        assert np.array_equal(got[:, i], alone)


def test_a_thread_that_comes_late_finds_its_share_taken(plan: Plan) -> None:
    """The caller alone runs every simulation, as the threads would; a worker posted after it
    runs none."""
    sp = Setpoints(*(np.broadcast_to(x[0], (NSIM, plan.chain.n)).copy() for x in plan.setpoints))
    threaded = ClosedLoop(loop_spec(plan), NSIM)
    threaded.reset(plan.q0)
    expected = threaded.step(sp).q.copy()
    loop = ClosedLoop(loop_spec(plan), NSIM)
    loop.reset(plan.q0)
    table = loop._prepare(1).table
    for into, given in zip(loop.inputs, sp, strict=True):
        into[:] = given
    _tick_table.open_claims(table.ints)
    _tick_table.entry()(table.rows, table.ints, table.reals, 0)  # no worker posted
    block_ends = np.arange(1, NSIM + 1)  # three threads: a block of one simulation each
    assert (table.claims[:: _tick_table.LINE] >= block_ends).all()  # all claimed by the caller
    q_after = loop._steps[1].state[0]
    np.testing.assert_array_equal(q_after, expected)
    worker = threads._Worker(1)
    worker.start(table.job)
    worker.join()
    np.testing.assert_array_equal(q_after, expected)


@pytest.mark.parametrize("form", FORMS)
def test_one_tick_calls_in_threads_give_each_simulation_its_bits_alone(
    plan: Plan, form: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    compiled = []
    real = threads.step

    def counted(*args: object) -> bool:
        compiled.append(real(*args))  # type: ignore[arg-type]
        return compiled[-1]

    monkeypatch.setattr(threads, "step", counted)
    loop = ClosedLoop(loop_spec(plan), NSIM)
    got = _step_all(plan, loop, form=form)
    for i in range(NSIM):
        assert np.array_equal(got[:, i], _alone(plan))
    assert len(compiled) == got.shape[0] and all(compiled) == (form == "each")


@pytest.mark.parametrize("form", FORMS)
def test_workers_that_fell_asleep_wake_for_the_next_job(plan: Plan, form: str) -> None:
    loop = ClosedLoop(loop_spec(plan), NSIM)
    got = _step_all(plan, loop, idle=True, form=form)  # the next step wakes them, five times
    assert np.array_equal(got[:, 2], _alone(plan))


def _wait_asleep() -> None:
    deadline = time.monotonic() + 10
    while not all(w.asleep for w in threads._WORKERS):
        assert time.monotonic() < deadline, "the workers never went to sleep"
        time.sleep(0.005)


@pytest.mark.parametrize("form", FORMS)
def test_a_failing_worker_raises_in_the_caller_and_the_workers_serve_on(
    plan: Plan, form: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    loop = ClosedLoop(loop_spec(plan), NSIM)
    loop.reset(plan.q0)
    shape = (NSIM, plan.chain.n) if form == "each" else (plan.chain.n,)
    sp = Setpoints(*(np.broadcast_to(x[0], shape).copy() for x in plan.setpoints))
    loop.step(sp)
    _wait_asleep()
    real = kernels.serve

    def broken(control: np.ndarray, spins: int) -> None:
        monkeypatch.setattr(kernels, "serve", real)  # fail once
        raise RuntimeError("worker failed")

    monkeypatch.setattr(kernels, "serve", broken)
    with pytest.raises(RuntimeError, match="worker failed"):
        loop.step(sp)
    assert np.array_equal(_step_all(plan, loop, form=form)[:, 1], _alone(plan))


@pytest.mark.parametrize("asleep", [False, True])
def test_a_ctrl_c_as_the_compiled_step_returns_leaves_no_worker_running(
    plan: Plan, asleep: bool
) -> None:
    loop = ClosedLoop(loop_spec(plan), NSIM)
    loop.reset(plan.q0)
    sp = Setpoints(*(np.broadcast_to(x[0], (NSIM, plan.chain.n)).copy() for x in plan.setpoints))
    loop.step(sp)
    prepared = loop._steps[1]
    if asleep:
        _wait_asleep()  # the job goes to workers asleep: nobody has woken them

    def interrupted(*args: int) -> int:
        prepared.call(*args)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        threads.step(prepared._replace(call=interrupted), loop.tick, id(sp))
    for worker in prepared.workers:
        assert worker.control[kernels.DONE] == worker.control[kernels.GO]


def _child(plan: Plan, loop: ClosedLoop | None, queue: multiprocessing.Queue[object]) -> None:
    loop = loop or ClosedLoop(loop_spec(plan), NSIM)
    queue.put(_step_all(plan, loop)[:, 2].tolist())


@pytest.mark.parametrize("whose", ["its own", "the parent's"])
def test_a_forked_child_starts_its_own_workers(plan: Plan, whose: str) -> None:
    """Also for a loop whose step the parent prepared, naming the parent's workers."""
    parents = ClosedLoop(loop_spec(plan), NSIM)
    _step_all(plan, parents)  # the parent's workers exist, and its step is prepared
    context = multiprocessing.get_context("fork")
    queue: multiprocessing.Queue[object] = context.Queue()
    given = parents if whose == "the parent's" else None
    child = context.Process(target=_child, args=(plan, given, queue))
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
        "from ikservo.sim.loop.closed_loop import ClosedLoop\n"
        "from ikservo.sim.loop.planned import loop_spec\n"
        "from ikservo.sim.planning.plan import make_plan\n"
        "from ikservo.sim.scenario.scenario import load_scenario\n"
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
