"""The IK package's layout: the tolerances come from one module."""

from __future__ import annotations

from ikservo.ik import tolerances


def test_the_closed_form_tolerances_are_the_values_the_golden_runs_were_recorded_with() -> None:
    """numba freezes them into the kernels: a change here changes results (re-record then)."""
    for name in ("GEOMETRY", "CLOSED_FORM_ROTATION", "PARALLEL", "LIMIT", "DUPLICATE"):
        assert getattr(tolerances, name) == 1e-9, name
    assert tolerances.ORTHONORMAL == 1e-9 and tolerances.STRICT == 1e-10
