"""Run folders: the manifest, what --out may replace, the atomic swap, kills and recovery."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

import pytest

from ikservo.models.errors import ConfigError
from ikservo.sim.runs import manifest, output, recovery

CREATED = datetime(2026, 12, 14, 15, 30, 12, tzinfo=UTC)
KILLED_AT = datetime(2026, 12, 14, 15, 30, 13, tzinfo=UTC)  # the killed run's time


def _out(folder: Path) -> output.Destination:
    dest = output.destination(folder, None, "x", "0" * 32, CREATED)
    assert dest is not None
    return dest


def _new(tmp_path: Path, run_id: str, created: datetime = CREATED) -> output.Destination:
    dest = output.destination(None, tmp_path / "runs", "x", run_id, created)
    assert dest is not None
    return dest


def _write_run(dest: output.Destination, run_id: str, payload: bytes = b"r" * 1000) -> None:
    """A run as ikservo writes one (its files' content does not matter here)."""
    assert output.prepare(dest) == []
    with output.Staging(dest, run_id, output.iso(CREATED)) as stage:
        stage.write_text("metrics.json", json.dumps({"run_id": run_id}))
        stage.path("recording.rrd").write_bytes(payload)
        stage.commit()


def _run_id(folder: Path) -> str | None:
    """The id of the complete run in ``folder``, or None when it is not one."""
    try:
        found = manifest.read(folder)
    except ConfigError:
        return None
    if found is None or manifest.foreign(folder, found):
        return None
    return found.run_id


def _temporaries(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if recovery.TEMPORARY.match(p.name))


OLD, NEW = "a" * 32, "b" * 32


def test_a_run_lists_exactly_its_files_and_replaces_an_earlier_run(tmp_path: Path) -> None:
    dest = _out(tmp_path / "dir")
    _write_run(dest, OLD)
    written = json.loads((tmp_path / "dir" / manifest.MANIFEST).read_text())
    assert written["run_id"] == OLD and written["format"] == "ikservo-run"
    assert sorted(written["files"]) == ["metrics.json", "recording.rrd"]
    assert written["files"]["recording.rrd"]["bytes"] == 1000
    _write_run(dest, NEW)
    assert _run_id(tmp_path / "dir") == NEW
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir"]  # nothing left beside it


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        ("recording_my_talk.rrd", "recording_my_talk.rrd"),
        ("report/my_notes.txt", "report/my_notes.txt"),
        ("metrics.json", "metrics.json (changed since ikservo wrote it)"),
        ("recording.rrd", "recording.rrd (changed since ikservo wrote it)"),
    ],
)
def test_a_users_file_in_an_earlier_run_is_refused_and_kept(
    tmp_path: Path, extra: str, named: str
) -> None:
    dest = _out(tmp_path / "dir")
    _write_run(dest, OLD)
    path = tmp_path / "dir" / extra
    path.parent.mkdir(exist_ok=True)
    mine = b"s" * 1000 if extra == "recording.rrd" else b"mine"  # the same size: the hash tells
    path.write_bytes(mine)
    with pytest.raises(ConfigError, match="not the earlier run's") as refused:
        output.prepare(dest)
    assert named in str(refused.value) and str(refused.value).startswith("--out ")
    assert path.read_bytes() == mine


def test_a_link_inside_a_run_is_the_users(tmp_path: Path) -> None:
    dest = _out(tmp_path / "dir")
    _write_run(dest, OLD)
    (tmp_path / "thesis").mkdir()
    (tmp_path / "dir" / "data").symlink_to(tmp_path / "thesis")
    with pytest.raises(ConfigError, match=r"data \(a symbolic link\)"):
        output.prepare(dest)


@pytest.mark.parametrize(
    "files",
    [
        {"scenario.toml": "name = 'x'\n", "metrics.json": "{}"},  # hand-written, no manifest
        {manifest.MANIFEST: "{not json", "metrics.json": "{}"},
        {manifest.MANIFEST: json.dumps({"format": "ikservo-run", "version": 1}), "a": ""},
    ],
)
def test_a_folder_without_a_valid_manifest_is_refused(
    tmp_path: Path, files: dict[str, str]
) -> None:
    folder = tmp_path / "dir"
    folder.mkdir()
    for name, text in files.items():
        (folder / name).write_text(text)
    with pytest.raises(ConfigError, match="not an ikservo run"):
        output.prepare(_out(folder))
    assert sorted(p.name for p in folder.iterdir()) == sorted(files)


