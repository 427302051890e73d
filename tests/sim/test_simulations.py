"""The worker threads that run blocks of simulations in parallel."""

from __future__ import annotations

import multiprocessing
import threading

import numpy as np
import pytest

from sim import simulations


def _record(rows: object, block: tuple[int, int], reals: np.ndarray) -> None:
    """A job: marks its own block in ``reals``."""
    start, stop = block
    reals[start:stop] += 1.0


def _fails_in_block_one(rows: object, block: tuple[int, int], reals: np.ndarray) -> None:
    start, stop = block
    if start == 1:
        raise RuntimeError("block one")
    threading.Event().wait(0.05)  # the other blocks finish after the failure
    reals[start:stop] += 1.0


def _blocks(n: int) -> list[tuple[int, int]]:
    return [(i, i + 1) for i in range(n)]


def test_every_block_runs_once() -> None:
    reals = np.zeros(4)
    simulations.run_blocks(_record, None, _blocks(4), reals)  # type: ignore[arg-type]
    np.testing.assert_array_equal(reals, 1.0)


def test_one_failing_block_still_waits_for_all_the_others() -> None:
    reals = np.zeros(4)
    with pytest.raises(RuntimeError, match="block one"):
        simulations.run_blocks(_fails_in_block_one, None, _blocks(4), reals)  # type: ignore[arg-type]
    np.testing.assert_array_equal(reals, [1.0, 0.0, 1.0, 1.0])  # none still running
    simulations.run_blocks(_record, None, _blocks(4), reals)  # type: ignore[arg-type]
    np.testing.assert_array_equal(reals, [2.0, 1.0, 2.0, 2.0])  # and the workers serve on


def _run_in_child(queue: multiprocessing.Queue[object]) -> None:
    reals = np.zeros(3)
    simulations.run_blocks(_record, None, _blocks(3), reals)  # type: ignore[arg-type]
    queue.put(reals.tolist())


def test_a_forked_child_starts_its_own_workers() -> None:
    simulations.run_blocks(_record, None, _blocks(3), np.zeros(3))  # type: ignore[arg-type]
    context = multiprocessing.get_context("fork")
    queue: multiprocessing.Queue[object] = context.Queue()
    child = context.Process(target=_run_in_child, args=(queue,))
    child.start()
    child.join(timeout=30)
    if child.is_alive():
        child.kill()
        pytest.fail("the forked child hung on the parent's worker threads")
    assert child.exitcode == 0
    assert queue.get(timeout=5) == [1.0, 1.0, 1.0]
