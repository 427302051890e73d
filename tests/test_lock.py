"""The venv holds exactly what ``requirements.lock`` pins (``make test`` installs it so)."""

from __future__ import annotations

import os
import re
from importlib.metadata import PackageNotFoundError, version

import pytest
from packaging.markers import Marker
from packaging.utils import canonicalize_name

from tests import REPO

LOCK = REPO / "requirements.lock"
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^ ;\\]+)\s*(?:;\s*([^\\]+?))?\s*\\?$")


def _pins() -> dict[str, str]:
    """Locked name -> version, for the packages whose markers hold here."""
    pins: dict[str, str] = {}
    for line in LOCK.read_text().splitlines():
        if m := PIN.match(line):
            name, pinned, marker = m.groups()
            if marker is None or Marker(marker).evaluate():
                pins[canonicalize_name(name)] = pinned
    return pins


@pytest.mark.skipif(
    os.environ.get("IKSERVO_UNLOCKED") == "1", reason="make test-latest: the ranges, not the lock"
)
def test_the_venv_holds_the_locked_versions() -> None:
    pins = _pins()
    assert {"mujoco", "numpy", "numba", "mypy", "optuna", "gymnasium", "rerun-sdk", "ruff"} <= set(
        pins
    )
    wrong = {}
    for name, pinned in pins.items():
        try:
            got = version(name)
        except PackageNotFoundError:
            got = "absent"
        if got != pinned:
            wrong[name] = f"locked {pinned}, installed {got}"
    assert not wrong, f"the venv is not the lock (make test makes it anew): {wrong}"
