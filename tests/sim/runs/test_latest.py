"""The ``latest`` link: every state a kill (or a hand) leaves it in is settled and said.

The states are generated: a real SIGKILL at each step of a new-folder run, with and without an
earlier run; then every combination of a half-made link (to a run, or to nothing) and a
``latest`` that points at a run, at nothing, or is absent. After the next run's
:func:`~ikservo.sim.runs.output.prepare`, no temporary is left, ``latest`` is absent or points
at a complete run, and each link removed is one line naming it.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from ikservo.sim.runs import output
from tests.sim.runs.test_output import _KILLER, KILLED_AT, NEW, OLD, _new, _run_id, _write_run

NEW_FOLDER_STEPS = [s for s in output.STEPS if s not in ("aside", "deleted")]  # --out only


def _links(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.is_symlink() and p.name != output.LATEST)


def _settled(parent: Path, notes: list[str], links_before: list[str], dangling: bool) -> None:
    """No temporary left; latest absent or at a complete run; each removed link said once."""
    assert not [p.name for p in parent.iterdir() if p.name.startswith(".")], notes
    latest = parent / output.LATEST
    assert not os.path.lexists(latest) or _run_id(latest) is not None
    assert all("\n" not in n for n in notes)
    for name in links_before:
        (said,) = [n for n in notes if n.startswith(f"removed {parent / name} ")]
        assert "latest" in said and "interrupted" in said
    if dangling:
        (said,) = [n for n in notes if n.startswith(f"removed {latest}:")]
        assert "does not exist" in said


@pytest.mark.parametrize(
    ("step", "earlier"), list(itertools.product(NEW_FOLDER_STEPS, (True, False)))
)
def test_a_kill_at_any_step_of_a_new_folder_run_is_settled_and_said(
    tmp_path: Path, step: str, earlier: bool
) -> None:
    first = _new(tmp_path, OLD)
    if earlier:
        _write_run(first, OLD)
    killed = subprocess.run(
        [sys.executable, "-c", _KILLER, step, "runs", str(tmp_path), NEW],
        capture_output=True,
        text=True,
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    parent = first.folder.parent
    links = _links(parent)
    assert (step == "linked") == bool(links)  # only that step strands a link
    notes = output.prepare(_new(tmp_path, "c" * 32))
    _settled(parent, notes, links, dangling=False)
    latest = parent / output.LATEST
    assert _run_id(latest) == (OLD if earlier else None)  # never the killed run's half link
    if step in ("manifest", "swapped", "linked"):  # the killed run is complete in its place
        assert _run_id(_new(tmp_path, NEW, KILLED_AT).folder) == NEW


HALF_LINK = {"to a run": "run", "to nothing": "gone"}
LATEST = {"at a run": "run", "at nothing": "gone", "absent": None}


@pytest.mark.parametrize(
    ("half", "latest_state"),
    list(itertools.product([None, *HALF_LINK], LATEST)),
)
def test_every_link_state_is_settled_by_the_next_run_and_said(
    tmp_path: Path, half: str | None, latest_state: str
) -> None:
    run = _new(tmp_path, OLD)
    _write_run(run, OLD)
    parent = run.folder.parent
    latest = parent / output.LATEST
    targets = {"run": run.folder.name, "gone": "20261214T000000Z-deadbeef"}
    latest.unlink()
    if (where := LATEST[latest_state]) is not None:
        os.symlink(targets[where], latest)
    if half is not None:
        os.symlink(targets[HALF_LINK[half]], parent / f".latest.ikservo-new-{NEW}")
    links = _links(parent)
    notes = output.prepare(_new(tmp_path, "c" * 32))
    _settled(parent, notes, links, dangling=LATEST[latest_state] == "gone")
    assert len(notes) == len(links) + (LATEST[latest_state] == "gone")
    assert output.prepare(_new(tmp_path, "d" * 32)) == []  # settled: nothing more to say
    _write_run(_new(tmp_path, NEW, KILLED_AT), NEW)
    assert _run_id(latest) == NEW
