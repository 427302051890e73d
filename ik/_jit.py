"""One typed wrapper around ``numba.njit``, so compiled kernels keep their annotations for mypy.

Kernels are compiled on first call and cached beside the source (``__pycache__``); where that is not
writable numba compiles in memory. The IK kernels are plain Python that numba accepts, so they
also run uncompiled, to the same results: with ``IKSERVO_JIT=0`` in the environment when ``ik``
is first imported, :func:`jit` returns the function itself and numba is never imported. That pays
for a single solve (``ikservo ik``: numba's start-up, ~0.5 s, costs more than the solve in
Python), for debugging or coverage (as numba's own ``NUMBA_DISABLE_JIT=1``, which still imports
numba), and for a process that only unpickles and records runs (:mod:`ikservo.sim.recording.serve`).
The kernels that call MuJoCo by its function pointers and read its arrays by address
(``ikservo.controllers._mujoco_c``: inverse dynamics in the plan, the closed loop) do that through
ctypes when uncompiled: a scenario runs at Python's speed to the same results within rounding.
"""

from __future__ import annotations

import ast
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])
COMPILED = os.environ.get("IKSERVO_JIT", "1") != "0"
ROOT = Path(__file__).parents[1]  # the ikservo package: the folder holding ik/, controllers/, sim/
_STAMP = "ik/__pycache__/kernel-sources.stamp"
_DECORATORS = {"jit", "jit_inline", "jit_parallel"}
Facts = tuple[bool, list[str]]  # a module's: whether it compiles kernels, the modules it imports


def _sources(root: Path) -> dict[str, tuple[int, int]]:
    """Every module of the package's subpackages, by path, with its size and modification time."""
    out = {}
    for package in sorted(p for p in root.iterdir() if (p / "__init__.py").is_file()):
        for path in package.rglob("*.py"):
            st = path.stat()
            out[str(path.relative_to(root))] = (st.st_size, st.st_mtime_ns)
    return out


def _facts(root: Path, rel: str) -> Facts:
    """Whether module ``rel`` compiles kernels, and the package modules it imports (paths).

    It compiles kernels when it imports this module's decorators (or this module) or numba.
    """
    try:
        tree = ast.parse((root / rel).read_bytes())
    except SyntaxError:  # not importable as it is; once it is, its change is seen again
        return False, []
    compiles, names = False, set[str]()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            modules = [a.name for a in node.names]
            compiles |= any(m.split(".")[0] == "numba" for m in modules)
            names.update(m for m in modules if m.startswith("ikservo."))
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            given = {a.name for a in node.names}
            compiles |= node.module.split(".")[0] == "numba"
            compiles |= node.module == "ikservo.ik._jit" and bool(given & _DECORATORS)
            compiles |= node.module == "ikservo.ik" and "_jit" in given
            if node.module.startswith("ikservo."):
                names.add(node.module)
                names.update(f"{node.module}.{name}" for name in given)  # submodules too
    paths = [f"{base}{end}" for m in names for base in ["/".join(m.split(".")[1:])]
             for end in (".py", "/__init__.py")]  # fmt: skip
    return compiles, sorted(p for p in paths if (root / p).is_file())


def _reached(facts: dict[str, Facts]) -> set[str]:
    """The modules that compile kernels and every package module they import, at any depth."""
    todo = [rel for rel, (compiles, _) in facts.items() if compiles]
    reached = set(todo)
    while todo:
        for imported in facts.get(todo.pop(), (False, []))[1]:
            if imported not in reached:
                reached.add(imported)
                todo.append(imported)
    return reached


