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

from sim.recording.columns import Batch, numbers, rgba_u32, xyzw, z_axis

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
    """Add every body's visual geoms to a static batch (the world body's own are left out)."""
    for b, path in enumerate(body_paths(model), start=1):
        ids = np.flatnonzero(model.geom_bodyid == b)
        for name, archetype in dict.fromkeys(_GEOMS.values()):
            sel = [g for g in ids if _GEOMS.get(int(model.geom_type[g]), ("", ""))[1] == archetype]
            if sel:
                _add(batch, f"{path}/{name}", archetype, model, np.asarray(sel))


def _add(
    batch: Batch, path: str, archetype: str, model: mujoco.MjModel, sel: npt.NDArray[np.int64]
) -> None:
    size, pos, quat = model.geom_size[sel], model.geom_pos[sel], model.geom_quat[sel]
    n = sel.size
    if archetype in ("Capsules3D", "Cylinders3D"):
        lengths = numbers((2 * size[:, 1]).astype(np.float32))
        batch.add(path, archetype, "lengths", "Length", lengths, n)
        batch.add(path, archetype, "radii", "Radius", numbers(size[:, 0].astype(np.float32)), n)
    if archetype == "Capsules3D":  # Rerun's capsule starts at its origin and runs along +z
        axis = z_axis(quat)
        batch.vectors(path, archetype, "translations", "Translation3D", pos - axis * size[:, 1:2])
    else:
        batch.vectors(path, archetype, "centers", "Translation3D", pos)
    if archetype in ("Boxes3D", "Ellipsoids3D"):
        spheres = model.geom_type[sel] == mujoco.mjtGeom.mjGEOM_SPHERE
        half = np.where(spheres[:, None], size[:, :1], size)
        batch.vectors(path, archetype, "half_sizes", "HalfSize3D", half)
    batch.vectors(path, archetype, "quaternions", "RotationQuat", xyzw(quat))
    batch.add(path, archetype, "colors", "Color", numbers(rgba_u32(model.geom_rgba[sel])), n)
