"""MJCF models of the arms, the project's errors, and a loader that composes and compiles them.

The shipped MJCF files are package data: :func:`load` finds them whether ikservo is installed
editable or as a wheel. Composition (a tool, a payload, target markers) edits the model's
``mujoco.MjSpec`` in memory, so no XML is copied. Names are imported on first use: the errors are
needed everywhere, MuJoCo only where a model is loaded.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from ikservo._namespace import check_name

if TYPE_CHECKING:
    from ikservo.models.errors import ConfigError, IkservoError, UnknownNameError
    from ikservo.models.loader import (
        LoadedModel,
        available,
        compose,
        keyframe_qpos,
        load,
        model_path,
    )

check_name(__name__, "ikservo.models")
_WHERE = {
    **dict.fromkeys(("ConfigError", "IkservoError", "UnknownNameError"), "ikservo.models.errors"),
    **dict.fromkeys(
        ("LoadedModel", "available", "compose", "keyframe_qpos", "load", "model_path"),
        "ikservo.models.loader",
    ),
}


def __getattr__(name: str) -> Any:
    """Import on first use: the errors are needed everywhere, the loader (MuJoCo) is not."""
    if name not in _WHERE:
        raise AttributeError(f"module 'ikservo.models' has no attribute {name!r}")
    return getattr(import_module(_WHERE[name]), name)


__all__ = [
    "ConfigError",
    "IkservoError",
    "LoadedModel",
    "UnknownNameError",
    "available",
    "compose",
    "keyframe_qpos",
    "load",
    "model_path",
]
