"""IK on every shipped arm: success and time per solve, next to MuJoCo's kinematics in the same run.

Protocol (the IK issue's), per arm (planar 2R, PUMA 560, Stanford, 4-DOF OpenMANIPULATOR-X):
targets = FK of uniform random joint vectors inside the limits (seed 0; the planar arm's unlimited
joints within ±π). Strict success = position < 1e-6 m, rotation < 1e-6 rad and inside the limits
(the solvers' own tolerance is 1e-10). Warm start = true q + U(-0.05, 0.05); random start = a
uniform draw inside the limits. Baseline: ``mj_kinematics + mj_comPos + mj_jacSite`` per call on
that arm's model, measured in the same run; ratios are × that baseline. Times are per solve,
measured one solve at a time (closed forms: the median of 7 batches, so median = p95; iterative
solvers: median and p95 over the targets). Rows:
- closed form, all solutions (records): :func:`ikservo.ik.closed_form.dispatch.closed_form_solver`
  for the pose;
- closed form, nearest to q_prev: the single-solution path (PUMA, Stanford: the pose; 4-DOF: its
  position + approach angle);
- IK tick, one call per target: :class:`ikservo.ik.tracking.online.TickIK` with the closed form and
  the setpoint rates (J†V and J†(A − J̇q̇)), one target per call (an online tick of one simulation);
- IK tick, all targets in one call: the same, per target (N simulations in one call); and, for
  the arms with a compiled per-tick closed form, the same through the closed form's records (the
  Python path TickIK takes for the other arms and targets), to show what the compiled path saves;
- the PUMA's arrays-only and batched calls; DLS/LM warm and random; Newton-Raphson warm (the body
  form for six joints; the 4-DOF and planar arms have no body-twist NR row).

Below each table, DLS/LM's robustness from random starts at the package's own strict tolerance:
``--starts`` (10,000) reachable targets (FK of uniform joint vectors inside the limits), each
solved once from its own uniform start inside the limits (both drawn from ``--seed``, printed).
Success = ``success`` and, by this project's FK, position < 1e-10 m and rotation < 1e-10 rad
(:data:`ikservo.ik.tolerances.STRICT`) at a q inside the limits; the failures are counted by
reason (the reason up to its parenthesis) and the first few printed with their target and start.

Run: ``.venv/bin/python benchmarks/ik.py`` (``--n 200 --starts 1000`` for a quicker run,
``--arm stanford``).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

# Run as a script, this folder comes first on sys.path and benchmarks/ik.py would shadow the ik
# package: put the repository root there instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])
from benchmarks._timing import per_call_seconds
from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.closed_form.dispatch import ClosedForm, closed_form_family, closed_form_solver
from ikservo.ik.closed_form.puma import PumaIK
from ikservo.ik.closed_form.stanford import StanfordIK
from ikservo.ik.kinematics import fk
from ikservo.ik.numerical.dls import solve_dls
from ikservo.ik.numerical.newton import newton_body
from ikservo.ik.result import ClosedFormResult, IKResult, pose_errors
from ikservo.ik.tolerances import STRICT
from ikservo.ik.tracking.online import TickIK
from ikservo.ik.tracking.trajectory import TrackOptions
from ikservo.models.loader import load

ARMS = ("planar_2r", "puma560", "stanford", "arm4dof")
Row = tuple[str, float, float, float]  # label, success rate, median [s], p95 [s]


def _strict(chain: Chain, r: IKResult) -> bool:
    return (
        r.position_error < 1e-6
        and r.rotation_error < 1e-6
        and chain.within_limits(r.q)
        and bool(np.isfinite(r.q).all())
    )


def _solve_all(chain: Chain, solve: Callable[[int], IKResult], n: int) -> Row:
    """('', success rate, median [s], p95 [s]) of n solves, each timed alone."""
    times, ok = np.empty(n), 0
    for i in range(n):
        start = time.perf_counter()
        r = solve(i)
        times[i] = time.perf_counter() - start
        ok += _strict(chain, r)
    return "", ok / n, float(np.median(times)), float(np.percentile(times, 95))


def _cycling(n: int, fn: Callable[[int], object]) -> Callable[[], None]:
    """A no-argument call that runs fn on target 1, 2, ..., n − 1, 0, 1, ... in turn."""
    k = [0]

    def call() -> None:
        k[0] = (k[0] + 1) % n
        fn(k[0])

    return call


def _timed(label: str, n: int, fn: Callable[[int], object], number: int = 500) -> Row:
    t = per_call_seconds(_cycling(n, fn), number=number)
    return label, 1.0, t, t


def _quality(results: list[ClosedFormResult], Q: np.ndarray) -> str:
    """The closed form's residual, generating-q share and distinct-label share, in words."""
    found = [s for r in results for s in r.solutions]
    position = max(s.position_error for s in found)
    rotation = max(s.rotation_error for s in found)
    has_true = np.mean([
        min((np.abs(s.q - q).max() for s in r.solutions), default=1.0) < 1e-8
        for r, q in zip(results, Q, strict=True)
    ])  # fmt: skip
    distinct = np.mean([len({s.branch for s in r.solutions}) == len(r.solutions) for r in results])
    return (
        f"closed-form residual over {len(found)} solutions: position {position:.1e} m, rotation "
        f"{rotation:.1e} rad; the true q among the solutions: {has_true:.1%}; targets whose "
        f"solutions all carry distinct labels: {distinct:.1%}"
    )


