"""Reading Rerun recordings back without a viewer, through rerun's server and dataset API."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import rerun as rr

from models.errors import ConfigError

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
    """

    recording_id: str
    metrics: dict[str, Any]
    scenario: str
    versions: str
    t: Array
    series: dict[str, Array]
    paths: dict[str, Array]


def read(path: Path) -> Recorded:
    """Read a ``.rrd`` file back through rerun's server and dataset API.

    Raises:
        ConfigError: the file is missing or is not an ikservo recording.
    """
    if not path.is_file():
        raise ConfigError(f"{path}: no such recording")
    try:
        server = rr.server.Server(host="127.0.0.1", port=0, datasets={"run": [str(path)]})
    except Exception as exc:  # rerun raises its own error types for unreadable files
        raise ConfigError(f"{path}: not a Rerun recording ({exc})") from None
    client = server.client()  # keep it: the dataset's queries need it alive
    dataset = client.get_dataset("run")
    static = dataset.filter_contents(["/meta/**", "/world/desired_path", "/world/actual_path"])
    meta = static.reader(index=None).to_pandas()
    if meta.empty or "/meta/metrics:TextDocument:text" not in meta:
        raise ConfigError(f"{path}: not an ikservo recording (no meta/metrics)")
    row = meta.iloc[0]

    def text(entity: str) -> str:
        return str(row[f"/meta/{entity}:TextDocument:text"][0])

    paths = {
        name: np.array(
            [list(p) for p in row[f"/world/{name}:LineStrips3D:strips"][0]], dtype=np.float64
        )
        for name in ("desired_path", "actual_path")
    }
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
    return Recorded(
        str(row["rerun_segment_id"]),
        json.loads(text("metrics")),
        text("scenario"),
        text("versions"),
        t,
        series,
        paths,
    )
