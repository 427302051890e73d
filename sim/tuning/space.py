"""The search space of a tuning study, in the designer's coordinates, and its TOML file.

Two kinds of coordinates, per joint group (one parameter set shared by the group's joints):

- ``placement``: closed-loop bandwidth [Hz] and damping ratio ζ, mapped to kp, ki, kd by the pole
  placement of :func:`ikservo.controllers.placement.place_gains` on each joint's plant
  (:func:`ikservo.controllers.placement.joint_plants` at the first scenario's initial
  configuration);
- ``raw``: kp [N·m/rad], ki [N·m/(rad·s)] and kd [N·m·s/rad] themselves.

Besides the gains, every trial picks the derivative filter's time constant [s] (one for all
joints), the anti-windup mode and, when the file asks, the disturbance observer's bandwidth
(:mod:`ikservo.controllers.observer`). A space file (TOML) sets any of these; what it leaves out
takes the defaults below::

    coordinates = "placement"       # or "raw"
    bandwidth_hz = [5.0, 30.0]      # [Hz], log-uniform (placement); default from the default
                                    # design's bandwidth ([servo.design], 5 Hz) up
    damping = [0.4, 2.0]            # ζ, uniform (placement)
    kp = [10.0, 1e5]                # [N·m/rad], log-uniform (raw; ki, kd alike)
    filter_tau_s = [0.0, 0.002]     # [s], uniform; one number (or [x, x]) fixes it
    observer_hz = [0.0, 40.0]       # [Hz], uniform: the momentum observer's bandwidth, 0 off
                                    # (default: not searched, the scenarios' own servo)
    anti_windup = ["none", "clamp", "conditional", "back_calculation"]  # one name fixes it
    grid_points = 3                 # values per parameter for --sampler grid

    [groups.arm]                    # default: one group per joint, named after it
    joints = ["j1", "j2", "j3"]
    [groups.wrist]
    joints = ["j4", "j5", "j6"]
    bandwidth_hz = [2.0, 40.0]      # a group's own bounds replace the shared ones

The raw bounds default to the gains the pole placement gives at the bandwidth bounds (ζ: the
default design's, ``[servo.design]``) over the group's joints. The resolved space (every bound a
number, and the plants the placement uses) is what a study stores (:meth:`SearchSpace.as_dict`)
and compares when it is continued.
The file is read by :func:`ikservo.sim.tuning.space_file.load_space`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ikservo.controllers.gains import PIDGains
from ikservo.controllers.pid import AntiWindup
from ikservo.controllers.placement import JointPlant, place_gains
from ikservo.sim.scenario.schema import default_of
from ikservo.sim.scenario.tables import DesignSpec

if TYPE_CHECKING:
    import optuna

COORDINATES = ("placement", "raw")
GAIN_KEYS = {"placement": ("bandwidth_hz", "damping"), "raw": ("kp", "ki", "kd")}
LOG_SCALE = frozenset({"bandwidth_hz", "kp", "ki", "kd"})
DEFAULTS: dict[str, Any] = {
    "coordinates": "placement",
    # no softer than the default design: a joint the tuning scenarios barely move would drift
    # to gains no scenario checks (the margins' compliance constraint says the same)
    "bandwidth_hz": [default_of(DesignSpec, "bandwidth"), 30.0],
    "damping": [0.4, 2.0],
    "filter_tau_s": [0.0, 0.002],
    "anti_windup": [m.value for m in AntiWindup],
    "grid_points": 3,
}


@dataclass(frozen=True)
class Group:
    """Joints that share one parameter set.

    Attributes:
        name: the group's name (the prefix of its parameters: ``arm.bandwidth_hz``).
        joints: the joints' names.
        bounds: (low, high) of each of its parameters, by key (``bandwidth_hz``, ``kp``, …).
    """

    name: str
    joints: tuple[str, ...]
    bounds: dict[str, tuple[float, float]]


@dataclass(frozen=True)
class Candidate:
    """One trial's servo: the gains, the derivative filter and the anti-windup mode.

    Attributes:
        gains: per-joint gains, shape (n,) each.
        filter_tau: derivative filter time constant [s].
        anti_windup: one of :class:`ikservo.controllers.pid.AntiWindup`'s values.
        observer_hz: the disturbance observer's bandwidth [Hz] (0: none); None: the scenarios'
            own servo.
    """

    gains: PIDGains
    filter_tau: float
    anti_windup: str
    observer_hz: float | None = None


@dataclass(frozen=True)
class SearchSpace:
    """A resolved search space (see the module docstring).

    Attributes:
        coordinates: ``placement`` or ``raw``.
        groups: the joint groups, covering every joint once.
        filter_tau: (low, high) of the derivative filter [s]; low == high: fixed.
        anti_windup: the anti-windup modes to choose from; one: fixed.
        grid_points: values per continuous parameter for the grid sampler.
        plants: the joints' plants the placement maps through, in chain order.
        observer_hz: (low, high) of the observer's bandwidth [Hz]; None: not searched.
    """

    coordinates: str
    groups: tuple[Group, ...]
    filter_tau: tuple[float, float]
    anti_windup: tuple[str, ...]
    grid_points: int
    plants: tuple[JointPlant, ...]
    observer_hz: tuple[float, float] | None = None

    def as_dict(self) -> dict[str, Any]:
        """The space as JSON-ready data (what a study stores in its user attrs)."""
        return {
            "coordinates": self.coordinates,
            "groups": [
                {
                    "name": g.name,
                    "joints": list(g.joints),
                    **{k: list(v) for k, v in g.bounds.items()},
                }
                for g in self.groups
            ],
            "filter_tau_s": list(self.filter_tau),
            "anti_windup": list(self.anti_windup),
            "grid_points": self.grid_points,
            "plants": [
                {"joint": p.joint, "inertia": p.inertia, "damping": p.damping, "dt": p.dt}
                for p in self.plants
            ],
        } | ({} if self.observer_hz is None else {"observer_hz": list(self.observer_hz)})

    def distributions(self) -> dict[str, optuna.distributions.BaseDistribution]:
        """Optuna's distribution of every free parameter, by name."""
        from optuna.distributions import CategoricalDistribution, FloatDistribution

        out: dict[str, optuna.distributions.BaseDistribution] = {}
        for g in self.groups:
            for key, (low, high) in g.bounds.items():
                if low < high:
                    out[f"{g.name}.{key}"] = FloatDistribution(low, high, log=key in LOG_SCALE)
        if self.filter_tau[0] < self.filter_tau[1]:
            out["filter_tau_s"] = FloatDistribution(*self.filter_tau)
        if len(self.anti_windup) > 1:
            out["anti_windup"] = CategoricalDistribution(self.anti_windup)
        if self.observer_hz is not None and self.observer_hz[0] < self.observer_hz[1]:
            out["observer_hz"] = FloatDistribution(*self.observer_hz)
        return out

    def grid(self) -> dict[str, list[Any]]:
        """The grid sampler's values for every free parameter.

        ``grid_points`` values per continuous parameter (log-spaced on a log scale), every choice
        of a categorical one.
        """
        out: dict[str, list[Any]] = {}
        for name, d in self.distributions().items():
            if hasattr(d, "choices"):
                out[name] = list(d.choices)
            else:
                low, high, log = d.low, d.high, d.log  # type: ignore[attr-defined]
                space = np.geomspace if log else np.linspace
                out[name] = [float(v) for v in space(low, high, self.grid_points)]
        return out

    def candidate(self, params: dict[str, Any]) -> Candidate:
        """The servo a trial's parameters give (fixed parameters at their one value).

        Raises:
            ConfigError: the pole placement refuses the values (it names them).
        """
        names = [p.joint for p in self.plants]
        gains = np.zeros((3, len(names)))
        for g in self.groups:
            value = {k: params.get(f"{g.name}.{k}", low) for k, (low, _) in g.bounds.items()}
            for joint in g.joints:
                j = names.index(joint)
                if self.coordinates == "placement":
                    kp, ki, kd = place_gains(
                        self.plants[j], value["bandwidth_hz"], value["damping"]
                    )
                else:
                    kp, ki, kd = value["kp"], value["ki"], value["kd"]
                gains[:, j] = kp, ki, kd
        return Candidate(
            PIDGains(*gains),
            float(params.get("filter_tau_s", self.filter_tau[0])),
            str(params.get("anti_windup", self.anti_windup[0])),
            None
            if self.observer_hz is None
            else float(params.get("observer_hz", self.observer_hz[0])),
        )
