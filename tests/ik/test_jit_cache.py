"""numba's cached kernels are dropped when any source of compiled code changes (not only theirs).

Which modules are such sources is derived from what they import, not listed by hand: the modules
that compile kernels and every package module they import.
"""

from __future__ import annotations

import os
from pathlib import Path

from ikservo.ik import _jit
from ikservo.ik._jit import drop_stale_caches

KERNEL = "from ikservo.ik._jit import jit\n"


def _tree(root: Path) -> list[Path]:
    """A package tree: three kernel sources in three subpackages, and a module without kernels."""
    cached = []
    for source in ("ik/kinematics.py", "controllers/_servo_kernel.py", "sim/loop/_tick.py"):
        path = root / source
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(KERNEL)
        for suffix in (".nbi", ".1.nbc"):
            cached.append(path.parent / "__pycache__" / f"{path.stem}.f-1.py311{suffix}")
    for package in ("ik", "controllers", "sim", "sim/loop"):
        (root / package / "__init__.py").write_text("")
    (root / "sim" / "report.py").write_text("not a kernel source\n")
    return cached


def _fill(cached: list[Path]) -> None:
    for path in cached:
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(b"compiled")


def test_a_changed_callee_drops_every_cached_kernel(tmp_path: Path) -> None:
    cached = _tree(tmp_path)
    _fill(cached)
    assert drop_stale_caches(tmp_path)  # no stamp yet: nothing is known to be current
    assert not any(p.exists() for p in cached)
    _fill(cached)
    assert not drop_stale_caches(tmp_path) and all(p.exists() for p in cached)
    (tmp_path / "sim" / "report.py").write_text("edited, but it holds no kernel\n")
    assert not drop_stale_caches(tmp_path) and all(p.exists() for p in cached)
    callee = tmp_path / "sim" / "loop" / "_tick.py"
    callee.write_text(KERNEL.replace("jit", "jit "))  # a nested subpackage counts too
    assert drop_stale_caches(tmp_path) and not any(p.exists() for p in cached)
    _fill(cached)
    callee = tmp_path / "ik" / "kinematics.py"
    callee.write_text(KERNEL)  # same size: the modification time tells
    os.utime(callee, ns=(1, 1))
    assert drop_stale_caches(tmp_path) and not any(p.exists() for p in cached)


def test_a_module_that_becomes_or_stops_being_a_kernel_source_counts(tmp_path: Path) -> None:
    cached = _tree(tmp_path)
    drop_stale_caches(tmp_path)
    _fill(cached)
    report = tmp_path / "sim" / "report.py"
    report.write_text("from ikservo.ik import _jit, lie\n")  # now it compiles kernels
    assert drop_stale_caches(tmp_path) and not any(p.exists() for p in cached)
    _fill(cached)
    (tmp_path / "ik" / "kinematics.py").unlink()  # a kernel source gone
    assert drop_stale_caches(tmp_path) and not any(p.exists() for p in cached)
    _fill(cached)
    (tmp_path / "sim" / "new.py").write_text("x = 1\n")  # a new module without kernels
    assert not drop_stale_caches(tmp_path)


def test_a_module_that_kernels_import_counts_though_it_compiles_nothing(tmp_path: Path) -> None:
    cached = _tree(tmp_path)
    tick = tmp_path / "sim" / "loop" / "_tick.py"
    tick.write_text(KERNEL + "from ikservo.controllers.pid import ServoTerms\n")
    (tmp_path / "controllers" / "pid.py").write_text("from ikservo.controllers import gains\n")
    (tmp_path / "controllers" / "gains.py").write_text("KP = 1.0\n")
    drop_stale_caches(tmp_path)
    _fill(cached)
    (tmp_path / "controllers" / "gains.py").write_text("KP = 2.0\n")  # imported through pid
    assert drop_stale_caches(tmp_path) and not any(p.exists() for p in cached)
    _fill(cached)
    tick.write_text(KERNEL)  # the tick no longer imports pid: pid's edits no longer count
    assert drop_stale_caches(tmp_path)
    _fill(cached)
    (tmp_path / "controllers" / "gains.py").write_text("KP = 3.0\n")
    assert not drop_stale_caches(tmp_path) and all(p.exists() for p in cached)


def test_the_package_s_sources_of_compiled_code_are_found() -> None:
    """The tick, the servo law and the IK kernels; what they read though it compiles nothing."""
    facts = {rel: _jit._facts(_jit.ROOT, rel) for rel in _jit._sources(_jit.ROOT)}
    compiles = {rel for rel, (yes, _) in facts.items() if yes}
    for module in (
        "sim/loop/_tick.py",
        "sim/loop/_tick_call.py",
        "controllers/_servo_kernel.py",
        "ik/closed_form/_puma_kernel.py",
    ):
        assert module in compiles
    reached = _jit._reached(facts)
    assert {"controllers/pid.py", "ik/tolerances.py"} <= reached - compiles  # a record, constants
    for module in ("sim/cli/main.py", "sim/loop/closed_loop.py", "sim/loop/records.py"):
        assert module not in reached  # Python that calls kernels: their edits keep the cache


def test_an_unwritable_cache_is_left_to_numba(tmp_path: Path) -> None:
    _tree(tmp_path)
    (tmp_path / "ik" / "__pycache__").write_text("a file where the cache folder would be")
    assert not drop_stale_caches(tmp_path)