def _nearest(chain: Chain, T: np.ndarray, Q: np.ndarray) -> Callable[[int], object] | None:
    """The arm's single-solution call on target i, or None (the planar arm has none)."""
    family = closed_form_family(chain)
    if isinstance(family, PumaIK | StanfordIK):
        return lambda i: family.nearest(T[i], Q[i])
    if isinstance(family, Arm4DofIK):
        phi = np.array([family.approach(q) for q in Q])
        return lambda i: family.nearest(T[i, :3, 3], phi[i], Q[i])
    return None


def _per_target(tick: TickIK, T: np.ndarray, Q: np.ndarray) -> float:
    """The median over 7 calls of one call on every target, per target [s]."""
    still = np.zeros((len(Q), 6))
    tick.solve(T, still, still, Q, False)
    times = []
    for _ in range(7):
        start = time.perf_counter()
        tick.solve(T, still, still, Q, False)
        times.append((time.perf_counter() - start) / len(Q))
    return float(np.median(times))


def _records_tick(chain: Chain) -> TickIK | None:
    """A TickIK that goes through the closed form's records where a compiled tick exists."""
    tick = TickIK(chain, "analytic", TrackOptions(), 1e-3)
    family = closed_form_family(chain)
    if isinstance(family, Arm4DofIK):  # the same target: (p, the pose's approach angle)

        def closed(T: np.ndarray, prev: np.ndarray, a: Arm4DofIK = family) -> ClosedFormResult:
            return a.solve(T[:3, 3], a.direction_approach(T[:3, 2], T[:3, 3], prev), prev)

        tick.arm4dof, tick.closed = None, closed
    elif isinstance(family, PumaIK | StanfordIK):
        tick.puma = tick.stanford = None
        tick.closed = closed_form_solver(chain, "pose")
    else:
        return None
    return tick


def _ticks(chain: Chain, T: np.ndarray, Q: np.ndarray) -> list[Row]:
    """One IK tick (closed form + rates) per call, and all n targets in one call, per target."""
    n, tick = len(Q), TickIK(chain, "analytic", TrackOptions(), 1e-3)
    still = np.zeros((1, 6))
    one = _timed(
        "IK tick, closed form + rates, one target per call",
        n,
        lambda i: tick.solve(T[i : i + 1], still, still, Q[i : i + 1], False),
    )
    every = _per_target(tick, T, Q)
    rows = [one, (f"IK tick, closed form + rates, x{n} targets per call", 1.0, every, every)]
    records = _records_tick(chain)
    if records is not None:
        t = _per_target(records, T, Q)
        rows.append(("IK tick as above, through the closed form's records", 1.0, t, t))
    return rows


def _puma_rows(puma: PumaIK, T: np.ndarray, Q: np.ndarray) -> list[Row]:
    """The PUMA's arrays-only single calls and its batched calls."""
    n = len(Q)
    rows = [
        _timed("closed form, all solutions as arrays (solve_arrays)", n,
               lambda i: puma.solve_arrays(T[i], Q[i])),
        _timed("closed form, as arrays, no residuals", n,
               lambda i: puma.solve_arrays(T[i], Q[i], residuals=False)),
    ]  # fmt: skip
    for label, residuals in (("", True), (", no residuals", False)):
        puma.solve_batch(T[:2], Q[:2], residuals)
        times = []
        for _ in range(7):
            start = time.perf_counter()
            puma.solve_batch(T, Q, residuals)
            times.append((time.perf_counter() - start) / n)
        t = float(np.median(times))
        rows.append((f"closed form, batched x{n}, per pose{label}", 1.0, t, t))
    return rows


