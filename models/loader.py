"""Find, compose and compile the arm models.

A model is named by its file stem (``"puma560"``, ``"planar_2r"``) or given as a path to any MJCF
file. :func:`compose` attaches a tool and a payload at the ``ee`` site and adds mocap target markers
with MuJoCo's own model editing (``mujoco.MjSpec``; dm_control.mjcf did this before and its import
cost 0.2 s per command, for the same compiled model); :func:`load` compiles the result into a
``mujoco.MjModel``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.models.errors import (
    ConfigError,
    UnknownNameError,
    checked_path,
    read_bytes,
    shown_path,
)

# Rendering picks an OpenGL backend when first used; headless machines have EGL, not a display.
os.environ.setdefault("MUJOCO_GL", "egl")

EE_SITE = "ee"
PAYLOAD_RADIUS = 0.04  # [m] visual and inertial radius of the payload sphere
# [kg] the mass of a payload body that is there to be changed at run time (a payload dropped on,
# the env's random payloads): present in the model, too light to matter until it is set
PAYLOAD_PLACEHOLDER_KG = 1e-9


@dataclass(frozen=True, eq=False)
class LoadedModel:
    """A compiled model and the model specification it was compiled from.

    Attributes:
        name: the model's name (file stem).
        model: the compiled MuJoCo model.
        spec: the composed specification, for inspection (``mujoco.MjSpec``).
    """

    name: str
    model: mujoco.MjModel
    spec: mujoco.MjSpec

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickle the model exactly and the specification as its MJCF text.

        An MjSpec does not pickle; its text holds the numbers as MuJoCo writes them (6
        significant digits), so only the model is exact after a round trip.
        """
        return (_unpickled, (self.name, self.model, self.spec.to_xml()))


def _unpickled(name: str, model: mujoco.MjModel, xml: str) -> LoadedModel:
    return LoadedModel(name, model, mujoco.MjSpec.from_string(xml))


def available() -> tuple[str, ...]:
    """Return the names of the shipped models, sorted."""
    files = resources.files("ikservo.models").iterdir()
    return tuple(sorted(Path(f.name).stem for f in files if f.name.endswith(".xml")))


def model_path(name: str) -> Path:
    """Return the MJCF file of a shipped model name, or of a path to an existing ``.xml`` file.

    Raises:
        ConfigError: a path that cannot be one, or an ``.xml`` path that is not a file.
        UnknownNameError: neither a shipped model nor an ``.xml`` path.
    """
    if name in available():
        return Path(str(resources.files("ikservo.models").joinpath(f"{name}.xml")))
    if name.endswith(".xml"):
        path = checked_path(name, "model")
        if not path.is_file():
            raise ConfigError(f"model {shown_path(name)}: no such file")
        return path
    raise UnknownNameError("model", name, available())


def check_mjcf(path: Path) -> None:
    """Check that a file is an MJCF model that reads nothing outside its own folder.

    The folder of the model (the workspace) bounds every file it names: ``<include file>``
    (checked in turn), asset files (meshes, textures, height fields, skins) and the compiler's
    ``meshdir``/``texturedir``/``assetdir``. DTDs and entities, which MJCF never needs and which
    could read any file, are refused.

    Raises:
        ConfigError: not XML, not MJCF, or a file named outside the workspace.
    """
    _check_mjcf(path, path.resolve().parent, root=True)


