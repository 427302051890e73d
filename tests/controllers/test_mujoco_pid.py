"""The servo against MuJoCo's own PIDs: the ``mujoco.pid`` plugin (reproduced to ≤ 1e-12 rad over
5000 steps, saturation included) and MuJoCo 4's built-in ``<pid>`` (a different discrete law)."""

from __future__ import annotations

import re

import mujoco
import numpy as np

from ikservo.controllers.gains import PIDGains, joint_actuators, torque_limits
from ikservo.controllers.pid import AntiWindup, PIDServo, ServoConfig
from ikservo.ik.chain import Chain
from ikservo.models.loader import keyframe_qpos, model_path

KP = np.array([2000.0, 4000.0, 1500.0, 200.0, 150.0, 100.0])
KI = np.array([800.0, 1600.0, 600.0, 80.0, 60.0, 40.0])
KD = np.array([150.0, 250.0, 100.0, 10.0, 8.0, 5.0])
IMAX = np.array([30.0, 60.0, 30.0, 8.0, 6.0, 6.0])  # [N·m]
STEPS = 5000


def _puma_with(actuator: str) -> mujoco.MjModel:
    """The PUMA with each motor replaced by ``actuator`` formatted per joint."""
    xml = model_path("puma560").read_text()
    limits = {
        m[0]: m[1] for m in re.findall(r'<motor name="(j\d)" joint="j\d" ctrlrange="-([\d.]+)', xml)
    }
    lines = "\n".join(
        actuator.format(j=j, i=i, lim=limits[j], kp=KP[i], ki=KI[i], kd=KD[i], imax=IMAX[i])
        for i, j in enumerate(sorted(limits))
    )
    xml = re.sub(r"<actuator>.*</actuator>", f"<actuator>\n{lines}\n</actuator>", xml, flags=re.S)
    xml = xml.replace(
        "<worldbody>", '<extension><plugin plugin="mujoco.pid"/></extension>\n<worldbody>', 1
    )
    return mujoco.MjModel.from_xml_string(xml)


def _run_servo(model: mujoco.MjModel, target: np.ndarray, config: ServoConfig) -> np.ndarray:
    chain = Chain.from_model(model)
    data = mujoco.MjData(model)
    data.qpos[:] = keyframe_qpos(model)
    servo = PIDServo(PIDGains(KP, KI, KD), config)
    out = np.empty((STEPS, 6))
    saturated = 0
    for k in range(STEPS):
        q, qd = data.qpos[chain.qpos_adr], data.qvel[chain.dof_adr]
        data.ctrl[:] = servo.update(target, q, qd)[0]
        saturated += int(servo.out.saturated.any())
        mujoco.mj_step(model, data)
        out[k] = data.qpos
    assert saturated > 100  # the comparison covers saturation
    return out


def _run_actuator(model: mujoco.MjModel, target: np.ndarray) -> np.ndarray:
    data = mujoco.MjData(model)
    data.qpos[:] = keyframe_qpos(model)
    out = np.empty((STEPS, 6))
    ctrl = data.ctrl.reshape(6, -1)  # the built-in <pid> takes (position, velocity) per actuator
    for k in range(STEPS):
        ctrl[:, 0] = target
        mujoco.mj_step(model, data)
        out[k] = data.qpos
    return out


def _target(model: mujoco.MjModel) -> np.ndarray:
    target: np.ndarray = keyframe_qpos(model) + np.array([0.8, -0.6, 0.9, 1.0, -0.8, 1.2])
    return target  # far enough to saturate every joint for a while


def test_servo_reproduces_the_pid_plugin() -> None:
    plugin = _puma_with(
        '<plugin plugin="mujoco.pid" joint="{j}" actdim="1" forcelimited="true" '
        'forcerange="-{lim} {lim}"><config key="kp" value="{kp}"/><config key="ki" value="{ki}"/>'
        '<config key="kd" value="{kd}"/><config key="imax" value="{imax}"/></plugin>'
    )
    motors = mujoco.MjModel.from_xml_path(str(model_path("puma560")))
    chain = Chain.from_model(motors)
    limits = torque_limits(motors, joint_actuators(motors, chain.joint_ids))
    config = ServoConfig(
        dt=motors.opt.timestep,
        torque_limit=limits,
        anti_windup=AntiWindup.CLAMP,
        integral_limit=IMAX,
    )
    ours = _run_servo(motors, _target(motors), config)
    theirs = _run_actuator(plugin, _target(motors))
    assert np.abs(ours - theirs).max() <= 1e-12


def _builtin_law(model: mujoco.MjModel, target: np.ndarray) -> np.ndarray:
    """MuJoCo 4's <pid> as documented here: force from the previous step's integral, which stops
    at ±imax in integral units [rad·s]."""
    chain = Chain.from_model(model)
    data = mujoco.MjData(model)
    data.qpos[:] = keyframe_qpos(model)
    lim = torque_limits(model, joint_actuators(model, chain.joint_ids))
    integral = np.zeros(6)
    out = np.empty((STEPS, 6))
    for k in range(STEPS):
        e = target - data.qpos
        data.ctrl[:] = np.clip(KP * e - KD * data.qvel + KI * integral, -lim, lim)
        integral = np.clip(integral + e * model.opt.timestep, -IMAX, IMAX)
        mujoco.mj_step(model, data)
        out[k] = data.qpos
    return out


def test_builtin_pid_uses_the_previous_integral_in_integral_units() -> None:
    builtin = _puma_with(
        '<pid joint="{j}" kp="{kp}" ki="{ki}" kv="{kd}" imax="{imax}" forcerange="-{lim} {lim}"/>'
    )
    motors = mujoco.MjModel.from_xml_path(str(model_path("puma560")))
    target = _target(motors)
    chain = Chain.from_model(motors)
    limits = torque_limits(motors, joint_actuators(motors, chain.joint_ids))
    config = ServoConfig(dt=motors.opt.timestep, torque_limit=limits, integral_limit=IMAX)
    # with the explicit Euler integrator the documented law reproduces it ...
    for m in (builtin, motors):
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    euler = _run_actuator(builtin, target)
    assert np.abs(_builtin_law(motors, target) - euler).max() <= 1e-12
    # ... which is not the plugin's law: the integral's lag and units change the trajectory
    assert np.abs(_run_servo(motors, target, config) - euler).max() > 1e-4
    # with the model's implicitfast, its -kv q̇ term (a velocity bias) is integrated implicitly
    for m in (builtin, motors):
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    implicit = _run_actuator(builtin, target)
    assert np.abs(_builtin_law(motors, target) - implicit).max() > 1e-4
