"""FK and Jacobians equal MuJoCo's own (mj_kinematics, mj_jacSite) and finite differences."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import (
    fk,
    fk_body,
    jacobian_body,
    jacobian_space,
    mujoco_jacobians,
)
from ikservo.ik.kinematics_many import link_frames
from ikservo.ik.lie import exp_se3, inv_se3, log_se3
from ikservo.models.errors import ConfigError, UnknownNameError
from ikservo.models.loader import load

ATOL = 1e-10

# A chain with a slide joint, two joints in one body, a non-zero ref and a tilted base: any chain.
ODD_CHAIN = """
<mujoco><compiler angle="radian"/>
  <worldbody>
    <body pos="0.1 0.2 0.3" euler="0.3 -0.2 0.5">
      <joint name="a" type="hinge" axis="0 1 1" pos="0.05 0 0" ref="0.4"/>
      <joint name="b" type="slide" axis="1 0 0" range="-0.5 0.5"/>
      <geom size="0.05"/>
      <body pos="0.4 0 0.1" euler="0.1 0.7 0">
        <joint name="c" type="hinge" axis="1 0 0"/>
        <geom size="0.05"/>
        <site name="tip" pos="0.3 -0.1 0.2" euler="0.2 0.1 -0.4"/>
      </body>
    </body>
    <body name="other"><freejoint/><geom size="0.1"/></body>
  </worldbody>
</mujoco>
"""


def _models() -> dict[str, tuple[mujoco.MjModel, Chain]]:
    out = {}
    for name in ("puma560", "planar_2r"):
        model = load(name).model
        out[name] = (model, Chain.from_model(model))
    odd = mujoco.MjModel.from_xml_string(ODD_CHAIN)
    out["odd"] = (odd, Chain.from_model(odd, "tip"))
    return out


MODELS = _models()


def _random_q(chain: Chain, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(chain.q_lower), chain.q_lower, -np.pi)
    hi = np.where(np.isfinite(chain.q_upper), chain.q_upper, np.pi)
    return rng.uniform(lo, hi)


def _mujoco_at(model: mujoco.MjModel, chain: Chain, q: np.ndarray) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qpos[chain.qpos_adr] = q
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    return data


@pytest.mark.parametrize("name", list(MODELS))
@given(seed=st.integers(0, 2**32 - 1))
def test_fk_and_jacobians_equal_mujoco(name: str, seed: int) -> None:
    model, chain = MODELS[name]
    q = _random_q(chain, seed)
    T_mj, J_s_mj, J_b_mj = mujoco_jacobians(model, _mujoco_at(model, chain, q), chain)
    np.testing.assert_allclose(fk(chain, q), T_mj, atol=ATOL)
    np.testing.assert_allclose(fk_body(chain, q), T_mj, atol=ATOL)
    np.testing.assert_allclose(jacobian_space(chain, q), J_s_mj, atol=ATOL)
    np.testing.assert_allclose(jacobian_body(chain, q), J_b_mj, atol=ATOL)


@pytest.mark.parametrize("name", ["puma560", "planar_2r", "odd_without_free_body"])
@given(seed=st.integers(0, 2**32 - 1))
def test_link_frames_equal_mujoco_body_poses(name: str, seed: int) -> None:
    if name == "odd_without_free_body":
        xml = ODD_CHAIN.replace('<body name="other"><freejoint/><geom size="0.1"/></body>', "")
        model = mujoco.MjModel.from_xml_string(xml)
        chain = Chain.from_model(model, "tip")
    else:
        model, chain = MODELS[name]
    assert np.all(chain.body_depth >= 0)
    Q = np.array([_random_q(chain, seed + k) for k in range(3)])
    T = link_frames(chain, Q)
    for k in range(3):
        data = _mujoco_at(model, chain, Q[k])
        np.testing.assert_allclose(T[k, :, :3, 3], data.xpos, atol=ATOL)
        np.testing.assert_allclose(T[k, :, :3, :3], data.xmat.reshape(-1, 3, 3), atol=ATOL)


def test_a_body_moved_off_the_chain_has_no_link_frame() -> None:
    model, chain = MODELS["odd"]  # its free body is not moved by the chain's joints
    other = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "other")
    assert chain.body_depth.tolist() == [0, 2, 3, -1] and other == 3
    T = link_frames(chain, np.zeros((1, chain.n)))
    assert np.isnan(T[0, other]).all() and np.isfinite(T[0, :other]).all()


@pytest.mark.parametrize("name", list(MODELS))
@given(seed=st.integers(0, 2**32 - 1))
def test_jacobians_match_finite_differences(name: str, seed: int) -> None:
    _, chain = MODELS[name]
    q = _random_q(chain, seed)
    h = 1e-6
    T = fk(chain, q)
    J_b_fd = np.empty((6, chain.n))
    J_s_fd = np.empty((6, chain.n))
    for i in range(chain.n):
        dq = np.zeros(chain.n)
        dq[i] = h
        T_plus, T_minus = fk(chain, q + dq), fk(chain, q - dq)
        J_b_fd[:, i] = (log_se3(inv_se3(T) @ T_plus) - log_se3(inv_se3(T) @ T_minus)) / (2 * h)
        J_s_fd[:, i] = (log_se3(T_plus @ inv_se3(T)) - log_se3(T_minus @ inv_se3(T))) / (2 * h)
    np.testing.assert_allclose(jacobian_body(chain, q), J_b_fd, atol=1e-7)
    np.testing.assert_allclose(jacobian_space(chain, q), J_s_fd, atol=1e-7)


def test_space_and_body_jacobians_are_related_by_the_adjoint() -> None:
    from ikservo.ik.lie import adjoint

    _, chain = MODELS["puma560"]
    q = _random_q(chain, 7)
    np.testing.assert_allclose(
        jacobian_space(chain, q), adjoint(fk(chain, q)) @ jacobian_body(chain, q), atol=1e-12
    )


def test_screw_axis_exponential_moves_the_joint() -> None:
    # Rotating joint 1 of the 2R arm by π/2 takes the tool from (2, 0) to (0, 2).
    _, chain = MODELS["planar_2r"]
    np.testing.assert_allclose(
        (exp_se3(chain.S_space[:, 0] * np.pi / 2) @ chain.M)[:3, 3], [0, 2, 0], atol=1e-15
    )


def test_odd_chain_reads_slide_and_limits() -> None:
    _, chain = MODELS["odd"]
    assert chain.joint_names == ("a", "b", "c")
    assert chain.revolute.tolist() == [True, False, True]
    np.testing.assert_allclose(chain.S_space[:3, 1], 0.0)
    assert chain.q_lower[1] == -0.5
    assert chain.q_upper[1] == 0.5
    assert np.isinf(chain.q_lower[0])


def test_bad_site_and_bad_q() -> None:
    model, chain = MODELS["puma560"]
    with pytest.raises(UnknownNameError, match="ee"):
        Chain.from_model(model, "nope")
    with pytest.raises(ValueError, match=r"shape \(6,\)"):
        fk(chain, np.zeros(5))
    ball = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint type="ball"/><geom size=".1"/>'
        '<site name="s"/></body></worldbody></mujoco>'
    )
    with pytest.raises(ConfigError, match="not a hinge or slide"):
        Chain.from_model(ball, "s")
