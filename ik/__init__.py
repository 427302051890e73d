"""Kinematics read from a MuJoCo model: screw axes, forward kinematics, Jacobians and IK.

Conventions (Modern Robotics, Lynch & Park 2017):
- A twist is ordered (ω, v): angular part first, then linear. Spatial twists V_s and space
  Jacobians J_s are expressed in the world frame {s}; body twists V_b and J_b in the tool frame {b}.
- Poses are 4×4 homogeneous transforms named by their frames: ``T_world_ee`` maps tool-frame
  coordinates to world coordinates.
- Joint vectors ``q`` are (n,) in [rad] for hinges and [m] for slides.

``ik/`` never imports ``sim/``. Names are imported on first use.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from ikservo._namespace import check_name

if TYPE_CHECKING:
    from ikservo.ik.chain import Chain
    from ikservo.ik.kinematics import fk, fk_body, jacobian_body, jacobian_space, mujoco_jacobians

check_name(__name__, "ikservo.ik")
_WHERE = {
    "Chain": "ikservo.ik.chain",
    **dict.fromkeys(
        ("fk", "fk_body", "jacobian_body", "jacobian_space", "mujoco_jacobians"),
        "ikservo.ik.kinematics",
    ),
}


def __getattr__(name: str) -> Any:
    """Import on first use, so that ``import ikservo.ik.<module>`` loads its needs only."""
    if name not in _WHERE:
        raise AttributeError(f"module 'ikservo.ik' has no attribute {name!r}")
    return getattr(import_module(_WHERE[name]), name)


__all__ = ["Chain", "fk", "fk_body", "jacobian_body", "jacobian_space", "mujoco_jacobians"]
