"""The package's layering, read from every module's import statements (nothing is imported).

Every ``import`` counts, at the top of a module, inside a function or under ``TYPE_CHECKING``: a
deferred import is still a dependency. The layers, each importing only itself and those before it:
``models`` (the MJCF files, loader and errors), ``ik``, ``controllers``, ``sim`` and, last,
``sim.cli`` (the console script), which no other module imports. Only ``sim.recording`` imports
rerun, and no two modules import each other, directly or through others.
"""

from __future__ import annotations

import ast
import os
from collections.abc import Iterable, Mapping
from functools import cache
from pathlib import Path

import ikservo

ROOT = Path(ikservo.__file__).parent
# Each layer and the layers it may import (``ikservo`` itself and ``_namespace`` are below all).
LAYERS = {
    "ikservo.models": (),
    "ikservo.ik": ("ikservo.models",),
    "ikservo.controllers": ("ikservo.models", "ikservo.ik"),
    "ikservo.sim": ("ikservo.models", "ikservo.ik", "ikservo.controllers"),
    "ikservo.sim.cli": ("ikservo.models", "ikservo.ik", "ikservo.controllers", "ikservo.sim"),
}
BELOW_ALL = ("ikservo._namespace",)
RERUN_HOME = "ikservo.sim.recording"


@cache
def modules() -> dict[str, Path]:
    """Every module of the package by its dotted name (the linked folders followed)."""
    found = {}
    for folder, dirs, files in os.walk(ROOT, followlinks=True):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for file in files:
            if file.endswith(".py"):
                parts = (Path(folder) / file).relative_to(ROOT.parent).with_suffix("").parts
                name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
                found[name] = Path(folder) / file
    return found


def imports_of(name: str, path: Path, known: Iterable[str]) -> set[str]:
    """The modules a module imports anywhere in it, ``from P import m`` as ``P.m`` for a module m.

    Args:
        name: the module's dotted name.
        path: its file.
        known: the package's module names (to tell a submodule from a name defined in P).
    """
    known = set(known)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, *([node.module] if node.module else [])])
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in known else base)
    return found


@cache
def graph() -> dict[str, frozenset[str]]:
    """Each module of the package and every module it imports (third-party ones too)."""
    mods = modules()
    return {name: frozenset(imports_of(name, path, mods)) for name, path in mods.items()}


def _within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def layer_of(module: str) -> str | None:
    """The innermost layer that holds ``module`` (None: ``ikservo`` itself, ``_namespace``)."""
    holding = [layer for layer in LAYERS if _within(module, layer)]
    return max(holding, key=len) if holding else None


def test_the_package_is_found_whole() -> None:
    mods = modules()
    assert {"ikservo", "ikservo.models.errors", "ikservo.ik.chain", "ikservo.controllers.pid",
            "ikservo.sim.scenario.schema", "ikservo.sim.cli.main"} <= mods.keys()  # fmt: skip
    assert len(mods) > 100


def test_each_layer_imports_only_itself_and_the_layers_before_it() -> None:
    wrong = []
    for module, imported in sorted(graph().items()):
        layer = layer_of(module)
        if layer is None:
            continue
        allowed = (layer, *LAYERS[layer], *BELOW_ALL)
        for target in sorted(imported):
            if not _within(target, "ikservo") or target == "ikservo":
                continue
            if not any(_within(target, a) for a in allowed) or (
                layer != "ikservo.sim.cli" and _within(target, "ikservo.sim.cli")
            ):
                wrong.append(f"{module} imports {target}")
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_no_module_below_the_command_line_imports_it() -> None:
    wrong = [
        f"{module} imports {target}"
        for module, imported in sorted(graph().items())
        if not _within(module, "ikservo.sim.cli")
        for target in sorted(imported)
        if _within(target, "ikservo.sim.cli")
    ]
    assert not wrong, "\n".join(wrong)


def test_only_the_recording_package_imports_rerun() -> None:
    importers = {
        module
        for module, imported in graph().items()
        if any(_within(target, "rerun") for target in imported)
    }
    assert importers, "nothing imports rerun: the check reads nothing"
    assert {m for m in importers if not _within(m, RERUN_HOME)} == set()


def cycles(edges: Mapping[str, Iterable[str]]) -> list[set[str]]:
    """The import cycles of a graph: its strongly connected components of two or more nodes."""
    nodes = set(edges)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
            if w not in nodes:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1 or v in edges[v]:
                found.append(component)

    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_cycles() -> None:
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}}
    assert sorted(map(sorted, cycles(edges))) == [["a", "b", "c"], ["e"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_modules_import_each_other() -> None:
    found = cycles(graph())
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(sorted(c)) for c in found)
