"""Scenario runs: schema, trajectories, control loop, metrics, recording, CLI and gym env.

The front door from Python is :func:`run_scenario` (module :mod:`ikservo.sim.runs.api`): one call
from a scenario name or file to its metrics, data and files, as ``ikservo run`` uses it. Gain
tuning is :func:`tune` (module :mod:`ikservo.sim.tuning`). Names are imported on first use, so
that ``ikservo --help`` loads none of the simulation and ``import ikservo.sim`` none of Optuna.

Subpackages, in the order the data flows: ``scenario`` (the schema, files, edits, the budget),
``planning`` (trajectory, timeline, setpoints, the plan), ``loop`` (the closed loop and its
compiled tick), ``metrics``, ``runs`` (the front door, run folders, the recording process),
``recording`` (Rerun: the only package that imports it), ``tuning``, ``env`` (the reach env) and
``cli`` (the console script: no other module imports it).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from ikservo._namespace import check_name

if TYPE_CHECKING:
    from ikservo.sim.runs.api import RunResult, run_scenario
    from ikservo.sim.tuning import TuneResult, tune

check_name(__name__, "ikservo.sim")
__all__ = ["RunResult", "TuneResult", "run_scenario", "tune"]
_WHERE = {
    "RunResult": "ikservo.sim.runs.api",
    "run_scenario": "ikservo.sim.runs.api",
    "TuneResult": "ikservo.sim.tuning",
    "tune": "ikservo.sim.tuning",
}


def __getattr__(name: str) -> Any:
    """Import a name's module when the name is first used."""
    if name not in _WHERE:
        raise AttributeError(f"module 'ikservo.sim' has no attribute {name!r}")
    return getattr(import_module(_WHERE[name]), name)
