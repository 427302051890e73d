"""The gymnasium reach env on the project's closed loop: ``ikservo/PumaReach-v0``.

:func:`register` makes the env known to gymnasium; ``import ikservo`` calls it, so after that
import ``gymnasium.make("ikservo/PumaReach-v0")`` finds the env, and
``gymnasium.make("ikservo:ikservo/PumaReach-v0")`` works with no import of ours (gymnasium imports
``ikservo`` itself). The entry points are strings, so registering imports gymnasium alone, not the
env.

Modules: ``config`` (the keyword arguments), ``core`` (N simulations on one closed loop),
``goals`` (reachable goals), ``task`` (reward and info), ``reach`` (the env), ``vector`` (the
native vector env), ``rendering``, ``episode`` (Rerun recordings of episodes).
"""

from __future__ import annotations

ENV_ID = "ikservo/PumaReach-v0"  # defined here: registering imports no other module of sim.env
MAX_EPISODE_STEPS = 50  # 2 s at the default control_dt of 0.04 s


def register() -> None:
    """Register ``ikservo/PumaReach-v0`` (single and vector entry points) once."""
    import gymnasium

    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=ENV_ID,
        entry_point="ikservo.sim.env.reach:PumaReachEnv",
        vector_entry_point="ikservo.sim.env.vector:PumaReachVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )


__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "register"]
