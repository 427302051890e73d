"""Every shipped scenario's metrics, alone and in a batch, equal the recorded golden files.

Bit for bit where the toolchain (Python, mujoco, numpy, numba, llvmlite, CPU flags) is the one
recorded in the file, which the lock file makes the case on a fresh clone; within a stated
tolerance, with a warning that says why, where it is not (``tests/sim/golden/compare.py``).
A refactor must not change a single bit; an intended change re-records them
(``python -m tests.sim.golden.record``) in a commit that says why.
"""

from __future__ import annotations

import copy
import json
import math
import os
from typing import Any

import pytest

from tests.sim.golden.compare import RTOL, GoldenFallback, compare, toolchain
from tests.sim.golden.record import cases, metrics_of, path_of


@pytest.mark.parametrize(("name", "nsim"), cases())
def test_metrics_equal_the_golden_file(name: str, nsim: int) -> None:
    golden = json.loads(path_of(name, nsim).read_text())
    verdict = compare(golden, metrics_of(name, nsim))
    assert verdict.equal, f"{'bit for bit' if verdict.exact else verdict.why}: " + (
        verdict.first_difference
    )


@pytest.mark.skipif(
    os.environ.get("IKSERVO_UNLOCKED") == "1", reason="make test-latest: the ranges, not the lock"
)
def test_the_lock_gives_the_recorded_toolchain() -> None:
    """With the locked versions, every golden file is compared bit for bit (no fallback)."""
    recorded = {json.dumps(json.loads(path_of(*c).read_text()).get("toolchain")) for c in cases()}
    assert len(recorded) == 1, "the golden files were recorded with different toolchains"
    golden, here = json.loads(recorded.pop()), toolchain()
    assert golden is not None, "the golden files do not record their toolchain"
    if golden["cpu"] != here["cpu"]:
        pytest.skip(f"another CPU ({here['cpu']}): the golden files compare within tolerance")
    assert golden == here, (
        "the venv does not hold the locked versions the goldens were recorded with"
    )


# --- the comparison itself, on a recorded file edited by hand -----------------------------------


def _recorded() -> dict[str, Any]:
    golden: dict[str, Any] = json.loads(path_of("circle", 1).read_text())
    golden["toolchain"] = toolchain()
    return golden


def _scaled(golden: dict[str, Any], factor: float) -> list[dict[str, Any]]:
    """The golden runs with ee_position_rms_m scaled (what a run would give)."""
    runs: list[dict[str, Any]] = copy.deepcopy(golden["runs"])
    runs[0]["ee_position_rms_m"] *= factor
    return runs


def test_same_toolchain_compares_bit_for_bit() -> None:
    golden = _recorded()
    v = compare(golden, golden["runs"])
    assert v.equal and v.exact
    one_ulp = _scaled(golden, 1.0)
    one_ulp[0]["ee_position_rms_m"] = math.nextafter(one_ulp[0]["ee_position_rms_m"], 1.0)
    v = compare(golden, one_ulp)
    assert not v.equal and v.exact
    assert "runs[0].ee_position_rms_m" in v.first_difference
    digest = copy.deepcopy(golden["runs"])
    digest[0]["digests"]["tau"] = "0" * 16
    assert not compare(golden, digest).equal


@pytest.mark.parametrize(
    ("part", "value"),
    [("mujoco", "4.0.1"), ("numpy", "2.3.0"), ("cpu", "sse4_2"), ("python", "3.9")],
)
def test_another_toolchain_falls_back_to_the_tolerance_and_says_why(part: str, value: str) -> None:
    golden = _recorded()
    golden["toolchain"][part] = value
    with pytest.warns(GoldenFallback, match=rf"not bit for bit.*{part} {value} -> "):
        v = compare(golden, _scaled(golden, 1 + RTOL / 10))
    assert v.equal and not v.exact
    assert v.why.startswith(f"{part} {value} -> ")
    digest = copy.deepcopy(golden["runs"])
    digest[0]["digests"]["tau"] = "0" * 16  # rounding moves the digests: they are not compared
    with pytest.warns(GoldenFallback):
        assert compare(golden, digest).equal
    with pytest.warns(GoldenFallback):
        v = compare(golden, _scaled(golden, 1 + RTOL * 10))
    assert not v.equal
    assert "runs[0].ee_position_rms_m" in v.first_difference


def test_an_unrecorded_toolchain_falls_back_too() -> None:
    golden = _recorded()
    del golden["toolchain"]
    with pytest.warns(GoldenFallback, match="mujoco unrecorded -> "):
        assert compare(golden, golden["runs"]).equal


def test_a_changed_structure_is_never_within_tolerance() -> None:
    golden = _recorded()
    golden["toolchain"]["numba"] = "0.1"
    runs = copy.deepcopy(golden["runs"])
    runs[0]["extra"] = 1
    with pytest.warns(GoldenFallback):
        assert not compare(golden, runs).equal
    runs = copy.deepcopy(golden["runs"])
    runs[0]["diverged"] = True
    with pytest.warns(GoldenFallback):
        assert not compare(golden, runs).equal
