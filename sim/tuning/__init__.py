"""PID gain-tuning studies: Optuna over batched scenario runs, against the textbook baselines.

The front door is :func:`tune` (``ikservo tune``). Modules: :mod:`~ikservo.sim.tuning.space` (the
search space and its TOML file), :mod:`~ikservo.sim.tuning.objective` (weighted metrics),
:mod:`~ikservo.sim.tuning.evaluate` (batched simulation), :mod:`~ikservo.sim.tuning.storage`
(journal file or database, heartbeat), :mod:`~ikservo.sim.tuning.study` (setup and the worker loop),
:mod:`~ikservo.sim.tuning.baselines`, :mod:`~ikservo.sim.tuning.summary`,
:mod:`~ikservo.sim.tuning.outputs` and :mod:`~ikservo.sim.tuning.plots`. Importing this package
imports Optuna.
"""

from ikservo.sim.tuning.api import TuneResult, tune

__all__ = ["TuneResult", "tune"]
