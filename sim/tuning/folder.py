"""A tuning folder (``tune --out DIR``, default ``runs/tune/STUDY``) under the run folders' rules.

A tuning folder holds the study journal (``study.journal``, the default storage, which every
worker appends to while the study runs), the outputs each ``tune`` writes when it ends, and
``ikservo-tune.json``: a manifest in the run folders' format (:mod:`ikservo.sim.runs.manifest`)
listing every output with its size and SHA-256. The rules are those of ``ikservo run --out``:

- **Refusal.** DIR is taken when it is new, empty, or a tuning folder whose every entry is the
  manifest, a listed file as ikservo wrote it, the storage's own files (the journal and its lock)
  or an ikservo temporary. A file tune did not write (a user's ``summary.json``), an edited
  output, a symbolic link, an ``ikservo run`` folder (``ikservo-run.json``), a folder without a
  manifest: each is refused by :func:`check`, naming it, before anything is written. An
  ``ikservo run --out`` refuses a tuning folder in turn (it has no ``ikservo-run.json``).
- **Manifest first.** :func:`create` makes a new folder with its (empty) manifest before the
  journal, so that a study killed at any point leaves a folder the next ``tune`` continues.
- **Atomic replace.** :class:`Outputs` writes the outputs into a locked staging folder
  ``DIR/.outputs.ikservo-new-<id>`` with its manifest, then renames each file over the old one
  and the merged manifest last. A kill leaves the staging folder: the next ``tune`` (in
  :func:`create`) finishes the renames of a complete one, removes an unfinished one, and says so.
  Recordings written during a study (``--record all``) are listed, then renamed into place.
"""

from __future__ import annotations

import fnmatch
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from ikservo.models.errors import ConfigError, shown_path
from ikservo.sim.runs import manifest
from ikservo.sim.runs.output import Destination, check_place, created_now, iso, new_run_id
from ikservo.sim.runs.recovery import TEMPORARY, flock, locked, temporary

MANIFEST = manifest.TUNE_MANIFEST
STAGED = "outputs"  # staging folders are DIR/.outputs.ikservo-new-<id>
Say = Callable[[str], None]


@dataclass(frozen=True)
class TuningFolder:
    """A checked tuning folder (:func:`check`).

    Attributes:
        path: the folder.
        label: how messages name it (``--out DIR``, or ``--study``'s default folder).
        storage_files: entries the storage keeps here, ikservo's without a listing (the
            journal and the lock file beside it; a database file given under DIR), or shell
            patterns of them.
        new: the folder is absent or empty: :func:`create` makes it and its manifest.
    """

    path: Path
    label: str
    storage_files: tuple[str, ...]
    new: bool

    def ignored(self, rel: str) -> bool:
        """An entry that is ikservo's without being listed: the storage's, a temporary."""
        if any(fnmatch.fnmatchcase(rel, own) for own in self.storage_files):
            return True
        return TEMPORARY.match(rel.rsplit("/", 1)[-1]) is not None


def check(path: Path, label: str, storage_files: tuple[str, ...]) -> TuningFolder:
    """Check DIR under the rules of the module docstring; write nothing.

    Args:
        path: the folder.
        label: how messages name it.
        storage_files: the storage's own entries in DIR (relative paths).

    Raises:
        ConfigError: one line naming ``label``, what is in the way and what is allowed.
    """
    folder = TuningFolder(path, label, storage_files, new=True)
    try:
        check_place(Destination(path, label, replace=True))
        if not path.is_dir() or not any(path.iterdir()):
            return folder
        if (path / manifest.MANIFEST).exists() and not (path / MANIFEST).exists():
            raise ConfigError(
                f"{label}: an ikservo run folder ({manifest.MANIFEST}), not a tuning folder; "
                "give another folder"
            )
        try:
            found = manifest.read(path, MANIFEST)
        except ConfigError:
            raise ConfigError(f"{label}: not a tuning folder ({MANIFEST} is damaged)") from None
        if found is None:
            entries = sorted(p.name for p in path.iterdir())
            raise ConfigError(
                f"{label}: not an ikservo tuning folder (no {MANIFEST}; it holds "
                f"{_few(entries)}); give an empty or a new folder"
            )
        bad = _foreign(folder, found)
    except OSError as exc:
        raise ConfigError(f"{label}: {exc.strerror or exc}") from None
    if bad:
        raise ConfigError(
            f"{label}: holds files that are not the tuning folder's ({_few(bad)}); "
            "move them away or give another folder"
        )
    return TuningFolder(path, label, storage_files, new=False)


def _foreign(folder: TuningFolder, found: manifest.Manifest) -> list[str]:
    """The entries that are neither as listed nor as a staged (complete) output set lists them."""
    bad = manifest.foreign(folder.path, found, MANIFEST, folder.ignored)
    for _, staged in _staged(folder.path):  # a kill during a replace: the new files count too
        merged = manifest.Manifest(found.run_id, found.created_utc, found.files | staged.files)
        also = set(manifest.foreign(folder.path, merged, MANIFEST, folder.ignored))
        bad = [b for b in bad if b in also]
    return bad