def drop_stale_caches(root: Path = ROOT) -> bool:
    """Remove numba's cached kernels when a source of compiled code changed; return whether it did.

    numba checks a cached kernel against its own file only: a kernel whose callee in another
    file changed (an edit, an upgrade over an old install), or a constant or record it reads
    from one, would run the old compiled code. The sources of compiled code are derived, not
    listed: the modules that compile kernels (they import :func:`jit` and its kinds, or numba)
    and every package module they import, directly or through others (:func:`_facts`,
    :func:`_reached`), in the tree as it is and as the stamp knew it. The stamp keeps every
    module's size, modification time and facts; only a module whose stat changed is read
    again, and when a source appeared, changed or went, every cached kernel goes. An unchanged
    tree costs one ``stat`` per module (~0.5 ms per import). A cache that cannot be written is
    left to numba (it compiles in memory then).
    """
    now = _sources(root)
    try:
        before = {k: tuple(v) for k, v in json.loads((root / _STAMP).read_text()).items()}
    except (OSError, ValueError, AttributeError):
        before = {}
    facts: dict[str, Facts] = {
        rel: (bool(old[2]), list(old[3]))
        if (old := before.get(rel)) and len(old) == 4 and old[:2] == stat
        else _facts(root, rel)
        for rel, stat in now.items()
    }
    moved = {rel for rel, stat in now.items() if before.get(rel, ())[:2] != stat}
    moved |= before.keys() - now.keys()
    if before and not moved:
        return False
    known = {rel: (bool(v[2]), list(v[3])) for rel, v in before.items() if len(v) == 4}
    stale = not known or bool(moved & (_reached(facts) | _reached(known)))
    try:
        if stale:
            for folder in {(root / rel).parent / "__pycache__" for rel in now}:
                for cached in (*folder.glob("*.nbi"), *folder.glob("*.nbc")):
                    cached.unlink(missing_ok=True)
        stamp = root / _STAMP
        stamp.parent.mkdir(exist_ok=True)
        rows = {rel: [*now[rel], *facts[rel]] for rel in sorted(now)}
        stamp.write_text(json.dumps(rows))
    except OSError:
        return False
    return stale


if COMPILED:
    # numba's OpenMP threads wait between parallel calls by sleeping, not by spinning (unless the
    # environment says otherwise; read when the threads start). On a shared machine a spinning
    # thread takes the core its partner needs: a one-tick step of 64 simulations under load ran
    # 20x its fast path per tick, against 1.4x asleep (1.3x against 1.5x on a quiet machine).
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import numba

    drop_stale_caches()
    prange: Any = numba.prange
else:
    prange = range


def jit(fn: F) -> F:
    """Compile ``fn`` in nopython mode with an on-disk cache; the result has ``fn``'s type."""
    if not COMPILED:
        return fn
    return cast(F, numba.njit(cache=True, nogil=True, error_model="numpy")(fn))


def jit_inline(fn: F) -> F:
    """As :func:`jit`, and inlined into each compiled caller (numba's ``inline="always"``).

    For functions that take or build records of many arrays (:mod:`ikservo.sim.loop._tick`):
    across a call numba counts a reference per array going in and out of a record (two calls into
    its runtime each), about 300 such calls per servo-loop call, 0.8 µs, a third of a servo tick.
    Inlined, the calls fall in one function and numba's reference-count pruning removes them.
    """
    if not COMPILED:
        return fn
    return cast(F, numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")(fn))


def jit_parallel(fn: F) -> F:
    """As :func:`jit`, with ``numba.prange`` loops spread over the cores (``NUMBA_NUM_THREADS``).

    Call such a kernel only where :func:`use_threads` says so. The iterations are split in equal
    blocks, one per thread (numba's OpenMP layer schedules them statically).
    """
    if not COMPILED:
        return fn
    return cast(F, numba.njit(cache=True, nogil=True, parallel=True, error_model="numpy")(fn))


_threads_started = False  # a jit_parallel kernel ran in this process
_threads_forbidden = False  # this process was forked after one ran


def use_threads() -> bool:
    """Whether a :func:`jit_parallel` kernel may run now; if so, it is noted as running.

    Not in a process forked after one ran: with numba's OpenMP layer (GNU OpenMP) such a child
    is ended on its next parallel call ("fork() called from a process already using GNU
    OpenMP"). There the caller runs its serial kernel instead.
    """
    global _threads_started
    _threads_started = _threads_started or not _threads_forbidden
    return not _threads_forbidden


def _after_fork() -> None:
    global _threads_forbidden
    _threads_forbidden = _threads_forbidden or _threads_started


os.register_at_fork(after_in_child=_after_fork)
