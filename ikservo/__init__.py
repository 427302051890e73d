"""ikservo: a simulation-in-the-loop arm controller, under one import name.

The repository's folders are this package's subpackages (``ikservo/`` holds links to them):
:mod:`ikservo.models` (MJCF files, loader, the project's errors), :mod:`ikservo.ik` (kinematics
and IK), :mod:`ikservo.controllers` (the PID servo, feedforward, gain design), :mod:`ikservo.sim`
(scenario runs, the closed loop, metrics, recording, tuning, the gym env, the CLI) and
:mod:`ikservo.scenarios` (the shipped scenario files). A user's own ``models/`` or ``sim/`` beside
a script is never confused with these.

Importing ``ikservo`` registers the gymnasium env ``ikservo/PumaReach-v0``, gymnasium's way: after
``import ikservo`` (or ``gymnasium.register_envs(ikservo)``)
``gymnasium.make("ikservo/PumaReach-v0")`` finds it, and
``gymnasium.make("ikservo:ikservo/PumaReach-v0")`` imports this package itself. The entry points are
strings, so registering imports gymnasium alone, not the env.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ikservo.sim.env import register as _register

if TYPE_CHECKING:
    from ikservo.sim.runs.api import RunResult, run_scenario
    from ikservo.sim.tuning import TuneResult, tune

__all__ = ["RunResult", "TuneResult", "run_scenario", "tune"]
__version__ = "0.1.0"


def _run_as_the_console_script() -> bool:
    """Whether this process is the ``ikservo`` console script (its ``__main__`` is that file)."""
    return Path(getattr(sys.modules.get("__main__"), "__file__", None) or "").name == "ikservo"


if not _run_as_the_console_script():
    _register()


def __getattr__(name: str) -> Any:
    """The front doors, imported on first use: :func:`run_scenario` and :func:`tune`."""
    if name not in __all__:
        raise AttributeError(f"module 'ikservo' has no attribute {name!r}")
    from ikservo import sim

    return getattr(sim, name)
