"""The gymnasium reach envs on the project's closed loop: ``ikservo/PumaReach-v0`` and its kin.

:func:`register` makes the envs known to gymnasium; ``import ikservo`` calls it, so after that
import ``gymnasium.make("ikservo/PumaReach-v0")`` finds the env, and
``gymnasium.make("ikservo:ikservo/PumaReach-v0")`` works with no import of ours (gymnasium imports
``ikservo`` itself). The entry points are strings, so registering imports gymnasium alone, not the
env.

The ids (:data:`REGISTERED`: one code, the registration's keyword arguments set what differs; a
change of results is a new version, gymnasium's rule):

- ``ikservo/PumaReach-v0``: position goals, the configuration's defaults (1 cm threshold), so
  scripts written for it reproduce;
- ``ikservo/PumaReach-v1``: the same task at FetchReach's threshold (5 cm), comparable with it;
- ``ikservo/PumaPoseReach-v0``: position and orientation goals (``task="pose"``), 5 cm.

Modules: ``config`` (the keyword arguments), ``arms`` (the arms the env runs on), ``core`` (N
simulations on one closed loop), ``observation`` (what the agent sees), ``goals`` (reachable
goals), ``pose`` (orientation goals), ``options`` (reset's goal and start), ``task`` (reward,
success and info), ``inputs`` (what callers pass, checked), ``reach`` (the env), ``vector`` (the
native vector env), ``rendering``, ``episode`` (Rerun recordings of episodes), ``summary`` (the
README's tables of ids and arms).
"""

from __future__ import annotations

from typing import Any

ENV_ID = "ikservo/PumaReach-v0"  # defined here: registering imports no other module of sim.env
FETCH_ID = "ikservo/PumaReach-v1"
POSE_ID = "ikservo/PumaPoseReach-v0"
MAX_EPISODE_STEPS = 50  # 2 s at the default control_dt of 0.04 s
FETCH_DISTANCE_THRESHOLD = 0.05  # [m] gymnasium-robotics' FetchReach (distance_threshold)
REGISTERED: dict[str, dict[str, Any]] = {  # id → the keyword arguments it registers
    ENV_ID: {},
    FETCH_ID: {"distance_threshold": FETCH_DISTANCE_THRESHOLD},
    POSE_ID: {"task": "pose", "distance_threshold": FETCH_DISTANCE_THRESHOLD},
}


def register() -> None:
    """Register every id of :data:`REGISTERED` (single and vector entry points) once."""
    import gymnasium

    for env_id, kwargs in REGISTERED.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="ikservo.sim.env.reach:PumaReachEnv",
            vector_entry_point="ikservo.sim.env.vector:PumaReachVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs=dict(kwargs),
        )


__all__ = [
    "ENV_ID", "FETCH_DISTANCE_THRESHOLD", "FETCH_ID", "MAX_EPISODE_STEPS", "POSE_ID",
    "REGISTERED", "register",
]  # fmt: skip
