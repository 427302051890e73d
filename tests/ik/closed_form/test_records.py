"""The closed forms' typed records: built from the kernels' numbers, the same bits, read-only."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form import _puma_batch
from ikservo.ik.closed_form._puma_kernel import MAX_SOLUTIONS
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.closed_form.puma import PumaIK, branch_label
from ikservo.ik.closed_form.stanford import StanfordIK, label
from ikservo.ik.kinematics import fk
from ikservo.ik.result import ClosedFormResult, Solution
from ikservo.models.errors import ConfigError
from ikservo.models.loader import keyframe_qpos, load

PUMA_CHAIN = Chain.from_model(load("puma560").model)
PUMA = PumaIK.from_chain(PUMA_CHAIN)
# unlimited joints: all 8 solutions survive, so the records of a full kernel output are built too
OPEN_CHAIN = replace(PUMA_CHAIN, q_lower=np.full(6, -np.inf), q_upper=np.full(6, np.inf))
OPEN = PumaIK.from_chain(OPEN_CHAIN)
STANFORD_CHAIN = Chain.from_model(load("stanford").model)
STANFORD = StanfordIK.from_chain(STANFORD_CHAIN)
STRETCH = -np.pi / 2 + np.arctan2(0.0203, 0.4318)  # θ3 with the forearm in line with link 2
# what a PUMA target is: FK of random q inside the limits, with the wrist aligned (θ5 = 0), the
# elbow stretched, or a random pose (mostly out of reach or outside the joint ranges)
KINDS = ("inside", "wrist aligned", "stretched", "random pose")


def _assert_records(result: ClosedFormResult, n: int) -> None:
    """Named tuples of the documented types: q an (n,) float array, Python floats, a str."""
    assert type(result) is ClosedFormResult and type(result.singular) is bool
    assert type(result.dropped_outside_limits) is int and type(result.reason) is str
    assert type(result.solutions) is tuple
    for s in result.solutions:
        assert type(s) is Solution and type(s.branch) is str
        assert type(s.position_error) is float and type(s.rotation_error) is float
        assert type(s.q) is np.ndarray and s.q.shape == (n,) and s.q.dtype == np.float64
        with pytest.raises(AttributeError):  # read-only
            s.position_error = 0.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        result.reason = ""  # type: ignore[misc]


def _puma_target(kind: str, seed: int, chain: Chain) -> tuple[np.ndarray, np.ndarray]:
    """A target pose (4, 4) of the given kind and a previous q (6,) near it."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(np.maximum(chain.q_lower, -np.pi), np.minimum(chain.q_upper, np.pi))
    if kind == "wrist aligned":
        q[4] = 0.0
    elif kind == "stretched":
        q[2] = STRETCH
    T = fk(chain, q)
    if kind == "random pose":
        T = fk(chain, rng.uniform(-np.pi, np.pi, 6))
        T[:3, 3] = rng.uniform(-0.9, 0.9, 3)
    return T, q + rng.normal(0.0, 0.05, 6)


def _assert_equal(a: ClosedFormResult, b: ClosedFormResult) -> None:
    """Every bit of two results equal: each q, label, error and the outcome's fields."""
    assert len(a.solutions) == len(b.solutions)
    for x, y in zip(a.solutions, b.solutions, strict=True):
        assert np.array_equal(x.q, y.q) and x[1:] == y[1:]  # branch, position and rotation error
    assert a[1:] == b[1:]  # dropped, reason, singular


@given(st.sampled_from(KINDS), st.integers(0, 2**32 - 1), st.booleans())
def test_puma_records_are_the_arrays_bit_for_bit(kind: str, seed: int, open_arm: bool) -> None:
    """solve's records carry solve_arrays' rows and equal a batch's records of the same pose."""
    solver, chain = (OPEN, OPEN_CHAIN) if open_arm else (PUMA, PUMA_CHAIN)
    T, prev = _puma_target(kind, seed, chain)
    typed, arrays = solver.solve(T, prev), solver.solve_arrays(T, prev)
    _assert_records(typed, 6)
    found = typed.solutions
    assert np.array_equal(np.reshape([s.q for s in found], (-1, 6)), arrays.q)  # every bit
    assert [s.branch for s in found] == [branch_label(int(c)) for c in arrays.rows[:, 6]]
    assert [s.position_error for s in found] == arrays.rows[:, 7].tolist()
    assert [s.rotation_error for s in found] == arrays.rows[:, 8].tolist()
    assert typed.dropped_outside_limits == arrays.dropped_outside_limits
    assert typed.reason == arrays.reason
    assert typed.singular == (bool(arrays.flags) and arrays.status == 0)
    _assert_equal(typed, solver.solve_batch(T[None], prev[None]).result(0))


