"""Defaults two declarations share are read from one of them (issue #27: one place per fact)."""

from __future__ import annotations

import inspect

import pytest

from ikservo.controllers.pid import AntiWindup, ServoConfig, servo_default
from ikservo.ik.tracking.trajectory import MODES, TrackOptions
from ikservo.sim.cli.main import build_parser
from ikservo.sim.env.config import IK_MODES, ReachConfig
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import DesignSpec, Scenario, ServoSpec, load_scenario
from ikservo.sim.scenario.schema import default_of
from ikservo.sim.tuning.api import tune
from ikservo.sim.tuning.settings import Settings


def test_the_tune_command_and_function_default_as_the_settings() -> None:
    args = build_parser().parse_args(["tune", "circle", "--trials", "1"])
    signature = inspect.signature(tune).parameters
    for name in ("sampler", "batch", "workers", "record", "heartbeat"):
        declared = getattr(Settings, name)
        assert getattr(args, name) == declared == signature[name].default, name


def test_default_of_reads_a_declaration_and_refuses_what_is_not_one() -> None:
    assert default_of(DesignSpec, "bandwidth") == DesignSpec().bandwidth
    with pytest.raises(KeyError, match="no such key"):
        default_of(DesignSpec, "bandwith")
    with pytest.raises(KeyError, match="no such key"):
        default_of(Scenario, "model")  # required: no default


def test_the_env_defaults_to_a_scenario_s_ik_servo_design_and_divergence_speed() -> None:
    c, design = ReachConfig(), DesignSpec()
    assert (c.servo_bandwidth_hz, c.servo_damping) == (design.bandwidth, design.damping)
    assert c.max_joint_speed == default_of(Scenario, "max_joint_speed")
    assert c.ik_mode == default_of(Scenario, "ik_mode")
    assert IK_MODES == MODES
    assert default_of(Scenario, "ik_gain") == TrackOptions().gain


def test_the_servo_keys_default_as_the_servo_does() -> None:
    config, spec = ServoConfig(dt=0.001, torque_limit=[1.0]), ServoSpec()
    assert (spec.anti_windup, spec.derivative, spec.filter_tau) == (
        config.anti_windup,
        config.derivative,
        config.filter_tau,
    )
    assert servo_default("anti_windup") is AntiWindup.BACK_CALCULATION  # as the README says
    scenario = load_scenario("figure_eight")  # its [servo] names no anti-windup mode
    assert make_plan(scenario).servo.anti_windup is AntiWindup.BACK_CALCULATION
