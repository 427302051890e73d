"""PID gain-tuning studies: Optuna over batched scenario runs, against the textbook baselines.

The front door is :func:`tune` (``ikservo tune``). Modules: :mod:`~ikservo.sim.tuning.space` (the
search space and its TOML file), :mod:`~ikservo.sim.tuning.objective` (weighted metrics),
:mod:`~ikservo.sim.tuning.evaluate` (batched simulation over the noise seeds),
:mod:`~ikservo.sim.tuning.margins` (the loops' margins: the constraints),
:mod:`~ikservo.sim.tuning.storage` (journal file or database), :mod:`~ikservo.sim.tuning.heartbeat`
(dead workers' trials), :mod:`~ikservo.sim.tuning.study` (setup), :mod:`~ikservo.sim.tuning.worker`
(the worker loop),
:mod:`~ikservo.sim.tuning.journal_check` (a damaged journal), :mod:`~ikservo.sim.tuning.processes`
(Ctrl-C and worker processes), :mod:`~ikservo.sim.tuning.baselines`,
:mod:`~ikservo.sim.tuning.summary`, :mod:`~ikservo.sim.tuning.folder` (the tuning folder's
rules, the run folders'), :mod:`~ikservo.sim.tuning.outputs`, :mod:`~ikservo.sim.tuning.recordings`,
:mod:`~ikservo.sim.tuning.plots` and
:mod:`~ikservo.sim.tuning.kept_warnings` (third-party warnings into ``warnings.log``);
:mod:`~ikservo.sim.tuning.settings` declares the options (and imports neither Optuna nor numpy:
``ikservo --help`` reads it). :func:`tune` is imported on first use, and with it Optuna.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ikservo.sim.tuning.api import TuneResult, tune

__all__ = ["TuneResult", "tune"]


def __getattr__(name: str) -> Any:
    """Import :mod:`~ikservo.sim.tuning.api` when :func:`tune` or its result is first used."""
    if name not in __all__:
        raise AttributeError(f"module 'ikservo.sim.tuning' has no attribute {name!r}")
    from ikservo.sim.tuning import api

    return getattr(api, name)
