"""The manifest: how ikservo knows that a folder is a run it wrote, and nothing else.

Every run folder holds ``ikservo-run.json``, written last, once every other file is complete::

    {
      "format": "ikservo-run",
      "version": 1,
      "run_id": "1a2b3c4d5e6f47a8b9c0d1e2f3a4b5c6",
      "created_utc": "2026-12-14T15:30:12Z",
      "files": {
        "metrics.json": {"bytes": 1297, "sha256": "9f86d0…"},
        "recording.rrd": {"bytes": 5752770, "sha256": "…"},
        "scenario.toml": {"bytes": 798, "sha256": "…"}
      }
    }

A tuning folder (``ikservo tune``) has the same record as ``ikservo-tune.json``
(:data:`TUNE_MANIFEST`, format ``ikservo-tune``); every function here takes the manifest's file
``name``, so one kind of folder is never taken for the other.

``files`` lists exactly the files ikservo wrote there (paths relative to the folder, ``/``
separated); ``ikservo report`` adds its PNGs with :func:`adopt`. A folder is an earlier run —
which ``--out`` may replace — only when its manifest is valid and every file in it is the
manifest or a listed file of the listed size and SHA-256. A file it does not list, a listed file
that was edited, a symbolic link: each is the user's, and :func:`foreign` names it.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ikservo.models.errors import ConfigError

MANIFEST = "ikservo-run.json"
TUNE_MANIFEST = "ikservo-tune.json"  # a tuning folder's (sim/tuning/folder.py)
FORMAT, VERSION = "ikservo-run", 1
RUN_ID = re.compile(r"^[0-9a-f]{32}$")


@dataclass(frozen=True)
class FileEntry:
    """One file ikservo wrote: its size [bytes] and SHA-256 (hex)."""

    bytes: int
    sha256: str


@dataclass(frozen=True)
class Manifest:
    """What one run wrote into its folder.

    Attributes:
        run_id: the run's id, 32 hex digits (also ``run_id`` in ``metrics.json``).
        created_utc: when the run was written, ISO 8601 in UTC (``2026-12-14T15:30:12Z``).
        files: every file written, by path relative to the folder (``/`` separated).
    """

    run_id: str
    created_utc: str
    files: dict[str, FileEntry]

    def to_json(self, name: str = MANIFEST) -> str:
        """Return the manifest as the JSON text of its file ``name`` (``ikservo-run.json``)."""
        files = {k: vars(v) for k, v in sorted(self.files.items())}
        record = {"format": _format(name), "version": VERSION, "run_id": self.run_id}
        record |= {"created_utc": self.created_utc, "files": files}
        return json.dumps(record, indent=2) + "\n"


def _format(name: str) -> str:
    """The ``format`` of the manifest file ``name``: ``ikservo-run``, ``ikservo-tune``."""
    return name.removesuffix(".json")


def entry_of(path: Path) -> FileEntry:
    """Return the size and SHA-256 of a file (1 GB/s here: 0.1 s for a 120 MB recording)."""
    with path.open("rb") as f:
        digest = hashlib.file_digest(f, "sha256").hexdigest()
    return FileEntry(path.stat().st_size, digest)


def describe(folder: Path, run_id: str, created_utc: str, names: list[str]) -> Manifest:
    """Return the manifest of the files ``names`` (relative paths) in ``folder``."""
    return Manifest(run_id, created_utc, {n: entry_of(folder / n) for n in names})


def write(folder: Path, manifest: Manifest, name: str = MANIFEST) -> None:
    """Write ``folder/ikservo-run.json`` (or ``name``) atomically: the old one or the new one."""
    part = folder / f".{name}.part"
    with part.open("w") as f:
        f.write(manifest.to_json(name))
        f.flush()
        os.fsync(f.fileno())
    os.replace(part, folder / name)


def read(folder: Path, name: str = MANIFEST) -> Manifest | None:
    """Return the folder's manifest (the file ``name``), or None when it has none.

    Raises:
        ConfigError: ``ikservo-run.json`` exists but is not a manifest ikservo wrote.
    """
    path = folder / name
    if not path.is_file() or path.is_symlink():
        return None
    try:
        return _parse(json.loads(path.read_bytes()), name)
    except (OSError, ValueError, KeyError, TypeError, AttributeError):  # ValueError: JSON, UTF-8
        raise ConfigError(f"{path}: not a manifest ikservo wrote") from None


def _parse(record: Any, name: str = MANIFEST) -> Manifest:
    """Validate a parsed manifest; any deviation raises (KeyError, TypeError or ValueError)."""
    if record["format"] != _format(name) or record["version"] != VERSION:
        raise ValueError("not this format")
    run_id, created, files = record["run_id"], record["created_utc"], record["files"]
    if not (isinstance(run_id, str) and RUN_ID.match(run_id) and isinstance(created, str)):
        raise ValueError("bad id")
    entries = {}
    for rel, e in files.items():
        parts = rel.split("/")
        if rel in (MANIFEST, TUNE_MANIFEST) or rel.startswith("/") or "" in parts or ".." in parts:
            raise ValueError(f"bad path {rel!r}")
        size, digest = e["bytes"], e["sha256"]
        if type(size) is not int or not isinstance(digest, str):
            raise TypeError("bad entry")
        entries[rel] = FileEntry(size, digest)
    return Manifest(run_id, created, entries)


def foreign(
    folder: Path,
    manifest: Manifest,
    name: str = MANIFEST,
    ignore: Callable[[str], bool] | None = None,
) -> list[str]:
    """Return the entries of ``folder`` that are not as this run wrote them, with why.

    Folders are walked, not followed: a symbolic link is foreign wherever it points. A listed
    file that is missing is not foreign (nothing of the user's would be lost).

    Args:
        folder: the folder.
        manifest: what ikservo wrote there.
        name: the manifest's own file.
        ignore: entries (relative paths) that are ikservo's without a listing, and what is
            below them (a tuning folder's live study journal), or None.
    """
    out = []
    for top, dirs, files in os.walk(folder):
        if ignore is not None:
            dirs[:] = [d for d in dirs if not ignore(Path(top, d).relative_to(folder).as_posix())]
        for entry in sorted(dirs + files):
            path = Path(top, entry)
            rel = path.relative_to(folder).as_posix()
            if ignore is not None and ignore(rel):
                continue
            if path.is_symlink():
                out.append(f"{rel} (a symbolic link)")
            elif path.is_dir() or rel == name:
                continue
            elif rel not in manifest.files:
                out.append(rel)
            elif not path.is_file() or _changed(path, manifest.files[rel]):
                out.append(f"{rel} (changed since ikservo wrote it)")
    return out


def _changed(path: Path, entry: FileEntry) -> bool:
    return path.stat().st_size != entry.bytes or entry_of(path) != entry


def adopt(folder: Path, paths: list[Path], name: str = MANIFEST) -> bool:
    """Add files written later into a run folder (``ikservo report``'s PNGs) to its manifest.

    Paths outside ``folder`` are left out. Return False (and change nothing) when ``folder``
    has no manifest (the file ``name``); a later ``--out`` then refuses the folder, as it must.
    """
    try:
        manifest = read(folder, name)
    except ConfigError:
        return False
    if manifest is None:
        return False
    root = folder.resolve()
    added = {
        p.resolve().relative_to(root).as_posix(): entry_of(p)
        for p in paths
        if p.resolve().is_relative_to(root)
    }
    write(folder, Manifest(manifest.run_id, manifest.created_utc, manifest.files | added), name)
    return True
