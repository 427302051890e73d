"""The PUMA closed form against a peer library's on the same geometry, in the same run.

The peer is EAIK (the bench extra, in ``requirements.lock``: a C++ closed form for arms with known
decompositions, from Python), built from this project's PUMA 560 chain: its joint axes H and the
offsets P between points on them, read from the screw axes. Both solve the same random reachable
targets (FK of uniform joint vectors inside the limits, seed 0) for every solution; each peer
solution is checked by this project's FK, and each of ours by its own residual (EAIK computes none:
the row without residuals is the like-for-like one). Rows: one pose per call, ours twice: the typed
records (``solve``: a ``ClosedFormResult`` of ``Solution`` records, what callers use) and the arrays
they are built from (``solve_arrays``), against EAIK's ``IK`` (a list of Python objects); then all
targets in one call on one thread (``solve_many_kernel``, the serial batch; EAIK's ``IK_batched``
with one worker thread), then both libraries' threaded batches (``solve_batch``'s kernel on numba's
threads; ``IK_batched``'s default of 4 workers) on however many cores there are. The last line is
what the records cost: typed / arrays, per repeat.

The machine is shared, so the rows are timed in turn within each of 9 repeats (every row sees the
same load) and each ratio is taken within a repeat: the table gives the median time per pose, the
median ratio ours / peer (< 1: ours is faster) and the spread of that ratio over the repeats.

Run: ``.venv/bin/python benchmarks/ik_peers.py`` (skips the peer rows when EAIK is missing).
"""

from __future__ import annotations

import gc
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

# Run as a script, this folder comes first on sys.path and benchmarks/ik.py would shadow the ik
# package: put the repository root there instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])
import ikservo
from ikservo.ik.chain import Chain
from ikservo.ik.closed_form import _puma_batch
from ikservo.ik.closed_form.axes import point_on_axis
from ikservo.ik.closed_form.puma import PumaIK
from ikservo.ik.kinematics_many import fk_many
from ikservo.models.loader import load

N = 1000
REPEAT = 9


def _targets(chain: Chain) -> np.ndarray:
    rng = np.random.default_rng(0)
    return fk_many(chain, rng.uniform(chain.q_lower, chain.q_upper, (N, chain.n)))


def _peer(chain: Chain) -> object | None:
    """EAIK's robot for this chain's geometry, or None when EAIK is not installed."""
    try:
        from eaik.IK_HP import HPRobot
    except ImportError:
        return None
    S = chain.S_space
    H = S[:3].T.copy()
    points = np.array([point_on_axis(S[:, i]) for i in range(chain.n)])
    P = np.vstack([points[0], np.diff(points, axis=0), chain.M[:3, 3] - points[-1]])
    robot: object = HPRobot(H, P)
    return robot


def _one_per_call(solve: Callable[[np.ndarray], object], T: np.ndarray) -> Callable[[], None]:
    """A batch that solves every target with one call each."""

    def batch() -> None:
        for i in range(N):
            solve(T[i])

    return batch


def _interleaved(batches: dict[str, Callable[[], object]]) -> dict[str, np.ndarray]:
    """Seconds per pose of each batch in each of REPEAT rounds, the batches timed in turn.

    The garbage collector is off meanwhile (as in ``timeit``): the peer's results are thousands
    of Python objects, and a collection they trigger would land in whichever row runs next.
    """
    for batch in batches.values():
        batch()  # warm up caches (and any compilation)
    times = {label: np.empty(REPEAT) for label in batches}
    gc.collect()
    gc.disable()
    try:
        for r in range(REPEAT):
            for label, batch in batches.items():
                start = time.perf_counter()
                batch()
                times[label][r] = (time.perf_counter() - start) / N
    finally:
        gc.enable()
    return times


def _peer_error(chain: Chain, solutions: list[object], T: np.ndarray) -> float:
    """The worst position error of the peer's solutions by this project's FK [m]."""
    worst = 0.0
    for i, solution in enumerate(solutions[:200]):
        q = np.asarray(solution.Q)  # type: ignore[attr-defined]
        if q.size:
            worst = max(worst, float(np.abs(fk_many(chain, q)[:, :3, 3] - T[i, :3, 3]).max()))
    return worst