def _staged(path: Path) -> list[tuple[Path, manifest.Manifest]]:
    """The complete staging folders in DIR that no live ``tune`` holds, with their manifests."""
    out = []
    for temp in sorted(path.glob(f".{STAGED}.ikservo-new-*")):
        if temp.is_dir() and not temp.is_symlink():
            with locked(temp, wait=False) as free:
                staged = _complete(temp) if free else None
            if staged is not None:
                out.append((temp, staged))
    return out


def _complete(temp: Path) -> manifest.Manifest | None:
    try:
        found = manifest.read(temp, MANIFEST)
    except ConfigError:
        return None
    return found if found is not None and not manifest.foreign(temp, found, MANIFEST) else None


def create(folder: TuningFolder) -> list[str]:
    """Make a new folder with its manifest, or settle an existing one's staging folders.

    Returns:
        one line per staging folder finished or removed.
    """
    path = folder.path
    try:
        if folder.new:
            _make(path)
            return []
        with locked(path, wait=True):
            return _settle(path)
    except OSError as exc:
        raise ConfigError(f"{folder.label}: cannot write ({exc.strerror or exc})") from None


def _make(path: Path) -> None:
    """Make DIR with its manifest in one rename, so that no other ``tune`` sees it half made."""
    empty = manifest.Manifest(new_run_id(), iso(created_now()), {})
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = temporary(path, "new", empty.run_id)
    temp.mkdir()
    try:
        manifest.write(temp, empty, MANIFEST)
        os.rename(temp, path)  # onto an empty folder too; not onto one another tune filled
    except OSError:
        if manifest.read(path, MANIFEST) is None:  # not made by another tune meanwhile
            raise
    finally:
        shutil.rmtree(temp, ignore_errors=True)


def _settle(path: Path) -> list[str]:
    """Finish the complete staging folders, remove the unfinished ones (under DIR's lock)."""
    notes = []
    complete = dict(_staged(path))
    for temp in sorted(path.glob(f".{STAGED}.ikservo-new-*")):
        if temp in complete:
            _put_in_place(path, temp, complete[temp])
            notes.append(f"finished writing {shown_path(path)}/: its outputs were interrupted")
            continue
        with locked(temp, wait=False) as free:
            if free:
                shutil.rmtree(temp, ignore_errors=True)
                notes.append(f"removed {shown_path(temp)}: outputs interrupted while written")
    return notes


def _put_in_place(path: Path, temp: Path, staged: manifest.Manifest) -> None:
    """Rename each staged file over DIR's, then write the merged manifest (DIR's lock held)."""
    for rel in staged.files:
        source = temp / rel
        if source.exists():
            (path / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(source, path / rel)
    old = manifest.read(path, MANIFEST)
    files = (old.files if old is not None else {}) | staged.files
    manifest.write(path, manifest.Manifest(staged.run_id, staged.created_utc, files), MANIFEST)
    shutil.rmtree(temp, ignore_errors=True)


class Outputs:
    """One ``tune``'s outputs, written as a set: ``with Outputs(folder) as out: out.path(name)``.

    Leaving the block normally puts them in place (:meth:`commit`); an error removes them.
    """

    def __init__(self, path: Path) -> None:
        """Name the staging folder; ``with`` creates and locks it."""
        self.dest, self.run_id = path, new_run_id()
        self.folder = temporary(path / STAGED, "new", self.run_id)
        self.names: list[str] = []
        self._fd = -1

    def __enter__(self) -> Outputs:
        """Create the staging folder and hold its lock."""
        with locked(self.dest, wait=True):  # so that no _settle sees it unlocked
            self.folder.mkdir()
            self._fd = os.open(self.folder, os.O_RDONLY | os.O_DIRECTORY)
            flock(self._fd, wait=False)
        return self

    def path(self, rel: str) -> Path:
        """Where to write the output ``rel`` (a relative path), which the manifest will list."""
        self.names.append(rel)
        target = self.folder / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        return target

    def write_text(self, rel: str, text: str) -> Path:
        """Write a text output; return its final path."""
        self.path(rel).write_text(text, encoding="utf-8")
        return self.dest / rel

    def commit(self) -> None:
        """Write the staged manifest, then put every file in place and the manifest last."""
        staged = manifest.describe(self.folder, self.run_id, iso(created_now()), self.names)
        manifest.write(self.folder, staged, MANIFEST)
        with locked(self.dest, wait=True):
            _put_in_place(self.dest, self.folder, staged)

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Commit, or remove the staging folder after an error; unlock it."""
        try:
            if kind is None:
                self.commit()
        finally:
            if self._fd >= 0:
                os.close(self._fd)
                self._fd = -1
            shutil.rmtree(self.folder, ignore_errors=True)


def adopt_renamed(path: Path, written: dict[str, Path]) -> None:
    """List files written under temporary names in DIR's manifest, then rename them into place.

    Args:
        path: the tuning folder.
        written: final path (relative) → the temporary it was written to (``--record all``).
    """
    with locked(path, wait=True):
        found = manifest.read(path, MANIFEST)
        if found is not None:
            added = {rel: manifest.entry_of(temp) for rel, temp in written.items()}
            updated = manifest.Manifest(found.run_id, found.created_utc, found.files | added)
            manifest.write(path, updated, MANIFEST)
        for rel, temp in written.items():
            os.replace(temp, path / rel)


def _few(names: list[str]) -> str:
    more = f" and {len(names) - 3} more" if len(names) > 3 else ""
    return ", ".join(names[:3]) + more
