"""One family of closed forms: the planar 2R, PUMA, Stanford and 4-DOF solvers pass the same tests.

Through :func:`ikservo.ik.closed_form.dispatch.closed_form_solver`, for pose and position targets: a
random reachable target (MuJoCo's FK of a random q inside the limits) round-trips through MuJoCo's
FK to 1e-12, the generating q is among the solutions, each solution carries its own distinct label,
and a target out of reach fails with a reason and no NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cache

import mujoco
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.closed_form.dispatch import Family, closed_form_family, closed_form_solver
from ikservo.ik.closed_form.stanford import StanfordIK
from ikservo.ik.lie import rotation_angle
from ikservo.ik.result import ClosedFormResult, TargetKind
from ikservo.models.errors import ConfigError
from ikservo.models.loader import load

ARMS = ("planar_2r", "puma560", "stanford", "arm4dof")
EXACT = 1e-12  # [m] and [rad]: the round trip through MuJoCo's FK


@dataclass(frozen=True)
class Arm:
    """One arm: its model, chain, closed form and a way to label a configuration."""

    model: mujoco.MjModel
    data: mujoco.MjData
    chain: Chain
    family: Family
    reach: float  # [m] an upper bound of the tool point's distance from the base

    def label(self, q: np.ndarray) -> str:
        f = self.family  # PUMA and planar: label(q); Stanford and 4-DOF: branch_label(q)
        return f.branch_label(q) if isinstance(f, StanfordIK | Arm4DofIK) else f.label(q)

    def random_q(self, seed: int) -> np.ndarray:
        lower = np.maximum(self.chain.q_lower, -np.pi)  # the planar arm's joints are unlimited
        upper = np.minimum(self.chain.q_upper, np.pi)
        return np.random.default_rng(seed).uniform(lower, upper)

    def mujoco_pose(self, q: np.ndarray) -> np.ndarray:
        """T_world_ee by MuJoCo's own forward kinematics, shape (4, 4)."""
        self.data.qpos[self.chain.qpos_adr] = q
        mujoco.mj_kinematics(self.model, self.data)
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self.chain.site_id].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self.chain.site_id]
        return T


@cache
def arm(name: str) -> Arm:
    model = load(name).model
    chain = Chain.from_model(model)
    family = closed_form_family(chain)
    assert family is not None, name
    a = Arm(model, mujoco.MjData(model), chain, family, 0.0)
    # twice the farthest tool point of 200 random configurations
    reach = max(float(np.linalg.norm(a.mujoco_pose(a.random_q(k))[:3, 3])) for k in range(200))
    return replace(a, reach=2.0 * reach)


def _solve(a: Arm, kind: TargetKind, T: np.ndarray, q_prev: np.ndarray) -> ClosedFormResult:
    solve = closed_form_solver(a.chain, kind)
    assert solve is not None
    return solve(T, q_prev)


@pytest.mark.parametrize("kind", ["pose", "position"])
@pytest.mark.parametrize("name", ARMS)
@given(seed=st.integers(0, 2**32 - 1))
def test_reachable_targets_round_trip_through_mujoco(
    name: str, kind: TargetKind, seed: int
) -> None:
    a = arm(name)
    q = a.random_q(seed)
    T = a.mujoco_pose(q)
    result = _solve(a, kind, T, q)
    assert result.success, result.reason
    for s in result.solutions:
        T_s = a.mujoco_pose(s.q)
        assert np.linalg.norm(T_s[:3, 3] - T[:3, 3]) < EXACT
        assert s.position_error < EXACT
        if kind == "pose":
            assert rotation_angle(np.ascontiguousarray(T_s[:3, :3].T @ T[:3, :3])) < EXACT
            assert s.rotation_error < EXACT
        else:
            assert np.isnan(s.rotation_error)  # not a target
        assert a.chain.within_limits(s.q) and np.isfinite(s.q).all()
        assert s.branch == a.label(s.q)
    assert len({s.branch for s in result.solutions}) == len(result.solutions)
    assert min(np.abs(s.q - q).max() for s in result.solutions) < 1e-8  # the generating q


@pytest.mark.parametrize("kind", ["pose", "position"])
@pytest.mark.parametrize("name", ARMS)
@given(
    seed=st.integers(0, 2**32 - 1),
    factor=st.floats(1.0, 10.0),
    direction=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
)
def test_targets_out_of_reach_fail_with_a_reason_and_no_nan(
    name: str, kind: TargetKind, seed: int, factor: float, direction: tuple[float, float, float]
) -> None:
    a = arm(name)
    u = np.array(direction)
    if not np.linalg.norm(u) > 1e-3:
        u = np.array([1.0, 0.0, 0.0])
    q = a.random_q(seed)
    T = a.mujoco_pose(q)
    T[:3, 3] = factor * a.reach * u / np.linalg.norm(u)  # beyond any tool point
    result = _solve(a, kind, T, q)
    assert not result.success and result.solutions == ()
    assert result.reason and "nan" not in result.reason.lower()
    assert result.reason.startswith(("outside the workspace", "orientation not reachable",
                                     "position not reachable"))  # fmt: skip


@pytest.mark.parametrize("name", ARMS)
def test_non_finite_targets_are_config_errors(name: str) -> None:
    a = arm(name)
    T = a.mujoco_pose(a.random_q(0))
    T[1, 3] = np.nan
    for kind in ("pose", "position"):
        with pytest.raises(ConfigError, match="T_sd"):
            _solve(a, kind, T, a.random_q(0))


def test_every_shipped_model_has_its_family() -> None:
    names = {name: type(arm(name).family).__name__ for name in ARMS}
    assert names == {
        "planar_2r": "Planar2R", "puma560": "PumaIK", "stanford": "StanfordIK",
        "arm4dof": "Arm4DofIK",
    }  # fmt: skip
