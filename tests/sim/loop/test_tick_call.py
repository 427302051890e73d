"""A call of the compiled tick (ikservo.sim.loop._tick_call): its table, one thread or the cores."""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from ikservo.sim.loop import _tick_call as kernel
from ikservo.sim.loop._tick import Call, Setpoints
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.planned import loop_spec
from ikservo.sim.planning.plan import Plan, make_plan
from ikservo.sim.scenario.scenario import load_scenario
from tests import REPO

NSIM = 5  # more simulations than cores: each thread runs several
SHORT = ["duration=0.4", "trajectory.approach_time=0.2"]


@pytest.fixture(scope="module")
def plan() -> Plan:
    return make_plan(load_scenario("circle", SHORT))


def _loop(plan: Plan, threads: bool) -> ClosedLoop:
    """NSIM simulations with gains of their own, over the cores or in this thread."""
    loop = ClosedLoop(loop_spec(plan), NSIM)
    loop._threads = threads
    g, scale = plan.gains, np.linspace(0.8, 1.2, NSIM)[:, None]
    loop.reset(plan.q0, gains=(g.kp * scale, g.ki * scale, g.kd * scale))
    return loop


def _steps(plan: Plan, loop: ClosedLoop) -> np.ndarray:
    """One-tick steps through the plan; the true q each tick began with, (K, N, n)."""
    shape = (loop.nsim, plan.chain.n)
    out = []
    for k in range(plan.setpoints.q.shape[0]):
        sp = Setpoints(*(np.broadcast_to(x[k], shape).copy() for x in plan.setpoints))
        out.append(loop.step(sp).measured.q[:, 0].copy())
    return np.array(out)


def _leaves(value: object) -> list[Any]:
    """The scalars and arrays of a record of records, in order."""
    if isinstance(value, tuple):
        return [leaf for v in value for leaf in _leaves(v)]
    return [value]


def test_the_table_reads_back_as_the_call_it_was_packed_from(plan: Plan) -> None:
    loop = _loop(plan, False)
    table = loop._prepare(1).table
    assert table.rows.shape == (kernel._rows(Call), 4)  # one row per array or scalar
    call = kernel.record(Call, table.rows, 0)
    for got, given in zip(_leaves(call), table.keep, strict=True):
        if isinstance(given, np.ndarray):  # a view of the same memory, of its shape
            assert got.shape == given.shape and got.ctypes.data == given.ctypes.data
        else:
            assert got == given


def test_the_table_refuses_an_array_of_another_layout_and_names_it(plan: Plan) -> None:
    loop = _loop(plan, False)
    c = kernel.record(Call, loop._prepare(1).table.rows, 0)
    wrong = c._replace(setpoints=c.setpoints._replace(qd=np.zeros((6, NSIM)).T))
    with pytest.raises(TypeError, match=r"call\.setpoints\.qd: need a C-ordered f2"):
        kernel.pack(wrong)
    with pytest.raises(TypeError, match=r"call\.status\.alive: need a C-ordered u1, got bool"):
        kernel.pack(c._replace(status=c.status._replace(alive=np.ones(NSIM, bool))))


def test_over_the_cores_each_simulation_gets_the_bits_of_one_thread(plan: Plan) -> None:
    threaded, alone = _loop(plan, True), _loop(plan, False)
    a, b = threaded.run(plan.setpoints), alone.run(plan.setpoints)
    for x, y in zip((*a.trace, *a.servo), (*b.trace, *b.servo), strict=True):
        assert np.array_equal(x, y)
    stepped = _steps(plan, _loop(plan, True))
    assert np.array_equal(stepped, _steps(plan, _loop(plan, False)))
    assert np.array_equal(stepped, a.trace.q.transpose(1, 0, 2))  # a step is a planned tick


def test_n_simulations_give_the_bits_of_n_single_runs(plan: Plan) -> None:
    batch = _loop(plan, True).run(plan.setpoints).trace.q
    g, scale = plan.gains, np.linspace(0.8, 1.2, NSIM)
    for i in range(NSIM):
        one = ClosedLoop(loop_spec(plan), 1)
        one.reset(plan.q0, gains=(g.kp * scale[i], g.ki * scale[i], g.kd * scale[i]))
        assert np.array_equal(one.run(plan.setpoints).trace.q[0], batch[i]), i


def _child(plan: Plan, loop: ClosedLoop, queue: multiprocessing.Queue[object]) -> None:
    g, scale = plan.gains, np.linspace(0.8, 1.2, NSIM)[:, None]
    loop.reset(plan.q0, gains=(g.kp * scale, g.ki * scale, g.kd * scale))
    queue.put(_steps(plan, loop).tolist())


def test_a_child_forked_after_threaded_calls_runs_them_in_one_thread(plan: Plan) -> None:
    """numba's OpenMP threads do not survive a fork: the child's loop runs serially, alike."""
    parents = _loop(plan, True)
    expected = _steps(plan, parents)  # the parent's threads have run
    context = multiprocessing.get_context("fork")
    queue: multiprocessing.Queue[object] = context.Queue()
    child = context.Process(target=_child, args=(plan, parents, queue))
    child.start()
    try:
        got = np.array(queue.get(timeout=120))  # before join: a child exits once it is read
    finally:
        child.join(timeout=10)
        if child.is_alive():
            child.kill()
    assert child.exitcode == 0
    assert np.array_equal(got, expected)


def test_a_script_that_ends_right_after_threaded_steps_exits_cleanly() -> None:
    script = (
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
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
        cwd=REPO, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "stepped"


@pytest.mark.parametrize(("given", "expected"), [(None, "PASSIVE"), ("ACTIVE", "ACTIVE")])
def test_the_threads_sleep_between_calls_unless_the_environment_says(
    given: str | None, expected: str
) -> None:
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if given is not None:
        env["OMP_WAIT_POLICY"] = given
    script = "import os, ikservo.ik._jit\nprint(os.environ['OMP_WAIT_POLICY'])\n"
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=env,
        check=True,
    )  # fmt: skip
    assert done.stdout.strip() == expected
