"""Defaults two declarations share are read from one of them (issue #27: one place per fact)."""

from __future__ import annotations

import inspect

from ikservo.sim.cli.main import build_parser
from ikservo.sim.tuning.api import tune
from ikservo.sim.tuning.settings import Settings


def test_the_tune_command_and_function_default_as_the_settings() -> None:
    args = build_parser().parse_args(["tune", "circle", "--trials", "1"])
    signature = inspect.signature(tune).parameters
    for name in ("sampler", "batch", "workers", "record", "heartbeat"):
        declared = getattr(Settings, name)
        assert getattr(args, name) == declared == signature[name].default, name
