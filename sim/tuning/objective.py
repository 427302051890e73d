"""What a tuning study minimises: weighted sums of scenario metrics, averaged over scenarios.

An objective is written as terms joined by ``+``, each ``[WEIGHT*]KEY``::

    1000*whole_run.ee_position_rms_m + 10*saturation_fraction + 0.01*feedback_torque_rate_rms

KEY is a figure of ``metrics.json`` (``python -m ikservo.sim.metrics.schema`` lists them; a
per-joint list counts as its mean over the joints, ``KEY[j2]`` or ``KEY[1]`` picks one joint, and
``disturbances[0].peak_m`` the first disturbance's figure), or one figure computed here for tuning:

- ``feedback_torque_rate_rms`` [1/s]: the RMS over the whole run and the joints of the rate of
  change of the feedback torque τ − τ_ff, each joint's as a fraction of its torque limit. It is
  the effort a gain set adds (noise amplified by high gains, chattering, hard transients); the
  feedforward, which is the same for every trial, is left out.

The default (:data:`DEFAULT`) is the EE position RMS over the whole run in mm, plus 10 per unit of
the mean saturated fraction of the ticks, plus 0.01 per unit of the feedback torque rate: 1 % of
the ticks saturated costs as much as 0.1 mm, and so does a rate of 10 /s. With two objectives the
study is multi-objective (a Pareto front); :data:`DEFAULT_PAIR` is tracking against effort. Each
objective's value is the mean over the tuning scenarios of its value in each, and in each
scenario the mean over the noise seeds (``--noise-seeds``, the same seeds for every trial).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ikservo.models.errors import ConfigError, IkservoError, UnknownNameError
from ikservo.sim.metrics.schema import FIELDS

Array = npt.NDArray[np.float64]
EFFORT = "feedback_torque_rate_rms"
DEFAULT = "1000*whole_run.ee_position_rms_m + 10*saturation_fraction + 0.01*" + EFFORT
DEFAULT_PAIR = ("1000*whole_run.ee_position_rms_m + 10*saturation_fraction", EFFORT)
FIGURES = tuple(sorted({f.path for f in FIELDS if f.kind == "figure"} | {EFFORT}))
PER_JOINT = frozenset(f.path for f in FIELDS if f.meaning.startswith("per joint"))
_TERM = re.compile(
    r"^\s*(?:(?P<w>[-+0-9.eE_]+)\s*\*\s*)?(?P<key>[A-Za-z_][\w.]*?(?:\[\d+\][\w.]*)?)"
    r"(?:\[(?P<joint>\w+)\])?\s*$"
)


@dataclass(frozen=True)
class Term:
    """One weighted figure.

    Attributes:
        weight: its factor (any finite number).
        key: the metrics path (``whole_run.ee_position_rms_m``, ``disturbances[0].peak_m``).
        joint: a joint's name or index for a per-joint figure; None: the mean over the joints.
    """

    weight: float
    key: str
    joint: str | None


@dataclass(frozen=True)
class Objective:
    """A weighted sum of figures, to be minimised.

    Attributes:
        text: as the user wrote it (normalised spacing).
        terms: its terms.
    """

    text: str
    terms: tuple[Term, ...]

    def value(self, metrics: dict[str, Any], effort: float) -> tuple[float, str]:
        """The objective for one simulation: (value, "") or (nan, why it is undefined).

        Args:
            metrics: the simulation's record from :func:`ikservo.sim.metrics.compute.compute`.
            effort: its :func:`feedback_torque_rate_rms` [1/s].
        """
        total = 0.0
        for t, x in zip(self.terms, self.figures(metrics, effort), strict=True):
            if not math.isfinite(x):
                return math.nan, f"{t.key} is undefined (null) in this run"
            total += t.weight * x
        return total, ""

    def figures(self, metrics: dict[str, Any], effort: float) -> list[float]:
        """Each term's figure, unweighted (NaN where undefined), in the terms' order."""
        out = []
        for t in self.terms:
            x = effort if t.key == EFFORT else _figure(metrics, t)
            out.append(math.nan if x is None else float(x))
        return out


def term_label(t: Term) -> str:
    """A term's figure as a column name: ``whole_run.ee_position_rms_m``, ``KEY[j2]``."""
    return t.key + (f"[{t.joint}]" if t.joint is not None else "")


