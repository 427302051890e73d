"""The IK package's layout: tolerances from one module, modules without an import cycle."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from ikservo.ik import tolerances

IK = Path(tolerances.__file__).resolve().parent  # the ik/ folder


def _modules() -> dict[str, Path]:
    """Every module of ikservo.ik by its dotted name (a package by its __init__.py)."""
    out = {}
    for path in IK.rglob("*.py"):
        parts = path.relative_to(IK).with_suffix("").parts
        name = ".".join(("ikservo", "ik", *parts[: -1 if parts[-1] == "__init__" else None]))
        out[name] = path
    return out


def _runtime_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """The import statements a module runs: at its top or in functions, not under TYPE_CHECKING."""
    found: list[ast.Import | ast.ImportFrom] = []
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            stack.extend(node.orelse)
            continue
        if isinstance(node, ast.Import | ast.ImportFrom):
            found.append(node)
        stack.extend(ast.iter_child_nodes(node))
    return found


def _imported(path: Path, modules: dict[str, Path]) -> set[str]:
    """The ikservo.ik modules that the module at path imports."""
    out = set()
    for node in _runtime_imports(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif node.module:  # absolute imports only: the package has no relative ones
            out |= {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules
                    else node.module for a in node.names}  # fmt: skip
    return out & modules.keys()


def test_the_closed_form_tolerances_are_the_values_the_golden_runs_were_recorded_with() -> None:
    """numba freezes them into the kernels: a change here changes results (re-record then)."""
    for name in ("GEOMETRY", "CLOSED_FORM_ROTATION", "PARALLEL", "LIMIT", "DUPLICATE"):
        assert getattr(tolerances, name) == 1e-9, name
    assert tolerances.ORTHONORMAL == 1e-9 and tolerances.STRICT == 1e-10


def test_the_tracking_modules_import_without_a_cycle() -> None:
    """online needs only options; trajectory imports online at the top and re-exports options."""
    script = (
        "import sys\n"
        "import ikservo.ik.tracking.online\n"
        "assert 'ikservo.ik.tracking.trajectory' not in sys.modules\n"
        "from ikservo.ik.tracking import options, trajectory\n"
        "for name in ('MODES', 'REASONS', 'TASKS', 'Tracking', 'TrackOptions', 'check_mode',\n"
        "             'default_task'):\n"
        "    assert getattr(trajectory, name) is getattr(options, name), name\n"
    )
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, cwd=root, check=False
    )
    assert done.returncode == 0, done.stderr


def test_no_module_of_ik_takes_part_in_an_import_cycle() -> None:
    """Imports inside functions count: the online <-> trajectory cycle hid in one."""
    modules = _modules()
    graph = {name: _imported(path, modules) - {name} for name, path in modules.items()}
    done: set[str] = set()

    def visit(name: str, path: list[str]) -> None:
        if name in path:
            raise AssertionError("import cycle: " + " -> ".join([*path[path.index(name) :], name]))
        if name not in done:
            for other in sorted(graph[name]):
                visit(other, [*path, name])
            done.add(name)

    for name in sorted(graph):
        visit(name, [])
    assert graph["ikservo.ik.tracking.online"] and len(graph) > 20  # the parse found imports


def test_no_module_of_ik_spells_a_closed_form_tolerance_as_a_literal() -> None:
    """1e-9 (GEOMETRY, PARALLEL, LIMIT …) is a name from ik/tolerances.py, never a number."""
    names = ("GEOMETRY", "CLOSED_FORM_ROTATION", "PARALLEL", "LIMIT", "DUPLICATE", "ORTHONORMAL")
    values = {getattr(tolerances, name) for name in names}
    for name, path in _modules().items():
        if path.name == "tolerances.py":
            continue
        literals = {
            (node.lineno, node.value)
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Constant) and type(node.value) is float
        }
        assert not [(line, v) for line, v in literals if v in values], name
