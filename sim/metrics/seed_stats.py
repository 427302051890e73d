"""Statistics of a figure across seeds: mean, std, min, max and a 95 % confidence interval.

With n seeds the interval of the mean is mean ± t(0.975, n − 1)·s/√n with the sample standard
deviation s (ddof = 1): Student's t, since n is small (2-10 seeds typically). The quantile comes
from ``scipy.special.stdtrit`` (scipy is installed with python-control), imported on the first
call: it costs about 0.15 s, which a one-seed run does not pay (``scipy.stats`` would cost 1.2 s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ikservo.sim.metrics.schema import FACTS, FIGURES, STATISTICS

CONFIDENCE = 0.95  # of the interval of the mean


def t_quantile(df: int, p: float) -> float:
    """The p-quantile of Student's t distribution with ``df`` ≥ 1 degrees of freedom."""
    from scipy.special import stdtrit  # type: ignore[import-untyped]

    return float(stdtrit(df, p))


def summarize(values: Sequence[Any]) -> dict[str, Any]:
    """Return the STATISTICS of one figure over seeds, each a float (or an int) or None.

    Args:
        values: the figure of each seed: numbers, or per-joint lists of equal length, shape
            (n_seeds,) or (n_seeds, n_joints); None for an undefined value (it makes every
            statistic of its column None: a mean of defined and undefined values is undefined).

    Returns:
        {mean, std, min, max, ci95_low, ci95_high}: floats (lists for per-joint values); None where
        a column has an undefined value, and std and the interval with a single seed. For counts
        (ints), min and max are ints, and so is the mean when every seed has the same count.
    """
    scalar = all(v is None or np.ndim(v) == 0 for v in values)
    rows = [[v] for v in values] if scalar else [list(v) for v in values]
    x = np.array([[np.nan if e is None else e for e in row] for row in rows], dtype=np.float64)
    n, low, high = x.shape[0], x.min(axis=0), x.max(axis=0)
    mean = np.where(low == high, low, x.mean(axis=0))  # equal values: their mean exactly
    std = np.sqrt(np.sum((x - mean) ** 2, axis=0) / (n - 1)) if n > 1 else np.full_like(low, np.nan)
    half = t_quantile(n - 1, 0.5 + CONFIDENCE / 2) * std / math.sqrt(n) if n > 1 else std
    columns = (mean, std, low, high, mean - half, mean + half)
    out: dict[str, list[Any]] = {
        key: [_json(v) for v in c] for key, c in zip(STATISTICS, columns, strict=True)
    }
    if all(type(e) is int for row in rows for e in row):  # counts: min, max, a common value
        lows, highs = [int(v) for v in low], [int(v) for v in high]
        out["min"], out["max"] = lows, highs
        pairs = zip(out["mean"], lows, highs, strict=True)
        out["mean"] = [lo if lo == hi else m for m, lo, hi in pairs]
    return {key: c[0] if scalar else c for key, c in out.items()}


def across_seeds(
    runs: Sequence[dict[str, Any]], prefix: str = ""
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Return (means, statistics) of the figures of several runs' metrics, at their own paths.

    ``means`` has the layout of a run's metrics: every figure (:data:`FIGURES`) replaced by its
    mean, every fact (:data:`FACTS`) as in the first run; ``statistics`` holds the figures'
    STATISTICS records and, inside lists of records, the facts that name each entry. Keys of
    other kinds (seed, timing) are left out of both.

    Args:
        runs: the metrics of each seed (the same scenario: the same keys and disturbances).
        prefix: the path of these records inside a run's metrics ("" at the top).
    """
    first = runs[0]
    means: dict[str, Any] = {}
    stats: dict[str, Any] = {}
    for key, value in first.items():
        path = prefix + key
        if path in FIGURES:
            stats[key] = summarize([r[key] for r in runs])
            means[key] = stats[key]["mean"]
        elif path in FACTS:
            means[key] = value
        elif isinstance(value, dict) and _holds(path + "."):
            means[key], inner = across_seeds([r[key] for r in runs], path + ".")
            if inner:
                stats[key] = inner
        elif isinstance(value, list) and _holds(path + "[]."):
            pairs = [
                across_seeds([r[key][k] for r in runs], path + "[].") for k in range(len(value))
            ]
            means[key] = [m for m, _ in pairs]
            stats[key] = [{**_facts(m, path + "[]."), **s} for m, s in pairs]
    return means, stats


def _holds(prefix: str) -> bool:
    """Whether the record at ``prefix`` holds figures or facts."""
    return any(f.startswith(prefix) for f in FIGURES | FACTS)


def _facts(record: dict[str, Any], prefix: str) -> dict[str, Any]:
    return {k: v for k, v in record.items() if prefix + k in FACTS}


def _json(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None