def parse_objective(text: str, joints: Sequence[str] | None = None) -> Objective:
    """Parse ``[W*]KEY + [W*]KEY ...`` (see the module docstring).

    Args:
        text: the expression, as ``--objective`` gives it.
        joints: the arm's joint names: a term's ``[JOINT]`` must be one of them (or an index),
            on a per-joint figure; None: not checked.

    Raises:
        ConfigError: ``--objective 'TEXT': what is wrong``: a term that is not a weight times a
            figure, or an unknown joint (with the arm's joints).
        UnknownNameError: ``--objective 'TEXT': unknown figure …`` (with a did-you-mean).
    """
    try:
        return _parse(text, joints)
    except UnknownNameError as exc:  # the same kind, the option named first
        named = UnknownNameError(exc.kind, exc.name, exc.available)
        named.args = (f"--objective {text[:120]!r}: {exc}",)
        raise named from None
    except IkservoError as exc:
        raise ConfigError(f"--objective {text[:120]!r}: {exc}") from None


def _parse(text: str, joints: Sequence[str] | None) -> Objective:
    terms = []
    for part in text.split("+") if text.strip() else []:
        m = _TERM.match(part)
        if m is None:
            raise ConfigError(f"{part.strip()[:60]!r} is not [WEIGHT*]KEY")
        try:
            weight = float(m["w"]) if m["w"] else 1.0
        except ValueError:
            raise ConfigError(f"{m['w']!r} is not a number") from None
        if not math.isfinite(weight):
            raise ConfigError(f"weight {m['w']!r} must be finite")
        key, joint = m["key"], m["joint"]
        if re.sub(r"\[\d+\]", "[]", key) not in FIGURES:
            raise UnknownNameError("figure", key, FIGURES)
        if joint is not None and joints is not None:
            if key not in PER_JOINT:
                raise ConfigError(f"{key}[{joint}]: {key} is one number, not one per joint")
            if joint not in joints and not (joint.isdigit() and int(joint) < len(joints)):
                raise ConfigError(f"{key}[{joint}]: {UnknownNameError('joint', joint, joints)}")
        terms.append(Term(weight, key, joint))
    if not terms:
        raise ConfigError("empty; give [WEIGHT*]KEY terms joined by +")
    return Objective(" + ".join(_show(t) for t in terms), tuple(terms))


def _show(t: Term) -> str:
    return f"{t.weight:g}*{term_label(t)}"


def _figure(metrics: dict[str, Any], term: Term) -> float | None:
    node: Any = metrics
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", term.key):
        if part.startswith("["):
            i = int(part[1:-1])
            node = node[i] if isinstance(node, list) and i < len(node) else None
        else:
            node = node.get(part) if isinstance(node, dict) else None
        if node is None:
            return None
    if isinstance(node, list):
        if term.joint is None:
            values = [v for v in node if v is not None]
            return float(np.mean(values)) if len(values) == len(node) else None
        joints = list(metrics["joints"])
        index = joints.index(term.joint) if term.joint in joints else _index(term.joint, joints)
        node = node[index]
    return None if node is None else float(node)


def _index(joint: str, joints: list[str]) -> int:
    if joint.isdigit() and int(joint) < len(joints):
        return int(joint)
    raise UnknownNameError("joint", joint, joints)


def feedback_torque_rate_rms(tau: Array, ff: Array, limit: Array, dt: float) -> Array:
    """RMS rate of the feedback torque per simulation [1/s], as a fraction of each limit.

    Args:
        tau: applied torques, shape (N, K, n) [N·m] (NaN after a divergence: left out).
        ff: feedforward torques, shape (N, K, n) [N·m].
        limit: torque limits, shape (n,) [N·m] (inf: that joint is left out).
        dt: servo period [s].

    Returns:
        shape (N,).
    """
    scale = np.where(np.isfinite(limit), limit, np.inf)
    rate = np.diff(tau - ff, axis=1) / (scale * dt)
    with np.errstate(invalid="ignore"):
        out: Array = np.sqrt(np.nanmean(np.square(rate), axis=(1, 2)))
    return out