def _check_mjcf(path: Path, workspace: Path, root: bool) -> None:
    data = read_bytes(path)
    where = shown_path(path)
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise ConfigError(f"{where}: MJCF has no DTD or entities (<!DOCTYPE>/<!ENTITY>)")
    try:
        tree = ElementTree.fromstring(data)
    except ElementTree.ParseError as exc:
        line, column = exc.position
        raise ConfigError(f"{where}: not XML (line {line}, column {column + 1})") from None
    if tree.tag != "mujoco":
        kind = "an MJCF model" if root else "an MJCF include"
        raise ConfigError(f"{where}: not {kind} (root element <{tree.tag}>, expected <mujoco>)")
    folder = path.resolve().parent
    dirs = {a: folder / v for c in tree.iter("compiler") for a, v in c.attrib.items()
            if a in ("meshdir", "texturedir", "assetdir")}  # fmt: skip
    for d in dirs.values():
        _inside(d, workspace, where)
    for element in tree.iter():
        name = element.get("file")
        if name is None:
            continue
        base = {"mesh": "meshdir", "skin": "meshdir", "texture": "texturedir", "hfield": "assetdir"}
        target = dirs.get(base.get(element.tag, ""), dirs.get("assetdir", folder)) / name
        if element.tag == "include":
            target = folder / name
        _inside(target, workspace, where)
        if element.tag == "include":
            _check_mjcf(target, workspace, root=False)


def _inside(target: Path, workspace: Path, where: str) -> None:
    resolved = target.resolve()
    if not resolved.is_relative_to(workspace):
        raise ConfigError(
            f"{where}: names {shown_path(target)}, outside the model's folder "
            f"{shown_path(workspace)}"
        )


def bare_model(name: str) -> mujoco.MjModel:
    """Compile a model's MJCF file as it is (no tool, payload or markers), for quick facts.

    Raises:
        ConfigError: as :func:`check_mjcf`, or a model MuJoCo cannot compile.
        UnknownNameError: the model does not exist.
    """
    path = model_path(name)
    check_mjcf(path)
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise ConfigError(
            f"model {shown_path(name)}: MuJoCo cannot compile it: {_first_line(exc)}"
        ) from None


def compose(
    name: str,
    *,
    tool_length: float = 0.0,
    tool_mass_kg: float = 0.0,
    payload_kg: float = 0.0,
    targets: int = 0,
) -> mujoco.MjSpec:
    """Build the specification of a model with a tool, a payload and target markers.

    Args:
        name: shipped model name or path to an MJCF file with a site ``ee``.
        tool_length: length [m] of a straight tool along the flange's z axis. The ``ee`` site moves
            to the tool tip (so kinematics read from the model include the tool) and a site
            ``flange`` marks where it was.
        tool_mass_kg: mass [kg] of the tool, a uniform rod; 0 for a massless tool.
        payload_kg: mass [kg] of a solid sphere (radius 4 cm) centred on the ``ee`` site, in a body
            named ``payload`` whose ``body_mass`` can be changed at run time; 0 for none.
        targets: number of mocap target markers ``target0``, ``target1``, ... (a body and a
            site each), for showing desired poses.

    Returns:
        The ``mujoco.MjSpec``.

    Raises:
        ConfigError: a negative length, mass or count; a file that is not a valid MJCF model or
            that names files outside its folder (:func:`check_mjcf`); no ``ee`` site.
        UnknownNameError: the model does not exist.
    """
    for field, value in (("tool_length", tool_length), ("tool_mass_kg", tool_mass_kg)):
        if not np.isfinite(value) or value < 0:
            raise ConfigError(f"{field} must be a finite number >= 0, got {value}")
    if not np.isfinite(payload_kg) or payload_kg < 0:
        raise ConfigError(f"payload_kg must be a finite number >= 0, got {payload_kg}")
    if targets < 0:
        raise ConfigError(f"targets must be >= 0, got {targets}")

    path = model_path(name)
    check_mjcf(path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:  # MuJoCo's parser errors
        raise ConfigError(
            f"{shown_path(path)}: not a valid MJCF model: {_first_line(exc)}"
        ) from None
    ee = spec.site(EE_SITE)
    if ee is None:
        raise ConfigError(f"model {name!r} has no site {EE_SITE!r} (the tool frame)")
    flange_body = ee.parent
    if tool_length > 0:
        _attach_tool(flange_body, ee, tool_length, tool_mass_kg)
    if payload_kg > 0:
        body = flange_body.add_body(name="payload", pos=ee.pos, quat=ee.quat)
        _set_inertial(body, payload_kg, [0.0, 0.0, 0.0], [payload_inertia(payload_kg)] * 3)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[PAYLOAD_RADIUS, 0, 0],
                      rgba=[0.8, 0.3, 0.2, 1])  # fmt: skip
    for i in range(targets):
        body = spec.worldbody.add_body(name=f"target{i}", mocap=True)
        body.add_site(name=f"target{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                      size=[0.015, 0.005, 0.005], rgba=[0.1, 0.9, 0.3, 0.5])  # fmt: skip
        for axis, rgba in (([0.06, 0, 0], [1, 0, 0, 0.6]), ([0, 0.06, 0], [0, 1, 0, 0.6]),
                           ([0, 0, 0.06], [0, 0, 1, 0.6])):  # fmt: skip
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, *axis],
                          size=[0.004, 0, 0], rgba=rgba)  # fmt: skip
    return spec


