"""Where a run's files go, and how they get there without ever losing a file.

Two policies (:func:`destination`):

- a new folder per run, the default of ``ikservo run``: ``RUNS/<name>/<UTC time>-<short id>/``
  (``runs/circle/20261214T153012Z-1a2b3c4d/``), and ``RUNS/<name>/latest``, a relative symbolic
  link to the newest run written there;
- an explicit folder (``--out DIR``): DIR itself, replacing it only when it is an earlier run as
  :mod:`ikservo.sim.runs.manifest` recognizes one; a folder holding anything else is refused.

:func:`prepare` checks a destination before anything is simulated (not a symbolic link, not under
a file, in a folder that can be written, replaceable) and settles the temporaries beside it. A
:class:`Staging` folder beside the destination, ``.<dest>.ikservo-new-<run id>``, receives the
files and then the manifest; :meth:`Staging.commit` renames an earlier run aside
(``.<dest>.ikservo-old-<run id>``), renames the new one into place and deletes the old one. A
kill at any point leaves the old run or the new one complete under DIR's name (between the two
renames, both complete under their temporary names), plus temporaries.

:func:`ikservo.sim.runs.recovery.recover` settles what a kill strands there, and keeps live runs
apart.
"""

from __future__ import annotations

import os
import re
import shutil
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType

from ikservo.models.errors import ConfigError
from ikservo.sim.runs import manifest
from ikservo.sim.runs.recovery import flock, locked, recover, temporary

LATEST = "latest"
_FOLDER_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9._-]*$")
STEPS = ("created", "written", "manifest", "aside", "swapped", "deleted", "linked")


def _checkpoint(step: str) -> None:
    """Called after each step of a write (one of :data:`STEPS`); tests inject faults here."""


def new_run_id() -> str:
    """Return a fresh run id: 32 hex digits."""
    return uuid.uuid4().hex


def new_recording_id() -> str:
    """Return a fresh Rerun recording id (a UUID in its canonical text form)."""
    return str(uuid.uuid4())


@dataclass(frozen=True)
class Destination:
    """Where a run goes.

    Attributes:
        folder: the run folder.
        label: how messages name it (``--out DIR``, or the runs folder).
        replace: an earlier run in ``folder`` may be replaced (``--out``); else it must be new.
        latest: the symbolic link to point at the run (new-folder policy), or None.
    """

    folder: Path
    label: str
    replace: bool
    latest: Path | None = None


def destination(
    out: str | os.PathLike[str] | None,
    runs_dir: str | os.PathLike[str] | None,
    name: str,
    run_id: str,
    created: datetime,
) -> Destination | None:
    """Return where a run goes: ``out`` itself, a new folder under ``runs_dir``, or nowhere.

    Raises:
        ConfigError: both given, or a scenario name that cannot be a folder name.
    """
    if out is not None and runs_dir is not None:
        raise ConfigError("give either out (a run folder) or runs_dir (new folders), not both")
    if out is not None:
        text = os.fspath(out)
        if not text or "\0" in text:
            raise ConfigError(f"--out {text!r}: not a usable path; give a folder")
        folder = Path(out)
        if folder.name in ("", ".", ".."):
            folder = Path(os.path.abspath(folder))
        return Destination(folder, f"--out {out}", replace=True)
    if runs_dir is None:
        return None
    if not _FOLDER_NAME.match(name):
        raise ConfigError(
            f"name {name!r}: cannot be a folder under {runs_dir}/ (allowed: letters, digits, "
            "'_', '.', '-', not first '.' or '-'); give --out DIR"
        )
    if "\0" in os.fspath(runs_dir):
        raise ConfigError(f"runs folder {os.fspath(runs_dir)!r}: not a usable path")
    parent = Path(runs_dir) / name
    stamp = created.astimezone(UTC).strftime("%Y%m%dT%H%M%SZ")
    return Destination(parent / f"{stamp}-{run_id[:8]}", str(parent), False, parent / LATEST)


def prepare(dest: Destination) -> list[str]:
    """Check a destination before the run, and settle the temporaries beside it.

    Returns:
        one line per temporary recovered or removed.

    Raises:
        ConfigError: one line naming ``dest.label`` and what is allowed.
    """
    try:
        _check_place(dest)
        parent = dest.folder.parent
        notes = recover(parent, dest.latest) if parent.is_dir() else []
        _check_replaceable(dest)
    except ConfigError:
        raise
    except OSError as exc:
        raise ConfigError(f"{dest.label}: {exc.strerror or exc}") from None
    return notes


def check_place(dest: Destination) -> None:
    """Refuse a symbolic link, a file, a path under a file, or a folder that cannot be written.

    The run folders' rule for a place to write, also a tuning folder's (sim/tuning/folder.py).

    Raises:
        ConfigError: one line naming ``dest.label``.
    """
    _check_place(dest)


def _check_place(dest: Destination) -> None:
    """Refuse a symbolic link, a file, a path under a file, or a folder that cannot be written."""
    folder, label = dest.folder, dest.label
    if folder.is_symlink():
        raise ConfigError(f"{label}: is a symbolic link; give a real folder (or a new path)")
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"{label}: is a file; give a folder (or a new path)")
    ancestor = folder.parent
    while not os.path.lexists(ancestor):
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        what = "a broken symbolic link" if ancestor.is_symlink() else "a file"
        where = "" if str(ancestor) == label else f" {ancestor}"
        raise ConfigError(f"{label}:{where} is {what}, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(
            f"{label}: cannot write in {ancestor} (read-only or no permission); "
            "give a folder you can write"
        )
    if folder.is_dir() and not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{label}: cannot replace it (read-only or no permission)")
    latest = dest.latest
    if latest is not None and os.path.lexists(latest) and not latest.is_symlink():
        raise ConfigError(
            f"{latest}: is not a symbolic link (ikservo points it at the newest run); "
            "move it away or give --out DIR"
        )


