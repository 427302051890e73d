"""Temporaries of runs that were killed: how they are named, locked, and settled.

A run is written into ``.<dest>.ikservo-new-<run id>`` beside its destination, and an earlier
run it replaces is renamed to ``.<dest>.ikservo-old-<run id>`` for an instant (see
:mod:`ikservo.sim.runs.output`); a kill can strand either, and they can be 120 MB each.
:func:`recover` settles them: a complete new run whose destination is missing is renamed into
place, an earlier run set aside is put back when nothing replaced it, and the rest (unfinished
runs, replaced runs, half-made links) is deleted; it returns a line for each, with the size
freed. A ``latest`` link (:func:`recover`'s ``latest``) that points at nothing is removed, and said
too.

A writer holds a ``flock`` on its staging folder while it exists, and on the parent folder
around each rename (:func:`locked`): :func:`recover` takes the parent's lock and leaves alone
every temporary whose lock another process holds, so a run never settles a live run's files.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

from ikservo.models.errors import ConfigError
from ikservo.sim.runs import manifest

TEMPORARY = re.compile(r"^\.(?P<target>.+)\.ikservo-(?P<kind>new|old)-(?P<id>[0-9a-f]{32})$")


def temporary(target: Path, kind: str, run_id: str) -> Path:
    """The temporary beside ``target``: kind "new" (a run being written) or "old" (set aside)."""
    return target.parent / f".{target.name}.ikservo-{kind}-{run_id}"


def recover(parent: Path, latest: Path | None = None) -> list[str]:
    """Settle the temporaries in ``parent`` that no running ikservo holds; say what was done.

    Args:
        parent: the folder holding the run folders (and their temporaries).
        latest: the ``latest`` link there (new-folder runs), checked under the same lock: a
            link whose run is gone is removed.

    Returns:
        one line per temporary recovered or removed, and per link removed.
    """
    notes = []
    with locked(parent, wait=True):  # writers rename and link under this lock: none is live
        found = [(m, p) for p in parent.iterdir() if (m := TEMPORARY.match(p.name))]
        found.sort(key=lambda mp: (mp[0]["target"], mp[0]["kind"] == "old"))  # new before old
        for m, path in found:
            if path.is_symlink():  # a link being made when its run was killed
                notes.append(_remove_link(path, parent / m["target"]))
            elif path.is_dir():
                with locked(path, wait=False) as free:
                    if free:
                        notes.append(_settle(path, parent / m["target"], m["kind"]))
        if latest is not None and latest.is_symlink() and not latest.exists():
            notes.append(_remove_link(latest, None))
    return notes


def _remove_link(link: Path, target: Path | None) -> str:
    """Remove a half-made link (``target``: the link it was to replace) or a dangling one."""
    points = os.readlink(link)
    try:
        link.unlink()
    except OSError as exc:
        return f"could not remove the link {link} (to {points}): {exc.strerror}"
    if target is None:
        return (
            f"removed {link}: it pointed at {points}, which does not exist (the next complete "
            "run points it anew)"
        )
    now = (
        f"{target.name} still points at {os.readlink(target)}"
        if target.is_symlink()
        else (f"there is no {target.name} yet")
    )
    return (
        f"removed {link} (a link to {points}): {target.name} was being pointed at it when its run "
        f"was interrupted; {now}"
    )


def _settle(temp: Path, target: Path, kind: str) -> str:
    complete = _complete(temp)
    if not os.path.lexists(target) and (kind == "old" or complete):
        os.rename(temp, target)
        what = "an earlier run set aside" if kind == "old" else "a complete run"
        return f"recovered {target} from {temp.name}: {what}, interrupted before it was in place"
    size = _megabytes(temp)
    why = (
        f"the earlier run of {target}, replaced by an interrupted run"
        if kind == "old"
        else f"a complete run, interrupted before it replaced {target}"
        if complete
        else "a run interrupted while it was written"
    )
    try:
        shutil.rmtree(temp)
    except OSError as exc:
        return f"could not remove {temp} ({size:.1f} MB, {why}): {exc.strerror}"
    return f"removed {temp} ({size:.1f} MB): {why}"


def _complete(folder: Path) -> bool:
    try:
        found = manifest.read(folder)
    except ConfigError:
        return False
    return found is not None and not manifest.foreign(folder, found)


def _megabytes(folder: Path) -> float:
    sizes = (Path(top, f).lstat().st_size for top, _, files in os.walk(folder) for f in files)
    return sum(sizes) / 1e6


@contextlib.contextmanager
def locked(folder: Path, *, wait: bool) -> Iterator[bool]:
    """Hold an exclusive ``flock`` on a folder; yield False when another process holds it.

    Where the file system has no locks, waiting callers go on (True) and others do not (False).
    """
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        yield flock(fd, wait)
    finally:
        os.close(fd)


def flock(fd: int, wait: bool) -> bool:
    """Lock an open folder exclusively; False when another process holds it (``wait`` False)."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
    except BlockingIOError:
        return False
    except OSError:
        return wait
    return True
