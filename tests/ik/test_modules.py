"""The IK package's layout: tolerances from one module, tracking modules without an import cycle."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from ikservo.ik import tolerances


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