def test_a_manifest_cannot_claim_files_outside_its_folder(tmp_path: Path) -> None:
    folder = tmp_path / "dir"
    _write_run(_out(folder), OLD)
    record = json.loads((folder / manifest.MANIFEST).read_text())
    record["files"]["../escape"] = {"bytes": 0, "sha256": ""}
    (folder / manifest.MANIFEST).write_text(json.dumps(record))
    with pytest.raises(ConfigError, match="damaged"):
        output.prepare(_out(folder))


def test_files_written_later_are_adopted(tmp_path: Path) -> None:
    folder = tmp_path / "dir"
    _write_run(_out(folder), OLD)
    (folder / "report").mkdir()
    png = folder / "report" / "ee_error.png"
    png.write_bytes(b"png")
    assert manifest.adopt(folder, [png, tmp_path / "elsewhere.png"])
    assert output.prepare(_out(folder)) == []  # replaceable again
    assert not manifest.adopt(tmp_path, [png])  # no manifest there: nothing adopted


def test_places_that_cannot_hold_a_run_are_refused_before_anything_is_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "file").write_text("x")
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    (tmp_path / "broken").symlink_to(tmp_path / "nowhere")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    real_access = os.access
    monkeypatch.setattr(  # root ignores mode bits: say what a read-only mount says
        os, "access", lambda p, m: Path(p) != locked and real_access(p, m)
    )
    cases = {
        "file": "is a file",
        "file/run": "is a file, not a folder",
        "file/a/b": "is a file, not a folder",
        "link": "is a symbolic link",
        "broken/run": "is a broken symbolic link",
        "locked/run": "cannot write in",
        "locked/a/b": "cannot write in",
    }
    before = sorted(tmp_path.iterdir())
    for case, message in cases.items():
        with pytest.raises(ConfigError) as refused:
            output.prepare(_out(tmp_path / case))
        assert message in str(refused.value) and "\n" not in str(refused.value), case
        assert str(refused.value).startswith(f"--out {tmp_path / case}"), case
    assert sorted(tmp_path.iterdir()) == before
    locked.chmod(0o755)
    for bad in ("", "a\0b"):
        with pytest.raises(ConfigError, match="not a usable path"):
            output.destination(bad, None, "x", OLD, CREATED)


def test_new_folders_per_run_and_a_latest_link(tmp_path: Path) -> None:
    first, second = _new(tmp_path, OLD), _new(tmp_path, NEW)
    assert first.folder.name == f"20261214T153012Z-{OLD[:8]}" and first.latest is not None
    _write_run(first, OLD)
    _write_run(second, NEW)
    latest = tmp_path / "runs" / "x" / "latest"
    assert os.readlink(latest) == second.folder.name and _run_id(latest) == NEW
    assert _run_id(first.folder) == OLD  # the earlier run is untouched
    latest.unlink()
    latest.mkdir()  # not ours: refused before the run
    with pytest.raises(ConfigError, match="latest: is not a symbolic link"):
        output.prepare(_new(tmp_path, "c" * 32))
    for name in ("../x", "/tmp/x", ".hidden", ""):
        with pytest.raises(ConfigError, match="cannot be a folder"):
            output.destination(None, tmp_path / "runs", name, OLD, CREATED)