def test_puma_random_poses_reach_every_outcome() -> None:
    """The property's targets include each kind of outcome, so each path of result_of is run."""
    reasons = set()
    for kind in KINDS:
        for seed in range(40):
            T, prev = _puma_target(kind, seed, PUMA_CHAIN)
            reasons.add(PUMA.solve(T, prev).reason.split(":")[0].split(" (")[0])
    assert {"inside the workspace", "outside the workspace", "singular"} <= reasons
    assert "every solution is outside the joint ranges" in reasons


def test_the_records_kernel_returns_every_slot() -> None:
    """Its tuples are unrolled by hand: one entry per slot of the kernel's output."""
    T, prev = _puma_target("inside", 0, OPEN_CHAIN)
    q, codes, position, rotation, *_ = _puma_batch.solve_records_kernel(T, prev, OPEN.geometry)
    assert len(q) == 8 and len(codes) == len(position) == len(rotation) == MAX_SOLUTIONS
    assert all(type(c) is int for c in codes) and all(type(e) is float for e in position)


def test_puma_solutions_do_not_share_their_q() -> None:
    q = np.array([0.4, 0.7, -2.6, 0.5, 0.8, -0.3])
    first, *rest = PUMA.solve(fk(PUMA_CHAIN, q), q).solutions
    before = [s.q.copy() for s in rest]
    first.q[:] = 99.0  # a caller writing into one solution leaves the others alone
    assert all(np.array_equal(s.q, b) for s, b in zip(rest, before, strict=True))
    again = PUMA.solve(fk(PUMA_CHAIN, q), q).solutions  # and the next call's records
    assert all(np.array_equal(s.q, b) for s, b in zip(again[1:], before, strict=True))


def test_puma_solve_takes_array_likes_and_refuses_wrong_shapes() -> None:
    q = keyframe_qpos(load("puma560").model)[PUMA_CHAIN.qpos_adr]
    T = fk(PUMA_CHAIN, q)
    _assert_equal(PUMA.solve(T.tolist(), q.tolist()), PUMA.solve(T, q))
    strided = np.repeat(q, 2)[::2]  # the same numbers, not contiguous
    _assert_equal(PUMA.solve(np.asfortranarray(T), strided), PUMA.solve(T, q))
    _assert_equal(PUMA.solve(T), PUMA.solve(T, np.zeros(6)))  # q_prev defaults to zeros
    with pytest.raises(ConfigError, match=r"T_sd must be \(4, 4\)"):
        PUMA.solve(T[:3, :3], q)
    with pytest.raises(ConfigError, match=r"q_prev \(6,\)"):
        PUMA.solve(T, q[:5])


def _inside(chain: Chain, seed: int) -> np.ndarray:
    """A random configuration well inside the joint ranges."""
    lower, upper = np.maximum(chain.q_lower, -2.0), np.minimum(chain.q_upper, 2.0)
    fraction = np.random.default_rng(seed).uniform(0.2, 0.8, chain.n)
    inside: np.ndarray = lower + fraction * (upper - lower)
    return inside


@given(st.integers(0, 2**32 - 1))
def test_stanford_records_are_the_kernels_arrays(seed: int) -> None:
    q = _inside(STANFORD_CHAIN, seed)
    T = fk(STANFORD_CHAIN, q)
    result = STANFORD.solve(T, q)
    assert result.success
    _assert_records(result, 6)
    out = STANFORD._arrays(T, q)
    assert np.array_equal(np.reshape([s.q for s in result.solutions], (-1, 6)), out.q[: out.found])
    assert [s.branch for s in result.solutions] == [label(int(c)) for c in out.codes[: out.found]]
    errors = [[s.position_error, s.rotation_error] for s in result.solutions]
    assert errors == out.err[: out.found].tolist()


def test_arm4dof_records_have_the_same_types() -> None:
    chain = Chain.from_model(load("arm4dof").model)
    arm = Arm4DofIK.from_chain(chain)
    q = _inside(chain, 0)
    p = fk(chain, q)[:3, 3]
    for result in (arm.solve(p, arm.approach(q), q), arm.solve_pose(fk(chain, q), q)):
        assert result.success
        _assert_records(result, 4)
        assert min(np.abs(s.q - q).max() for s in result.solutions) < 1e-9