def _set_inertial(body: Any, mass: float, pos: list[float], inertia: list[float]) -> None:
    """Give a body an explicit inertial: mass [kg] at pos [m], principal inertia [kg·m²]."""
    body.mass, body.ipos, body.inertia = mass, pos, inertia
    body.explicitinertial = True


def _attach_tool(flange_body: Any, ee: Any, length: float, mass: float) -> None:
    """Add a straight tool along the ee site's z axis and move the ee site to its tip."""
    pos = np.asarray(ee.pos, dtype=float)
    quat = np.asarray(ee.quat, dtype=float)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat / np.linalg.norm(quat))
    tip = pos + length * R.reshape(3, 3)[:, 2]
    flange_body.add_site(name="flange", pos=pos, quat=quat, size=[0.008, 0.005, 0.005])
    tool = flange_body.add_body(name="tool", pos=pos, quat=quat)
    tool.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, fromto=[0, 0, 0, 0, 0, length],
                  size=[0.008, 0, 0], rgba=[0.6, 0.6, 0.2, 1])  # fmt: skip
    if mass > 0:
        transverse = mass * length**2 / 12
        _set_inertial(tool, mass, [0.0, 0.0, length / 2], [transverse, transverse, 1e-6 * mass])
    ee.pos = tip


def payload_inertia(mass_kg: float) -> float:
    """The payload's principal inertia [kg·m²]: a solid sphere of PAYLOAD_RADIUS and this mass."""
    return 0.4 * mass_kg * PAYLOAD_RADIUS**2


def load(
    name: str,
    *,
    tool_length: float = 0.0,
    tool_mass_kg: float = 0.0,
    payload_kg: float = 0.0,
    targets: int = 0,
) -> LoadedModel:
    """Compose a model (see :func:`compose`, same arguments) and compile it.

    Returns:
        The compiled model with its MJCF tree.
    """
    spec = compose(
        name,
        tool_length=tool_length,
        tool_mass_kg=tool_mass_kg,
        payload_kg=payload_kg,
        targets=targets,
    )
    try:
        model = spec.compile()
    except ValueError as exc:  # MuJoCo's compiler errors
        raise ConfigError(
            f"model {shown_path(name)}: MuJoCo cannot compile it: {_first_line(exc)}"
        ) from None
    return LoadedModel(name=Path(name).stem, model=model, spec=spec)


def _first_line(exc: BaseException, limit: int = 200) -> str:
    """An exception's message as one line (MuJoCo's span several)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def keyframe_qpos(model: mujoco.MjModel, key: str = "home") -> npt.NDArray[np.float64]:
    """Return a copy of the qpos of a named keyframe, shape (nq,) [rad or m].

    Raises:
        UnknownNameError: the model has no such keyframe.
    """
    key_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, key)
    if key_id < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_KEY, i) for i in range(model.nkey)]
        raise UnknownNameError("keyframe", key, [n for n in names if n])
    return np.array(model.key_qpos[key_id], dtype=np.float64)