_KILLER = """
import os, signal, sys
from datetime import datetime, timezone
from pathlib import Path
from ikservo.sim.runs import output
step, policy, root, run_id = sys.argv[1:]
def kill(at):
    if at == step:
        os.kill(os.getpid(), signal.SIGKILL)
output._checkpoint = kill
created = datetime(2026, 12, 14, 15, 30, 13, tzinfo=timezone.utc)  # KILLED_AT
where = (root + "/dir", None) if policy == "out" else (None, root + "/runs")
dest = output.destination(*where, "x", run_id, created)
output.prepare(dest)
with output.Staging(dest, run_id, output.iso(created)) as stage:
    stage.write_text("metrics.json", "{}")
    stage.path("recording.rrd").write_bytes(b"n" * 200_000)
    stage.commit()
"""
# (policy, step): the id of the run in the new run's place once recovered, and how many notes
KILLS = {
    ("out", "created"): (OLD, 1),  # the unfinished run is removed
    ("out", "written"): (OLD, 1),
    ("out", "manifest"): (OLD, 1),  # complete, but it had not replaced DIR: removed
    ("out", "aside"): (NEW, 2),  # the swap is finished, the old run removed
    ("out", "swapped"): (NEW, 1),  # the old run, set aside, is removed
    ("out", "deleted"): (NEW, 0),
    ("runs", "created"): (None, 1),
    ("runs", "written"): (None, 1),
    ("runs", "manifest"): (NEW, 1),  # complete and nothing in its place: renamed into place
    ("runs", "swapped"): (NEW, 0),
    ("runs", "linked"): (NEW, 1),  # the half-made link is removed, said; latest: the earlier run
}


@pytest.mark.parametrize(("policy", "step"), sorted(KILLS))
def test_a_kill_at_any_step_loses_nothing_and_the_next_run_recovers(
    tmp_path: Path, policy: str, step: str
) -> None:
    dest = _out(tmp_path / "dir") if policy == "out" else _new(tmp_path, OLD)
    _write_run(dest, OLD)
    killed = subprocess.run(
        [sys.executable, "-c", _KILLER, step, policy, str(tmp_path), NEW],
        capture_output=True,
        text=True,
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr  # it reached the step
    parent = dest.folder.parent
    new_place = dest.folder if policy == "out" else _new(tmp_path, NEW, KILLED_AT).folder
    if step == "aside":  # between the two renames: both runs complete under temporary names
        assert not dest.folder.exists()
        assert sorted(_run_id(parent / t) or "" for t in _temporaries(parent)) == [OLD, NEW]
    else:  # the old run or the new one is complete in place
        assert _run_id(dest.folder) in (OLD, NEW)
    notes = recovery.recover(parent)
    expected, count = KILLS[policy, step]
    assert _temporaries(parent) == [] and _run_id(new_place) == expected
    assert len(notes) == count, notes
    assert all("MB)" in n or n.startswith("recovered") or "latest" in n for n in notes)
    if policy == "runs":
        assert _run_id(dest.folder) == OLD and _run_id(parent / output.LATEST) in (OLD, NEW)
    assert output.prepare(dest if policy == "out" else _new(tmp_path, "c" * 32)) == []


@pytest.mark.parametrize("step", [s for s in output.STEPS if s != "linked"])
def test_ctrl_c_or_an_error_at_any_step_leaves_a_complete_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, step: str
) -> None:
    dest = _out(tmp_path / "dir")
    _write_run(dest, OLD)

    def interrupt(at: str) -> None:
        if at == step:
            raise KeyboardInterrupt

    monkeypatch.setattr(output, "_checkpoint", interrupt)
    with pytest.raises(KeyboardInterrupt):
        _write_run(dest, NEW)
    swapped = output.STEPS.index(step) >= output.STEPS.index("swapped")
    assert _run_id(dest.folder) == (NEW if swapped else OLD)  # at once, before any recovery
    if not swapped:
        assert _temporaries(tmp_path) == []  # the unfinished run was removed on the way out
    monkeypatch.undo()
    recovery.recover(tmp_path)
    assert _temporaries(tmp_path) == [] and _run_id(dest.folder) == (NEW if swapped else OLD)


def test_a_stranded_run_is_removed_with_its_size_and_a_live_one_is_left_alone(
    tmp_path: Path,
) -> None:
    stranded = tmp_path / f".dir.ikservo-new-{OLD}"
    stranded.mkdir()
    (stranded / "recording.rrd").write_bytes(b"\0" * 3_000_000)
    dest = _out(tmp_path / "dir")
    with output.Staging(dest, NEW, output.iso(CREATED)) as live:
        live.write_text("metrics.json", "{}")
        (note,) = recovery.recover(tmp_path)  # the live staging folder is locked: left alone
        assert note.startswith(f"removed {stranded} (3.0 MB)") and "interrupted" in note
        assert _temporaries(tmp_path) == [live.folder.name]
        live.commit()
    assert _run_id(dest.folder) == NEW and _temporaries(tmp_path) == []
