"""The model's visual geometry as static Arrow columns (no rerun import).

Each body's geoms become, per geom type, one archetype on ``/world/arm/<body>/<type>s`` with
the geom poses (relative to the body) as instance poses: MuJoCo's capsules and cylinders become
``Capsules3D`` and ``Cylinders3D``, boxes ``Boxes3D``, spheres and ellipsoids ``Ellipsoids3D``.
In one batch they cost one call; one ``rr.log`` per archetype costs ~0.6 ms.
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt
import pyarrow as pa

from ikservo.sim.recording.columns import Batch, fixed_size_lists, numbers, rgba_u32, xyzw, z_axis

Array = npt.NDArray[np.float64]
_GEOMS = {
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): ("capsules", "Capsules3D"),
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): ("cylinders", "Cylinders3D"),
    int(mujoco.mjtGeom.mjGEOM_BOX): ("boxes", "Boxes3D"),
    int(mujoco.mjtGeom.mjGEOM_SPHERE): ("ellipsoids", "Ellipsoids3D"),
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): ("ellipsoids", "Ellipsoids3D"),
}


def body_paths(model: mujoco.MjModel) -> list[str]:
    """The entity path of every body but the world, by body id − 1."""
    return [
        f"/world/arm/{mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f'body{b}'}"
        for b in range(1, model.nbody)
    ]


def add_geometry(batch: Batch, model: mujoco.MjModel) -> None:
    """Add every body's visual geoms to a static batch (the world body's own are left out).

    Each geom type's columns are built once for all bodies and sliced per body.
    """
    paths = body_paths(model)
    kinds = np.array([_GEOMS.get(int(t), ("", ""))[1] for t in model.geom_type])
    for name, archetype in dict.fromkeys(_GEOMS.values()):
        sel = np.flatnonzero((kinds == archetype) & (model.geom_bodyid > 0))
        sel = sel[np.argsort(model.geom_bodyid[sel], kind="stable")]
        if sel.size == 0:
            continue
        columns = _columns(archetype, model, sel)
        bodies, starts, counts = np.unique(
            model.geom_bodyid[sel], return_index=True, return_counts=True
        )
        for b, start, count in zip(bodies, starts, counts, strict=True):
            for component, kind, values in columns:
                piece = values.slice(int(start), int(count))
                batch.add(f"{paths[b - 1]}/{name}", archetype, component, kind, piece, int(count))


def _columns(
    archetype: str, model: mujoco.MjModel, sel: npt.NDArray[np.int64]
) -> list[tuple[str, str, pa.Array]]:
    """(component, component type, one instance per geom) of one archetype's geoms ``sel``."""
    size, pos, quat = model.geom_size[sel], model.geom_pos[sel], model.geom_quat[sel]
    out = []
    if archetype in ("Capsules3D", "Cylinders3D"):
        out.append(("lengths", "Length", numbers((2 * size[:, 1]).astype(np.float32))))
        out.append(("radii", "Radius", numbers(size[:, 0].astype(np.float32))))
    if archetype == "Capsules3D":  # Rerun's capsule starts at its origin and runs along +z
        start = pos - z_axis(quat) * size[:, 1:2]
        out.append(("translations", "Translation3D", fixed_size_lists(start.astype(np.float32))))
    else:
        out.append(("centers", "Translation3D", fixed_size_lists(pos.astype(np.float32))))
    if archetype in ("Boxes3D", "Ellipsoids3D"):
        spheres = model.geom_type[sel] == mujoco.mjtGeom.mjGEOM_SPHERE
        half = np.where(spheres[:, None], size[:, :1], size).astype(np.float32)
        out.append(("half_sizes", "HalfSize3D", fixed_size_lists(half)))
    rotations = fixed_size_lists(xyzw(quat).astype(np.float32))
    out.append(("quaternions", "RotationQuat", rotations))
    out.append(("colors", "Color", numbers(rgba_u32(model.geom_rgba[sel]))))
    return out
