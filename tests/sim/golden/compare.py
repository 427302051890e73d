"""How a run's metrics are compared with a golden file: bit for bit, or within a tolerance.

A golden file records the toolchain that decides its bits (:func:`toolchain`). Where the running
toolchain is the recorded one, the metrics must be identical to the last bit (digests included).
Where any part differs (another mujoco, numpy, numba, llvmlite or Python, or a CPU with other vector
extensions), rounding may differ legitimately: the numbers must then agree within ``RTOL`` relative
(``ATOL`` absolute near zero), the digests are left out, and the test says that it fell back and why
(a :class:`GoldenFallback` warning, listed in pytest's warnings summary).
"""

from __future__ import annotations

import json
import platform
import warnings
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

# The distributions whose versions decide the bits of a run (the CPU and Python are added).
DECIDING = ("mujoco", "numpy", "numba", "llvmlite")
# Another toolchain moves the metrics by rounding alone: mujoco 4.0 -> 4.2 with newer numpy and
# numba on an AVX2 CPU, against files recorded on an AVX-512 one, moved them by 1.3e-8 relative at
# most (a joint's peak error, 4.254690764e-6 -> 4.254690709e-6 rad) and 5e-17 absolute (IK residuals
# of 1e-16 m). A regression moves them by far more. Metrics are errors in SI units (m, rad, N·m, s).
RTOL = 1e-6
ATOL = 1e-12


class GoldenFallback(UserWarning):
    """A golden file compared within tolerance, not bit for bit: the toolchain differs."""


def cpu() -> str:
    """The CPU's vector extensions: numerical libraries pick their kernels by them."""
    try:
        flags = next(
            line for line in Path("/proc/cpuinfo").read_text().splitlines() if "flags" in line
        )
    except (OSError, StopIteration):
        return "unknown"
    wanted = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512vl", "avx512_vnni", "amx")
    return " ".join(f for f in flags.split(":", 1)[1].split() if f in wanted)


def _version(dist: str) -> str:
    try:
        return version(dist)
    except PackageNotFoundError:
        return "absent"


def toolchain() -> dict[str, str]:
    """What decides a run's bits here: Python, the numerical stack's versions, the CPU flags."""
    return {"python": platform.python_version(), **{d: _version(d) for d in DECIDING}, "cpu": cpu()}


@dataclass(frozen=True)
class Verdict:
    """The outcome of one comparison.

    Attributes:
        equal: the metrics match (bit for bit, or within tolerance where ``exact`` is False).
        exact: compared bit for bit (the toolchain is the recorded one).
        why: where not exact, the differing toolchain parts ("mujoco 4.0.1 -> 4.2.0").
        first_difference: where not equal, the first path that differs and both values.
    """

    equal: bool
    exact: bool
    why: str = ""
    first_difference: str = ""


def _difference(a: Any, b: Any, path: str, close: bool) -> str:
    """The first place where ``a`` (recorded) and ``b`` (got) differ, or ""."""
    if isinstance(a, dict):
        if not isinstance(b, dict) or a.keys() != b.keys():
            return f"{path}: keys {sorted(a)} != {sorted(b) if isinstance(b, dict) else b!r}"
        return next((d for k in a if (d := _difference(a[k], b[k], f"{path}.{k}", close))), "")
    if isinstance(a, list):
        if not isinstance(b, list) or len(a) != len(b):
            return f"{path}: {a!r} != {b!r}"
        pairs = enumerate(zip(a, b, strict=True))
        return next(
            (d for i, (x, y) in pairs if (d := _difference(x, y, f"{path}[{i}]", close))), ""
        )
    if close and isinstance(a, float) and isinstance(b, float):
        same = bool(np.isclose(b, a, rtol=RTOL, atol=ATOL, equal_nan=True))
    else:  # JSON values: floats by repr, so == on the decoded floats is bit for bit (NaN aside)
        same = json.dumps(a) == json.dumps(b)
    return "" if same else f"{path}: recorded {a!r}, got {b!r}"


def compare(golden: dict[str, Any], got: list[dict[str, Any]]) -> Verdict:
    """Compare a run's metrics with a golden record ``{"toolchain": {...}, "runs": [...]}``.

    Args:
        golden: the decoded golden file.
        got: the run's per-simulation metrics, digests included (as ``record.metrics_of`` gives).

    Returns:
        The verdict; where the toolchain differs it also warns :class:`GoldenFallback`.
    """
    recorded, here = golden.get("toolchain", {}), toolchain()
    changed = [
        f"{k} {recorded.get(k, 'unrecorded')} -> {here[k]}"
        for k in here
        if recorded.get(k) != here[k]
    ]
    exact = not changed
    runs = golden["runs"]
    if not exact:
        strip = [{k: v for k, v in m.items() if k != "digests"} for m in runs]
        runs, got = strip, [{k: v for k, v in m.items() if k != "digests"} for m in got]
    diff = _difference(runs, got, "runs", close=not exact)
    why = "; ".join(changed)
    if not exact:
        warnings.warn(
            GoldenFallback(
                f"compared within rtol {RTOL:g} (digests skipped), not bit for bit: "
                f"the toolchain differs from the recorded one ({why})"
            ),
            stacklevel=2,
        )
    return Verdict(equal=not diff, exact=exact, why=why, first_difference=diff)
