"""Reading Rerun recordings back without a viewer, through rerun's server and dataset API."""

from __future__ import annotations

import contextlib
import json
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import rerun as rr

from ikservo.models.errors import ConfigError, checked_path, shown_path

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Recorded:
    """What one recording file holds, read back without a viewer.

    Attributes:
        recording_id: the recording's id.
        metrics: the run's metrics as stored in ``meta/metrics``.
        scenario: the resolved scenario TOML.
        versions: the software versions it was written with.
        t: servo tick times [s], shape (K,).
        series: each time series by entity path, shape (K, columns).
        paths: the desired and actual tool paths, (m, 3) each [m].
        timeline: the run's rates and phase windows as stored in ``meta/timeline`` (empty in
            files written before it was stored).
    """

    recording_id: str
    metrics: dict[str, Any]
    scenario: str
    versions: str
    t: Array
    series: dict[str, Array]
    paths: dict[str, Array]
    timeline: dict[str, Any]


def _vertices(strip: Any) -> Array:
    """A line strip's vertices as an (m, 3) array [m]."""
    return np.array([list(p) for p in strip], dtype=np.float64).reshape(-1, 3)


RRD_MAGIC = b"RRF2"  # the first bytes of an .rrd file (Rerun 0.41)
# What ikservo writes and its readers need: per run, and per joint under /joints/<joint>/.
REQUIRED_SERIES = ("/ee/position_error", "/ee/orientation_error")
JOINT_SERIES = ("error", "torque", "torque_limits", "saturated", "gains/kp", "gains/ki", "gains/kd")


def read(path: Path) -> Recorded:
    """Read a ``.rrd`` file back through rerun's server and dataset API.

    Rerun's own log lines (a WARN for a damaged file) are silenced: the one line of the
    ConfigError says what is wrong.

    Raises:
        ConfigError: the file is missing, is not a Rerun recording, is damaged, or is not an
            ikservo recording.
    """
    path = checked_path(path)
    if not path.is_file():
        what = "not a file" if path.exists() else "no such recording"
        raise ConfigError(f"{shown_path(path)}: {what}")
    try:
        with path.open("rb") as f:
            head = f.read(len(RRD_MAGIC))
    except OSError as exc:
        raise ConfigError(f"{shown_path(path)}: cannot read ({exc.strerror or exc})") from None
    if head != RRD_MAGIC:
        what = "an empty file" if not head else "not a Rerun recording (.rrd)"
        raise ConfigError(f"{shown_path(path)}: {what}")
    with _quiet_stderr():
        try:
            recorded = _read(path)
        except ConfigError:
            raise
        except Exception as exc:  # rerun, pyarrow and pandas raise their own types
            reason = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
            raise ConfigError(f"{shown_path(path)}: a damaged recording ({reason})") from None
    return recorded


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Send file descriptor 2 to /dev/null meanwhile (Rerun's Rust logger writes there)."""
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def _read(path: Path) -> Recorded:
    server = rr.server.Server(host="127.0.0.1", port=0, datasets={"run": [str(path)]})
    client = server.client()  # keep it: the dataset's queries need it alive
    dataset = client.get_dataset("run")
    static = dataset.filter_contents(["/meta/**", "/world/desired_path"])
    meta = static.reader(index=None).to_pandas()
    if meta.empty or "/meta/metrics:TextDocument:text" not in meta:
        raise ConfigError(
            f"{shown_path(path)}: not an ikservo recording, or a damaged one (no meta/metrics)"
        )
    row = meta.iloc[0]

    def text(entity: str) -> str:
        return str(row[f"/meta/{entity}:TextDocument:text"][0])

    paths = {"desired_path": _vertices(row["/world/desired_path:LineStrips3D:strips"][0])}
    # the actual path grows along the run: one strip per 3D-arm tick, each starting where the
    # previous one ended
    trail = dataset.filter_contents(["/world/actual_path"]).reader(index="step").to_pandas()
    strips = trail.sort_values("step")["/world/actual_path:LineStrips3D:strips"].dropna()
    pieces = [_vertices(s[0])[k > 0 :] for k, s in enumerate(strips)]
    paths["actual_path"] = np.concatenate(pieces) if pieces else np.zeros((0, 3))
    series_paths = ["/ee/**", "/joints/**", "/ik/**"]
    frame = dataset.filter_contents(series_paths).reader(index="sim_time").to_pandas()
    frame = frame.sort_values("step")
    t = np.asarray(frame["sim_time"].dt.total_seconds(), dtype=np.float64)
    series = {}
    for column in frame.columns:
        if column.endswith(":Scalars:scalars"):
            values = frame[column].to_list()
            width = max((len(v) for v in values if v is not None), default=0)
            arr = np.full((len(values), width), np.nan)
            for k, v in enumerate(values):
                if v is not None and len(v) == width:
                    arr[k] = v
            series[column.split(":", 1)[0]] = arr
    _check_complete(path, series)
    return Recorded(
        str(row["rerun_segment_id"]),
        json.loads(text("metrics")),
        text("scenario"),
        text("versions"),
        t,
        series,
        paths,
        json.loads(text("timeline")) if "/meta/timeline:TextDocument:text" in row else {},
    )


def _check_complete(path: Path, series: dict[str, Array]) -> None:
    """Refuse a recording that lacks a series ikservo writes (a cut or damaged file)."""
    joints = {p.split("/")[2] for p in series if p.startswith("/joints/")}
    wanted = [*REQUIRED_SERIES, *(f"/joints/{j}/{s}" for j in sorted(joints) for s in JOINT_SERIES)]
    missing = [p for p in wanted if p not in series or series[p].shape[1] == 0]
    if not joints or missing:
        gap = missing[0] if missing else "/joints/*"
        raise ConfigError(f"{shown_path(path)}: an incomplete or damaged recording (no {gap})")
