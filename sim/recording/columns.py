"""Data conversions for the recording: quaternion orders and Arrow record batches of series.

Numpy, MuJoCo and pyarrow only (no rerun): Rerun takes these batches as they are.
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt
import pyarrow as pa

Array = npt.NDArray[np.float64]


def xyzw(quat_wxyz: Array) -> Array:
    """Reorder MuJoCo quaternions (..., 4) (w, x, y, z) to Rerun's (x, y, z, w)."""
    return np.asarray(quat_wxyz)[..., [1, 2, 3, 0]]


def rotate_by(quat_wxyz: Array, v: list[float]) -> Array:
    """Return v (3,) rotated by a MuJoCo quaternion (w, x, y, z)."""
    out = np.empty(3)
    mujoco.mju_rotVecQuat(
        out, np.asarray(v, dtype=np.float64), np.asarray(quat_wxyz, dtype=np.float64)
    )
    return out


def matrix_to_xyzw(R: Array) -> Array:
    """Rotation matrices (k, 3, 3) → unit quaternions (k, 4) in Rerun's (x, y, z, w) order."""
    tr = np.trace(R, axis1=1, axis2=2)
    q = np.empty((R.shape[0], 4))
    w = np.sqrt(np.maximum(1.0 + tr, 0.0)) / 2  # Shepperd: pick the largest of w, x, y, z
    q[:, 3] = w
    q[:, 0] = np.copysign(
        np.sqrt(np.maximum(1 + R[:, 0, 0] - R[:, 1, 1] - R[:, 2, 2], 0)) / 2,
        R[:, 2, 1] - R[:, 1, 2],
    )
    q[:, 1] = np.copysign(
        np.sqrt(np.maximum(1 - R[:, 0, 0] + R[:, 1, 1] - R[:, 2, 2], 0)) / 2,
        R[:, 0, 2] - R[:, 2, 0],
    )
    q[:, 2] = np.copysign(
        np.sqrt(np.maximum(1 - R[:, 0, 0] - R[:, 1, 1] + R[:, 2, 2], 0)) / 2,
        R[:, 1, 0] - R[:, 0, 1],
    )
    unit: Array = q / np.linalg.norm(q, axis=1, keepdims=True)
    return unit


def scalars_batch(
    t: Array, step: npt.NDArray[np.int64], columns: dict[str, Array]
) -> pa.RecordBatch:
    """An Arrow record batch of Scalars columns on the sim_time and step timelines.

    Rows of a column that are all NaN become nulls: that entity has no value at that time.
    """
    fields = [
        pa.field(
            "sim_time",
            pa.duration("ns"),
            metadata={"rerun:kind": "index", "rerun:index_name": "sim_time"},
        ),
        pa.field("step", pa.int64(), metadata={"rerun:kind": "index", "rerun:index_name": "step"}),
    ]
    arrays: list[pa.Array] = [
        pa.array(np.round(t * 1e9).astype(np.int64), type=pa.duration("ns")),
        pa.array(step.astype(np.int64)),
    ]
    for path, values in columns.items():
        k, w = values.shape
        offsets = pa.array(np.arange(0, k * w + 1, w, dtype=np.int32))
        empty = np.isnan(values).all(axis=1)
        mask = pa.array(empty) if empty.any() else None
        arr = pa.ListArray.from_arrays(offsets, pa.array(values.ravel()), mask=mask)
        fields.append(
            pa.field(
                f"{path}:Scalars:scalars",
                arr.type,
                metadata=_component(path, "Scalars", "scalars", "Scalar"),
            )
        )
        arrays.append(arr)
    return pa.RecordBatch.from_arrays(arrays, schema=pa.schema(fields))


def names_batch(names: dict[str, list[str]]) -> pa.RecordBatch:
    """A one-row static record batch of every series' SeriesLines names."""
    fields, arrays = [], []
    for path, labels in names.items():
        arr = pa.array([labels], type=pa.list_(pa.string()))
        fields.append(
            pa.field(
                f"{path}:SeriesLines:names",
                arr.type,
                metadata=_component(path, "SeriesLines", "names", "Name"),
            )
        )
        arrays.append(arr)
    return pa.RecordBatch.from_arrays(arrays, schema=pa.schema(fields))


def _component(path: str, archetype: str, field: str, kind: str) -> dict[str, str]:
    return {
        "rerun:kind": "data",
        "rerun:entity_path": path,
        "rerun:archetype": f"rerun.archetypes.{archetype}",
        "rerun:component": f"{archetype}:{field}",
        "rerun:component_type": f"rerun.components.{kind}",
    }