def main() -> None:
    """Print the table."""
    chain = Chain.from_model(load("puma560").model)
    puma = PumaIK.from_chain(chain)
    T, G = _targets(chain), puma.geometry
    prev, prevs = np.zeros(6), np.zeros((N, 6))
    solve, solve_arrays = puma.solve, puma.solve_arrays
    serial: dict[str, Callable[[], object]] = {
        "typed": _one_per_call(lambda T_i: solve(T_i, prev), T),
        "one": _one_per_call(lambda T_i: solve_arrays(T_i, prev), T),
        "serial": lambda: _puma_batch.solve_many_kernel(T, prevs, G, True),
        "bare": lambda: _puma_batch.solve_many_kernel(T, prevs, G, False),
    }
    threads: dict[str, Callable[[], object]] = {
        "threads": lambda: _puma_batch.solve_batch_kernel(T, prevs, G, True),
    }
    found = np.mean([len(solve_arrays(T[i], prev).rows) for i in range(N)])
    robot = _peer(chain)
    if robot is not None:
        T_peer = T.copy()  # EAIK's tool frame is the last joint's at q = 0: undo ours
        T_peer[:, :3, :3] = T[:, :3, :3] @ chain.M[:3, :3].T
        ik, ik_batched = robot.IK, robot.IK_batched  # type: ignore[attr-defined]
        serial["peer one"] = _one_per_call(ik, T_peer)
        serial["peer serial"] = lambda: ik_batched(T_peer, num_worker_threads=1)
        threads["peer threads"] = lambda: ik_batched(T_peer)
    # threaded rows apart: idle worker threads spin for a while and would slow the next row
    t = {**_interleaved(serial), **_interleaved(threads)}
    tree = Path(ikservo.__file__).resolve().parents[1]
    print(f"ikservo from {tree}", file=sys.stderr)  # which tree ran (not part of the table)
    print(f"PUMA 560, {N} random reachable targets, every solution (ours: {found:.1f} per pose);")
    print(f"medians of {REPEAT} repeats, the rows timed in turn in each")
    print(f"{'solver':<58} {'us/pose':>8} {'ours/peer':>10} {'spread':>12}")
    rows = (
        ("this project, one pose per call, typed records (solve)", "typed", "peer one"),
        ("this project, one pose per call, arrays (solve_arrays)", "one", "peer one"),
        ("EAIK, one pose per call (IK)", "peer one", "peer one"),
        ("this project, batched, one thread (solve_many_kernel)", "serial", "peer serial"),
        ("this project, as above without residuals", "bare", "peer serial"),
        ("EAIK, batched, one thread (IK_batched, 1 worker)", "peer serial", "peer serial"),
        ("this project, batched, threads (solve_batch_kernel)", "threads", "peer threads"),
        ("EAIK, batched, threads (IK_batched, 4 workers)", "peer threads", "peer threads"),
    )
    for label, key, ref in rows:
        if key not in t:
            continue
        line = f"{label:<58} {np.median(t[key]) * 1e6:8.2f}"
        if ref in t:
            ratio = t[key] / t[ref]
            line += f" {np.median(ratio):10.2f}"
            if key != ref:
                line += f"  {ratio.min():5.2f}-{ratio.max():.2f}"
        print(line)
    typed = t["typed"] / t["one"]
    print(f"typed records / arrays (solve / solve_arrays): {np.median(typed):.2f}", end="")
    print(f" ({typed.min():.2f}-{typed.max():.2f} over the repeats)")
    if robot is None:
        print("EAIK is not installed (it is in requirements.lock: make test): no peer rows")
        return
    error = _peer_error(chain, ik_batched(T_peer), T)
    print(f"EAIK's solutions checked by this project's FK: worst position error {error:.1e} m")


if __name__ == "__main__":
    main()
