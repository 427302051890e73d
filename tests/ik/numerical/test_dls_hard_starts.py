"""DLS from random starts on the targets it used to miss (issue 31): crowded limits, singular wrist.

The class: reachable PUMA targets whose in-limit solutions all lie near a joint limit (the other
branches are outside the limits). Iterates projected into the limits were pinned on a limit short
of them (1-7 % of single attempts converged, so 51 attempts missed about 1 target in 1000), and
beside the wrist singularity (|q5| ≲ 4e-4 rad) a damping that shrank ×0.3 per step stalled
attempts a few micrometres away. Targets are generated from seeded RNGs; success is strict (the
package's tolerance, by this project's FK, inside the limits).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.puma import PumaIK
from ikservo.ik.kinematics import fk
from ikservo.ik.numerical.dls import DLSOptions, solve_dls
from ikservo.ik.result import pose_errors
from ikservo.ik.tolerances import STRICT

SEEDS = st.integers(0, 2**32 - 1)
CROWD = 0.05  # [rad] every in-limit solution has some joint this close to a limit
PER_SEED = 5  # targets per generated example


def _near_limits(chain: Chain, rng: np.random.Generator) -> np.ndarray:
    """A uniform q inside the limits with two of the arm joints (j1-j3) within CROWD of a limit."""
    lo, hi = chain.q_lower, chain.q_upper
    q = rng.uniform(lo, hi)
    for j in rng.choice(3, size=2, replace=False):
        d = rng.uniform(0.0, CROWD)
        q[j] = lo[j] + d if rng.random() < 0.5 else hi[j] - d
    return q


def _crowded(chain: Chain, puma: PumaIK, rng: np.random.Generator) -> np.ndarray:
    """A q whose pose's in-limit solutions (by the closed form) all lie within CROWD of a limit."""
    lo, hi = chain.q_lower, chain.q_upper
    for _ in range(100):  # about 7 in 10 draws qualify
        q = _near_limits(chain, rng)
        solutions = puma.solve(fk(chain, q), q).solutions
        if all(np.min(np.minimum(s.q - lo, hi - s.q)) < CROWD for s in solutions):
            return q
    raise AssertionError("no crowded target in 100 draws")


def _assert_strict(chain: Chain, T: np.ndarray, q0: np.ndarray) -> None:
    result = solve_dls(chain, T, q0)
    assert result.success, result.reason
    position, rotation = pose_errors(chain, result.q, T)
    assert position < STRICT and rotation < STRICT
    assert chain.within_limits(result.q)


@given(SEEDS)
def test_targets_crowded_against_the_limits_are_solved(puma_chain: Chain, seed: int) -> None:
    rng = np.random.default_rng(seed)
    puma = PumaIK.from_chain(puma_chain)
    for _ in range(PER_SEED):
        T = fk(puma_chain, _crowded(puma_chain, puma, rng))
        _assert_strict(puma_chain, T, rng.uniform(puma_chain.q_lower, puma_chain.q_upper))


@given(SEEDS)
def test_wrist_singular_targets_near_the_limits_are_solved(puma_chain: Chain, seed: int) -> None:
    # the old solver missed about 1 in 6 of these from a random start
    rng = np.random.default_rng(seed)
    for _ in range(PER_SEED):
        q = _near_limits(puma_chain, rng)
        q[4] = rng.uniform(-4e-4, 4e-4)
        T = fk(puma_chain, q)
        _assert_strict(puma_chain, T, rng.uniform(puma_chain.q_lower, puma_chain.q_upper))


@pytest.mark.parametrize(
    "q_target",
    [
        # benchmarks/ik.py --seed 0, target 2418: 2 in-limit solutions, 0.095, 0.029 rad off a limit
        [2.5816009642519977, -0.6011022877088952, -3.832217805857263, 2.938271481259678,
         1.4539331385990917, -4.387059383728843],
        # --seed 3, target 8476: a singular wrist (q5 = -4.9e-5 rad), j1-j3 ~0.2 rad from a limit
        [-2.563321104515522, -0.5977697191608389, -3.69298544088804, 2.1374994673335963,
         -4.923211610852185e-05, 2.283874210727803],
    ],
)  # fmt: skip
def test_single_attempts_reach_the_formerly_failing_targets(
    puma_chain: Chain, q_target: list[float]
) -> None:
    # per attempt, what the restarts multiply: 46 and 31 of 200 now, 2 and 0 when projected
    T = fk(puma_chain, np.array(q_target))
    starts = np.random.default_rng(7).uniform(puma_chain.q_lower, puma_chain.q_upper, (200, 6))
    single = DLSOptions(max_restarts=0)
    converged = sum(solve_dls(puma_chain, T, q0, single).success for q0 in starts)
    assert converged >= 15


def test_a_solution_on_the_limits_is_found_from_a_warm_start(puma_chain: Chain) -> None:
    # j2 on its lower limit, j5 on its upper one: the free iterates end there within rounding
    q = np.array([0.3, puma_chain.q_lower[1], -1.0, 0.4, puma_chain.q_upper[4], 0.2])
    result = solve_dls(puma_chain, fk(puma_chain, q), q + 0.02)
    assert result.success and result.restarts == 0, result.reason
    assert puma_chain.within_limits(result.q)
    np.testing.assert_allclose(result.q, q, atol=1e-8)


def test_a_converged_angle_is_shifted_by_two_pi_into_the_limits(puma_chain: Chain) -> None:
    # from j6 = 4.55 the nearest solution has j6 = -1.6 + 2π = 4.68, past the upper limit 4.64
    q = np.array([0.3, 0.5, -1.0, 0.4, 0.6, -1.6])
    start = q.copy()
    start[5] = 4.55
    result = solve_dls(puma_chain, fk(puma_chain, q), start)
    assert result.success and result.restarts == 0, result.reason
    np.testing.assert_allclose(result.q, q, atol=1e-8)


def test_a_position_solved_only_along_the_limits_is_found(puma_chain: Chain) -> None:
    # benchmarks' seed 1, position target 1795 of 3000 from its start: every free attempt converged
    # outside the limits (51 of 51) until a redundant target's attempt went on from its clipped q
    q = np.array([1.396229565891042, 3.667928086711, -3.918274959077318, 0.5699700828534304,
                  -1.5280190155067452, -4.595410887908588])  # fmt: skip
    rng = np.random.default_rng(1)
    rng.uniform(puma_chain.q_lower, puma_chain.q_upper, (3000, 6))
    start = rng.uniform(puma_chain.q_lower, puma_chain.q_upper, (3000, 6))[1795]
    result = solve_dls(puma_chain, fk(puma_chain, q), start, target="position")
    assert result.success, result.reason
    assert puma_chain.within_limits(result.q)
    assert np.linalg.norm(fk(puma_chain, result.q)[:3, 3] - fk(puma_chain, q)[:3, 3]) < STRICT