def random_starts(chain: Chain, n: int, seed: int, base: float) -> None:
    """Print DLS/LM's strict success from n random starts on n reachable targets, by reason.

    Args:
        chain: the arm.
        n: targets, one random start each.
        seed: seed of the targets' joint vectors and of the starts (drawn after them).
        base: the baseline's time per call [s], for the ratios.
    """
    rng = np.random.default_rng(seed)
    lower, upper = chain.sample_box
    Q = rng.uniform(lower, upper, (n, chain.n))
    starts = rng.uniform(lower, upper, (n, chain.n))
    T = np.array([fk(chain, q) for q in Q])
    solve_dls(chain, T[0], starts[0])  # compile
    times, restarts = np.empty(n), 0
    failures: list[tuple[int, IKResult]] = []
    for i in range(n):
        start = time.perf_counter()
        r = solve_dls(chain, T[i], starts[i])
        times[i] = time.perf_counter() - start
        restarts += r.restarts
        position, rotation = pose_errors(chain, r.q, T[i])
        if not (r.success and position < STRICT and rotation < STRICT and chain.within_limits(r.q)):
            failures.append((i, r))
    med, p95 = float(np.median(times)), float(np.percentile(times, 95))
    print(
        f"DLS/LM from random starts, strict ({STRICT:g} m, {STRICT:g} rad, inside the limits): "
        f"{n} reachable targets and one uniform start each (seed {seed})"
    )
    print(
        f"  success {n - len(failures)}/{n} ({(n - len(failures)) / n:.2%}); median "
        f"{med * 1e6:.2f} us ({med / base:.2f}x base), p95 {p95 * 1e6:.2f} us, restarts/solve "
        f"{restarts / n:.2f}"
    )
    reasons = Counter(r.reason.split(" (")[0].split(";")[0] for _, r in failures)
    print("  failures by reason:" + (" none" if not reasons else ""))
    for reason, count in reasons.most_common():
        print(f"  {count:6d}  {reason}")
    for i, r in failures[:5]:
        print(f"  target {i}: {r.reason}\n    q_target {np.round(Q[i], 4).tolist()}")
        print(f"    q_start {np.round(starts[i], 4).tolist()}")


def arm(name: str, n: int, n_starts: int, seed: int) -> None:
    """Print one arm's table, then DLS/LM's success from ``n_starts`` random starts (``seed``)."""
    model = load(name).model
    chain = Chain.from_model(model)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    lower, upper = np.maximum(chain.q_lower, -np.pi), np.minimum(chain.q_upper, np.pi)
    Q = rng.uniform(lower, upper, (n, chain.n))
    T = np.array([fk(chain, q) for q in Q])
    warm = Q + rng.uniform(-0.05, 0.05, Q.shape)
    random_start = rng.uniform(lower, upper, Q.shape)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    def mujoco_pose_and_jacobian() -> None:
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, jacr, chain.site_id)

    base = per_call_seconds(mujoco_pose_and_jacobian)
    solve: ClosedForm | None = closed_form_solver(chain, "pose")
    assert solve is not None
    results = [solve(T[i], Q[i]) for i in range(n)]
    rows: list[Row] = [
        ("mj_kinematics+mj_comPos+mj_jacSite (baseline)", 1.0, base, base),
        _timed("closed form, all solutions as records (solve)", n, lambda i: solve(T[i], Q[i])),
    ]
    nearest = _nearest(chain, T, Q)
    if nearest is not None:
        rows.append(_timed("closed form, nearest to q_prev (tracking)", n, nearest))
    rows += _ticks(chain, T, Q)
    family = closed_form_family(chain)
    if isinstance(family, PumaIK):
        rows += _puma_rows(family, T, Q)
    solve_dls(chain, T[0], Q[0])  # compile
    for label, starts in (("warm", warm), ("random", random_start)):
        restarts = [0]

        def dls_from(i: int, s: np.ndarray = starts, count: list[int] = restarts) -> IKResult:
            r = solve_dls(chain, T[i], s[i])
            count[0] += r.restarts
            return r

        _, rate, med, p95 = _solve_all(chain, dls_from, n)
        rows.append(
            (f"DLS/LM {label} start (restarts/solve {restarts[0] / n:.2f})", rate, med, p95)
        )
    if chain.n == 6:
        _, rate, med, p95 = _solve_all(
            chain, lambda i: newton_body(chain, T[i], warm[i], 1e-10, 1e-10, 50), n
        )
        rows.append(("textbook Newton-Raphson (body), warm start", rate, med, p95))
    print(f"{name}, {n} targets (seed 0); baseline {base * 1e6:.2f} us per call")
    print(f"{'method':<52} {'success':>8} {'median us':>10} {'p95 us':>9} {'x base':>8}")
    for label, rate, med, p95 in rows:
        print(f"{label:<52} {rate:8.1%} {med * 1e6:10.2f} {p95 * 1e6:9.2f} {med / base:8.2f}")
    print(_quality(results, Q))
    random_starts(chain, n_starts, seed, base)
    print()


def main() -> None:
    """Print a table per arm."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000, help="targets per arm (default 1000)")
    parser.add_argument("--arm", choices=ARMS, action="append", help="only these arms")
    parser.add_argument(
        "--starts", type=int, default=10_000, help="DLS/LM random starts per arm (default 10000)"
    )
    parser.add_argument("--seed", type=int, default=1, help="seed of those starts (default 1)")
    args = parser.parse_args()
    for name in args.arm or ARMS:
        arm(name, args.n, args.starts, args.seed)


if __name__ == "__main__":
    main()
