"""The closed forms' tolerances: the values the goldens were recorded with, named, never spelled.

(Import cycles, here and everywhere, are tests/test_imports.py's.)
"""

from __future__ import annotations

import ast

from ikservo.ik import tolerances
from tests.test_imports import modules


def test_the_closed_form_tolerances_are_the_values_the_golden_runs_were_recorded_with() -> None:
    """numba freezes them into the kernels: a change here changes results (re-record then)."""
    for name in ("GEOMETRY", "CLOSED_FORM_ROTATION", "PARALLEL", "LIMIT", "DUPLICATE"):
        assert getattr(tolerances, name) == 1e-9, name
    assert tolerances.ORTHONORMAL == 1e-9 and tolerances.STRICT == 1e-10


def test_no_module_of_ik_spells_a_closed_form_tolerance_as_a_literal() -> None:
    """1e-9 (GEOMETRY, PARALLEL, LIMIT …) is a name from ik/tolerances.py, never a number."""
    names = ("GEOMETRY", "CLOSED_FORM_ROTATION", "PARALLEL", "LIMIT", "DUPLICATE", "ORTHONORMAL")
    values = {getattr(tolerances, name) for name in names}
    for name, path in modules().items():
        if not name.startswith("ikservo.ik."):
            continue
        if path.name == "tolerances.py":
            continue
        literals = {
            (node.lineno, node.value)
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Constant) and type(node.value) is float
        }
        assert not [(line, v) for line, v in literals if v in values], name
