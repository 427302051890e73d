"""The PUMA 560 model against the literature tables in models/SOURCES.md."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk
from ikservo.models.loader import keyframe_qpos

# [C94] drive-train table: motor inertia Jm [kg m^2], gear ratio G, motor viscous friction B.
JM = np.array([200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6])
G = np.array([-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686])
B = np.array([1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6])
MASSES_2_TO_6 = [17.4, 4.8, 0.82, 0.34, 0.09]
TORQUE_LIMITS = [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
RANGES_DEG = [(-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266)]
A2, A3, D3, D4, D6, SHOULDER = 0.4318, 0.0203, 0.15005, 0.4318, 0.05625, 0.672


def test_six_hinges_in_order(puma: mujoco.MjModel, puma_chain: Chain) -> None:
    assert puma.nq == puma.nv == 6
    assert puma_chain.joint_names == ("j1", "j2", "j3", "j4", "j5", "j6")
    assert puma_chain.revolute.all()


def test_armature_and_damping_are_reflected_motor_values(puma: mujoco.MjModel) -> None:
    np.testing.assert_allclose(puma.dof_armature, JM * G**2, rtol=1e-5)
    np.testing.assert_allclose(puma.dof_damping, B * G**2, rtol=1e-5)


def test_masses_and_valid_inertias(puma: mujoco.MjModel) -> None:
    ids = [mujoco.mj_name2id(puma, mujoco.mjtObj.mjOBJ_BODY, f"link{i}") for i in range(2, 7)]
    np.testing.assert_allclose(puma.body_mass[ids], MASSES_2_TO_6)
    for inertia in puma.body_inertia[1:]:
        a, b, c = inertia
        assert a + b >= c - 1e-12
        assert a + c >= b - 1e-12
        assert b + c >= a - 1e-12


def test_torque_limits_are_motor_ctrlranges(puma: mujoco.MjModel) -> None:
    np.testing.assert_allclose(puma.actuator_ctrlrange[:, 1], TORQUE_LIMITS)
    np.testing.assert_allclose(puma.actuator_ctrlrange[:, 0], -np.array(TORQUE_LIMITS))
    np.testing.assert_allclose(puma.actuator_gear[:, 0], 1.0)
    assert puma.actuator_ctrllimited.all()


def test_joint_ranges(puma_chain: Chain) -> None:
    np.testing.assert_allclose(np.rad2deg(puma_chain.q_lower), [r[0] for r in RANGES_DEG])
    np.testing.assert_allclose(np.rad2deg(puma_chain.q_upper), [r[1] for r in RANGES_DEG])


def test_zero_pose_is_corke_qz_plus_flange(puma_chain: Chain) -> None:
    T = fk(puma_chain, np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [A2 + A3, -D3, SHOULDER + D4 + D6], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)


def test_link_lengths_from_the_screw_axes(puma_chain: Chain) -> None:
    # Points on the axes at q = 0 recover the DH offsets the closed-form IK will read.
    S = puma_chain.S_space
    q_axis_2 = np.cross(S[:3, 1], S[3:, 1])  # point on axis 2 nearest the origin
    q_axis_3 = np.cross(S[:3, 2], S[3:, 2])
    assert q_axis_2[2] == pytest.approx(SHOULDER)
    assert q_axis_3[0] == pytest.approx(A2)
    assert np.cross(S[:3, 3], S[3:, 3])[0] == pytest.approx(A2 + A3)


def test_home_keyframe_inside_limits_and_away_from_singularities(
    puma: mujoco.MjModel, puma_chain: Chain
) -> None:
    q = keyframe_qpos(puma, "home")
    assert puma_chain.within_limits(q)
    from ikservo.ik.kinematics import jacobian_body

    singular_values = np.linalg.svd(jacobian_body(puma_chain, q), compute_uv=False)
    assert singular_values.min() > 0.05


def test_timestep_and_integrator(puma: mujoco.MjModel) -> None:
    assert puma.opt.timestep == pytest.approx(1e-3)
    assert puma.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
