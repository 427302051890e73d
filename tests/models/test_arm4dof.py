"""The OpenMANIPULATOR-X model against ROBOTIS's URDF and datasheets (models/SOURCES.md)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ikservo.controllers.placement import joint_plants, place_all
from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk, jacobian_body
from ikservo.models.loader import keyframe_qpos, load

MODEL = load("arm4dof").model
CHAIN = Chain.from_model(MODEL)
# ROBOTIS URDF joint origins (parent link frame) [m] and axes; the end effector 0.126 m past j4.
ORIGINS = [(0.012, 0, 0.017), (0, 0, 0.0595), (0.024, 0, 0.128), (0.124, 0, 0)]
AXES = ["z", "y", "y", "y"]
END_EFFECTOR = (0.126, 0, 0)
# URDF link2..link5 inertials: mass [kg], COM [m], (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2]
LINKS = {
    "link2": (9.8406837e-02, (-3.0184870e-04, 5.4043684e-04, 0.018 + 2.9433464e-02),
              (3.4543422e-05, 3.2689329e-05, 1.8850320e-05, -1.6031095e-08, -3.8375155e-07,
               2.8511935e-08)),
    "link3": (1.3850917e-01, (1.0308393e-02, 3.7743363e-04, 1.0170197e-01),
              (3.3055381e-04, 3.4290447e-04, 6.0346498e-05, -9.7940978e-08, -3.8505711e-05,
               -1.5717516e-06)),
    "link4": (1.3274562e-01, (9.0909590e-02, 3.8929816e-04, 2.2413279e-04),
              (3.0654178e-05, 2.4230292e-04, 2.5155057e-04, -1.2764155e-06, -2.6874417e-07,
               1.1559550e-08)),
    "link5": (1.4327573e-01, (4.4206755e-02, 3.6839985e-07, 8.9142216e-03),
              (8.0870749e-05, 7.5980465e-05, 9.3127351e-05, 0.0, -1.0157896e-06, 0.0)),
}  # fmt: skip
STALL_TORQUE = 4.1  # [N m] XM430-W350 at 12 V
RATED_PAYLOAD = 0.5  # [kg] OpenMANIPULATOR-X specification


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    if axis == "z":
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _urdf_fk(q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for origin, axis, angle in zip(ORIGINS, AXES, q, strict=True):
        step = np.eye(4)
        step[:3, :3], step[:3, 3] = _rot(axis, angle), origin
        T = T @ step
    tool = np.eye(4)
    tool[:3, :3], tool[:3, 3] = _rot("y", np.pi / 2), END_EFFECTOR  # the site's z: the approach
    return T @ tool


def test_four_hinges_yaw_then_three_pitch() -> None:
    assert CHAIN.joint_names == ("j1", "j2", "j3", "j4")
    assert CHAIN.revolute.all()
    np.testing.assert_allclose(CHAIN.S_space[:3].T, [[0, 0, 1], [0, 1, 0], [0, 1, 0], [0, 1, 0]])


@pytest.mark.parametrize("seed", range(5))
def test_fk_matches_the_urdf_joint_origins(seed: int) -> None:
    q = np.random.default_rng(seed).uniform(CHAIN.q_lower, CHAIN.q_upper)
    np.testing.assert_allclose(fk(CHAIN, q), _urdf_fk(q), atol=1e-12)


def test_link_2_has_the_built_in_angular_offset() -> None:
    elbow = np.cross(CHAIN.S_space[:3, 2], CHAIN.S_space[3:, 2])  # a point on axis 3
    shoulder = np.cross(CHAIN.S_space[:3, 1], CHAIN.S_space[3:, 1])
    d = elbow - shoulder
    assert np.degrees(np.arctan2(d[0], d[2])) == pytest.approx(10.6197, abs=1e-4)


def test_masses_and_full_inertia_tensors_of_the_urdf() -> None:
    for name, (mass, com, (ixx, iyy, izz, ixy, ixz, iyz)) in LINKS.items():
        body = mujoco.mj_name2id(MODEL, mujoco.mjtObj.mjOBJ_BODY, name)
        assert MODEL.body_mass[body] == pytest.approx(mass)
        np.testing.assert_allclose(MODEL.body_ipos[body], com, atol=1e-15)
        flat = np.zeros(9)
        mujoco.mju_quat2Mat(flat, MODEL.body_iquat[body])
        R = flat.reshape(3, 3)
        tensor = R @ np.diag(MODEL.body_inertia[body]) @ R.T
        expected = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
        np.testing.assert_allclose(tensor, expected, atol=1e-14)


def test_servo_limits_armature_and_damping() -> None:
    np.testing.assert_allclose(MODEL.actuator_ctrlrange, [[-STALL_TORQUE, STALL_TORQUE]] * 4)
    np.testing.assert_allclose(MODEL.dof_armature, 0.1)
    np.testing.assert_allclose(MODEL.dof_damping, 0.1)
    np.testing.assert_allclose(CHAIN.q_lower, [-np.pi, -1.5, -1.5, -1.7])
    np.testing.assert_allclose(CHAIN.q_upper, [np.pi, 1.5, 1.4, 1.97])


def test_the_rated_payload_is_held_anywhere_in_the_ranges() -> None:
    model = load("arm4dof", payload_kg=RATED_PAYLOAD).model
    data = mujoco.MjData(model)
    worst = 0.0
    for q in np.random.default_rng(0).uniform(CHAIN.q_lower, CHAIN.q_upper, (2000, 4)):
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        worst = max(worst, float(np.abs(data.qfrc_bias).max()))
    assert 0.5 * STALL_TORQUE < worst < STALL_TORQUE


def test_home_is_robotis_home_inside_the_ranges() -> None:
    q = keyframe_qpos(MODEL)
    np.testing.assert_allclose(q, [0, -1, 1, 0])
    assert CHAIN.within_limits(q)
    assert np.linalg.svd(jacobian_body(CHAIN, q), compute_uv=False)[3] > 0.05


def test_servo_gain_design() -> None:
    plants = joint_plants(MODEL, CHAIN, keyframe_qpos(MODEL), float(MODEL.opt.timestep))
    assert all(p.inertia > 0.1 for p in plants)  # the armature dominates these light links
    gains = place_all(plants, 5.0, 0.8)
    assert np.all(gains.kp > 0) and np.all(gains.kd > 0) and np.all(gains.ki > 0)
