"""Shared fixtures. Hypothesis is derandomized so every run draws the same examples."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import pytest
from hypothesis import settings

from ikservo.ik.chain import Chain
from ikservo.models.loader import load

settings.register_profile("ikservo", derandomize=True, deadline=None, max_examples=60)
settings.load_profile("ikservo")


@pytest.fixture(scope="session")
def puma() -> mujoco.MjModel:
    return load("puma560").model


@pytest.fixture(scope="session")
def puma_chain(puma: mujoco.MjModel) -> Chain:
    return Chain.from_model(puma)


@pytest.fixture(scope="session")
def planar() -> mujoco.MjModel:
    return load("planar_2r").model


@pytest.fixture(scope="session")
def planar_chain(planar: mujoco.MjModel) -> Chain:
    return Chain.from_model(planar)
