"""The Stanford arm model against the tables in models/SOURCES.md (robotics-toolbox's Stanford)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from ikservo.controllers.placement import joint_plants, place_all
from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk, jacobian_body
from ikservo.models.loader import keyframe_qpos, load
from ikservo.sim.cli.main import main

MODEL = load("stanford").model
CHAIN = Chain.from_model(MODEL)
INCH = 0.0254
# robotics-toolbox Stanford, standard DH: (theta offset, d, a, alpha); joint 3 is prismatic.
DH = [(0, 0.412, 0, -np.pi / 2), (0, 0.154, 0, np.pi / 2), (-np.pi / 2, 0, 0, 0),
      (0, 0, 0, -np.pi / 2), (0, 0, 0, np.pi / 2), (0, 0, 0, 0)]  # fmt: skip
TOOL = 0.263  # [m] along z6
MASSES = [9.29, 5.01, 4.25, 1.08, 0.63, 0.51]
# centres of mass in DH link frames {i} [m]: RTB's values, links 2, 3, 5 and 6 divided by 10
COM = [(0, 0.0175, -0.1105), (0, -0.1054, 0), (0, 0, -0.6447), (0, 0.092, -0.054),
       (0, 0, 0.0566), (0, 0, 0.1554)]  # fmt: skip
INERTIA = [(0.276, 0.255, 0.071), (0.108, 0.018, 0.100), (2.51, 2.51, 0.006),
           (0.002, 0.001, 0.001), (0.003, 0.003, 0.0004), (0.013, 0.013, 0.0003)]  # fmt: skip
JM = [0.953, 2.193, 0.782, 0.106, 0.097, 0.020]  # reflected actuator inertia (G = 1)
TOP_SPEED = np.array([3.0, 1.5, 1.0, 6.0, 6.0, 6.0])  # [S74] unloaded [rad/s, m/s]
TEST_LOAD, ACCELERATION_TIME = 2.2, 0.25  # [kg] [S74]'s loaded-speed test mass; [s]


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d],
         [0, 0, 0, 1]]
    )  # fmt: skip


def _dh_fk(q: np.ndarray, links: int = 6) -> np.ndarray:
    T = np.eye(4)
    for i, (offset, d, a, alpha) in enumerate(DH[:links]):
        theta, dist = (offset, q[i]) if i == 2 else (q[i] + offset, d)
        T = T @ _dh(theta, dist, a, alpha)
    return T


def test_six_joints_rrp_and_spherical_wrist() -> None:
    assert CHAIN.joint_names == ("j1", "j2", "j3", "j4", "j5", "j6")
    assert CHAIN.revolute.tolist() == [True, True, False, True, True, True]
    np.testing.assert_allclose(CHAIN.S_space[:3, 2], 0, atol=1e-15)  # the slide has no rotation


@pytest.mark.parametrize("seed", range(5))
def test_fk_matches_the_dh_table(seed: int) -> None:
    q = np.random.default_rng(seed).uniform(CHAIN.q_lower, CHAIN.q_upper)
    tool = np.eye(4)
    tool[2, 3] = TOOL
    np.testing.assert_allclose(fk(CHAIN, q), _dh_fk(q) @ tool, atol=1e-12)


def test_masses_and_inertias_sit_in_the_dh_link_frames() -> None:
    data = mujoco.MjData(MODEL)
    q = keyframe_qpos(MODEL)
    data.qpos[:] = q
    mujoco.mj_kinematics(MODEL, data)
    for i in range(6):
        body = mujoco.mj_name2id(MODEL, mujoco.mjtObj.mjOBJ_BODY, f"link{i + 1}")
        T = _dh_fk(q, i + 1)
        assert MODEL.body_mass[body] == pytest.approx(MASSES[i])
        np.testing.assert_allclose(data.xipos[body], T[:3, :3] @ COM[i] + T[:3, 3], atol=1e-12)
        R = data.ximat[body].reshape(3, 3)  # principal axes in the world
        tensor = R @ np.diag(MODEL.body_inertia[body]) @ R.T
        np.testing.assert_allclose(
            tensor, T[:3, :3] @ np.diag(INERTIA[i]) @ T[:3, :3].T, atol=1e-12
        )


def test_armature_is_the_reflected_actuator_inertia_and_no_damping_is_modelled() -> None:
    np.testing.assert_allclose(MODEL.dof_armature, JM)
    np.testing.assert_allclose(MODEL.dof_damping, 0.0)


def test_joint_ranges_from_the_toolbox() -> None:
    deg = np.pi / 180
    np.testing.assert_allclose(CHAIN.q_lower, [-170 * deg, -170 * deg, 12 * INCH, -170 * deg,
                                               -90 * deg, -170 * deg])  # fmt: skip
    np.testing.assert_allclose(CHAIN.q_upper, [170 * deg, 170 * deg, 50 * INCH, 170 * deg,
                                               90 * deg, 170 * deg])  # fmt: skip


def _torque_rule() -> np.ndarray:
    """SOURCES.md's rule: hold the 2.2 kg test load, and reach top speed in 0.25 s, anywhere."""
    model = load("stanford", payload_kg=TEST_LOAD).model
    data = mujoco.MjData(model)
    gravity, inertia, M = np.zeros(6), np.zeros(6), np.zeros((6, 6))
    for q in np.random.default_rng(0).uniform(CHAIN.q_lower, CHAIN.q_upper, (4000, 6)):
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        gravity = np.maximum(gravity, np.abs(data.qfrc_bias))
        inertia = np.maximum(inertia, np.diag(M))
    rule: np.ndarray = gravity + inertia * TOP_SPEED / ACCELERATION_TIME
    return rule


def test_torque_and_force_limits_follow_the_stated_rule() -> None:
    rule = _torque_rule()
    exponent = np.floor(np.log10(rule)) - 1  # rounded up to two significant figures
    np.testing.assert_allclose(
        MODEL.actuator_ctrlrange[:, 1], np.ceil(rule / 10**exponent) * 10**exponent
    )
    np.testing.assert_allclose(MODEL.actuator_ctrlrange[:, 0], -MODEL.actuator_ctrlrange[:, 1])
    np.testing.assert_allclose(MODEL.actuator_gear[:, 0], 1.0)


def test_home_inside_the_ranges_and_away_from_singularities() -> None:
    q = keyframe_qpos(MODEL)
    assert CHAIN.within_limits(q)
    assert np.linalg.svd(jacobian_body(CHAIN, q), compute_uv=False).min() > 0.05


def test_servo_gain_design_places_the_slide_joint_too() -> None:
    # kp, ki, kd of the slide j3 are in N/m, N/(m s) and N s/m; its "inertia" is a mass [kg].
    plants = joint_plants(MODEL, CHAIN, keyframe_qpos(MODEL), float(MODEL.opt.timestep))
    assert plants[2].inertia == pytest.approx(MODEL.dof_armature[2] + MASSES[2] + sum(MASSES[3:]))
    gains = place_all(plants, 5.0, 0.8)
    w = 2 * np.pi * 5.0
    np.testing.assert_allclose(gains.kp, [p.inertia * w * w * 2.6 for p in plants])
    assert np.all(gains.kd > 0) and np.all(gains.ki > 0)


def test_gains_design_cli_exits_zero(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "gains.toml"
    argv = [
        "gains",
        "design",
        "stanford",
        "--bandwidth",
        "5",
        "--damping",
        "0.8",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert "j3" in capsys.readouterr().out
    assert "[servo.gains]" in out.read_text()