def _check_replaceable(dest: Destination) -> None:
    """Refuse a folder that is not exactly an earlier run (its files would be deleted)."""
    folder, label = dest.folder, dest.label
    if not os.path.lexists(folder):
        return
    if not dest.replace:
        raise ConfigError(f"{label}: {folder} exists already")
    try:
        found = manifest.read(folder)
    except ConfigError:
        raise ConfigError(f"{label}: not an ikservo run ({manifest.MANIFEST} is damaged)") from None
    if found is None:
        entries = sorted(p.name for p in folder.iterdir())
        if entries:
            raise ConfigError(
                f"{label}: not an ikservo run (no {manifest.MANIFEST}; it holds "
                f"{_few(entries)}); give an empty or a new folder"
            )
        return
    if bad := manifest.foreign(folder, found):
        raise ConfigError(
            f"{label}: holds files that are not the earlier run's ({_few(bad)}); "
            "move them away or give another folder"
        )


def _few(names: list[str]) -> str:
    more = f" and {len(names) - 3} more" if len(names) > 3 else ""
    return ", ".join(names[:3]) + more


class Staging:
    """A run being written: a locked folder beside its destination until :meth:`commit`.

    Leaving the ``with`` block without a commit removes the folder (an error, Ctrl-C); a kill
    leaves it to :func:`recover`.

    Args:
        dest: where the run goes (checked by :func:`prepare`).
        run_id: the run's id (:func:`new_run_id`).
        created_utc: when the run was made, ISO 8601 UTC (written to the manifest).
    """

    def __init__(self, dest: Destination, run_id: str, created_utc: str) -> None:
        """Name the staging folder; ``with`` creates it."""
        self.dest, self.run_id, self.created_utc = dest, run_id, created_utc
        self.folder = temporary(dest.folder, "new", run_id)
        self.names: list[str] = []
        self.made = self.committed = False
        self._fd = -1

    def __enter__(self) -> Staging:
        """Create the staging folder and lock it."""
        parent = self.dest.folder.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            with locked(parent, wait=True):  # so that no recover() sees it unlocked
                self.folder.mkdir()
                self.made = True
                self._fd = os.open(self.folder, os.O_RDONLY | os.O_DIRECTORY)
                flock(self._fd, wait=False)
            _checkpoint("created")
        except BaseException as exc:
            self.__exit__(None, None, None)  # not called when __enter__ raises
            if isinstance(exc, OSError):
                raise ConfigError(f"{self.dest.label}: cannot write ({exc.strerror})") from None
            raise
        return self

    def path(self, name: str) -> Path:
        """Return where to write the file ``name``, which the manifest will list."""
        self.names.append(name)
        return self.folder / name

    def write_text(self, name: str, text: str) -> None:
        """Write a text file into the run."""
        self.path(name).write_text(text)

    def commit(self) -> list[str]:
        """Write the manifest and put the run in place (replacing an earlier run).

        Returns:
            notes on what could not be tidied once the run was in place.

        Raises:
            ConfigError: the destination changed during the run and is no longer replaceable.
        """
        _checkpoint("written")
        described = manifest.describe(self.folder, self.run_id, self.created_utc, self.names)
        manifest.write(self.folder, described)
        _checkpoint("manifest")
        with locked(self.dest.folder.parent, wait=True):
            _check_replaceable(self.dest)  # again: it may have changed while the run ran
            return self._swap()

    def _swap(self) -> list[str]:
        folder, aside = self.dest.folder, None
        try:
            if os.path.lexists(folder):
                old = temporary(folder, "old", self.run_id)
                os.rename(folder, old)
                aside = old
                _checkpoint("aside")
            os.rename(self.folder, folder)
        except BaseException:
            if aside is not None and not os.path.lexists(folder):
                os.rename(aside, folder)
            raise
        self.committed = True
        _checkpoint("swapped")
        notes = []
        if aside is not None:
            try:
                shutil.rmtree(aside)
            except OSError as exc:
                notes.append(f"could not remove {aside} ({exc.strerror}); the next run will")
            _checkpoint("deleted")
        if self.dest.latest is not None:
            notes += _point(self.dest.latest, folder.name, self.run_id)
        return notes

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Remove the staging folder unless committed, and unlock it."""
        if self.made and not self.committed:
            shutil.rmtree(self.folder, ignore_errors=True)
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _point(latest: Path, name: str, run_id: str) -> list[str]:
    """Point the symbolic link ``latest`` at ``name`` (its sibling) atomically."""
    link = temporary(latest, "new", run_id)
    try:
        os.symlink(name, link)
        _checkpoint("linked")
        os.replace(link, latest)
    except OSError as exc:
        link.unlink(missing_ok=True)
        return [f"could not point {latest} at {name} ({exc.strerror})"]
    return []


def created_now() -> datetime:
    """The current time in UTC (the run folder's stamp and the manifest's ``created_utc``)."""
    return datetime.now(UTC)


def iso(created: datetime) -> str:
    """``created`` as ISO 8601 UTC to the second, e.g. ``2026-12-14T15:30:12Z``."""
    return created.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
