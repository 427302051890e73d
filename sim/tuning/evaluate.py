"""Batched evaluation: many candidate servos on the tuning scenarios, one simulation batch each.

Each scenario is planned once (:func:`ikservo.sim.planning.plan.make_plan`) and its plan reused by
every batch. The whole batch is one batched simulation per scenario: gains, derivative filter and
anti-windup mode are set per simulation (``ClosedLoop.reset``; the compiled tick takes one
anti-windup mode per call, so the candidates are ordered by mode and each thread runs its block in
runs of one mode). The loops are kept between batches (one per scenario and batch size). Each
candidate runs once per noise seed, ``seed`` … ``seed + S − 1`` of the scenario: every candidate
of every batch meets the same sensor noise (common random numbers), and its value in a scenario
is the mean over those seeds (a scenario without sensor noise runs once: every seed would give
the same run). Beside the values, each outcome carries its terms' figures (the
mean over the seeds and scenarios) and its loops' stability margins
(:mod:`ikservo.sim.tuning.margins`).

A candidate fails, with its reason, when the linear prediction of a joint's loop (the discrete
model of :func:`ikservo.controllers.design.loop_model` at the first scenario's initial
configuration) is unstable — it is then not simulated — or when a simulation diverges, or when an
objective is undefined.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers.design import loop_model, sample_plant
from ikservo.controllers.observer import ObserverConfig
from ikservo.controllers.placement import JointPlant
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.planned import RunData, loop_spec, run
from ikservo.sim.planning.plan import Plan
from ikservo.sim.tuning.margins import MARGINS, loop_margins
from ikservo.sim.tuning.objective import Objective, feedback_torque_rate_rms, term_label
from ikservo.sim.tuning.space import Candidate

if TYPE_CHECKING:
    from ikservo.sim.metrics.compute import EETrack

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Outcome:
    """What one candidate scored.

    Attributes:
        values: each objective's mean over the scenarios (empty when it failed).
        per_scenario: each scenario's objective values, by scenario name.
        failure: why it failed ("" when it did not).
        terms: each term's figure (unweighted), the mean over the scenarios and seeds.
        margins: per joint, [gain margin dB, phase margin deg] of the linear loop (empty when
            it was predicted unstable).
    """

    values: tuple[float, ...]
    per_scenario: dict[str, list[float]] = field(default_factory=dict)
    failure: str = ""
    terms: dict[str, float] = field(default_factory=dict)
    margins: dict[str, list[float]] = field(default_factory=dict)

    def user_attrs(self) -> dict[str, Any]:
        """What a trial keeps of it: ``scenarios``, ``terms`` and ``margins`` (JSON-ready)."""
        return {"scenarios": self.per_scenario, "terms": self.terms, MARGINS: self.margins}

    def as_dict(self) -> dict[str, Any]:
        """All of it, JSON-ready (:meth:`from_dict` rebuilds it)."""
        return {"values": list(self.values), "failure": self.failure, **self.user_attrs()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Outcome:
        """Rebuild what :meth:`as_dict` gave."""
        return cls(
            tuple(data["values"]), data["scenarios"], data["failure"], data["terms"],
            data[MARGINS],
        )  # fmt: skip

    @classmethod
    def of_trial(cls, trial: Any) -> Outcome | None:
        """A complete trial's outcome as its worker told it (values, user attributes).

        None when the trial does not keep it all (one of a study made before its terms were kept).
        """
        a = trial.user_attrs
        if not {"scenarios", "terms", MARGINS} <= a.keys():
            return None
        return cls(tuple(trial.values), a["scenarios"], "", a["terms"], a[MARGINS])


class KeptRun(NamedTuple):
    """One scenario's batched simulation of a group of candidates, kept for recording.

    Attributes:
        sims: the candidates' indices, in the order of the simulations (each candidate once:
            its first noise seed's simulation).
        data: what the loop measured.
        ee: the end-effector track the metrics were computed from.
        metrics: per-simulation metrics.
    """

    sims: list[int]
    data: RunData
    ee: EETrack
    metrics: list[dict[str, Any]]


@dataclass(frozen=True)
class Batch:
    """A batch's outcomes, and (when kept) what each scenario's groups measured.

    Attributes:
        outcomes: one per candidate, in order.
        runs: per scenario name, its kept runs (only when asked: recordings need them).
        physics_steps: physics steps simulated for this batch.
    """

    outcomes: list[Outcome]
    runs: dict[str, list[KeptRun]]
    physics_steps: int


class Evaluator:
    """Scores candidate servos on planned scenarios.

    Args:
        plans: one per tuning scenario (scenario names must differ).
        objectives: what to compute for each candidate.
        plants: the joints' linear plants for the stability prediction.
        noise_seeds: simulations per candidate and scenario, one per noise seed.
    """

    def __init__(
        self,
        plans: Sequence[Plan],
        objectives: Sequence[Objective],
        plants: Sequence[JointPlant],
        noise_seeds: int = 1,
    ) -> None:
        """Keep the plans; loops are built on first use."""
        self.plans, self.objectives, self.plants = list(plans), list(objectives), list(plants)
        self.noise_seeds = noise_seeds
        self._zoh = [sample_plant(p) for p in plants]
        self._loops: dict[tuple[int, int, bool], ClosedLoop] = {}
        self._noisy: dict[int, bool] = {}

    def evaluate(self, candidates: Sequence[Candidate], keep: bool = False) -> Batch:
        """Score every candidate on every scenario (see the module docstring)."""
        from ikservo.sim.metrics import compute as metrics

        failures = [self.unstable(c) for c in candidates]
        margins = [
            {} if f else loop_margins(self.plants, c, self._zoh)
            for f, c in zip(failures, candidates, strict=True)
        ]
        values: list[dict[str, list[float]]] = [{} for _ in candidates]
        figures: list[list[list[float]]] = [[] for _ in candidates]  # per (scenario, seed)
        runs: dict[str, list[KeptRun]] = {}
        steps = 0
        alive = [i for i in range(len(candidates)) if not failures[i]]
        for s, plan in enumerate(self.plans):
            if not alive:
                break
            name, S = plan.scenario.name, self.seeds_of(s)
            data = self._run(s, plan, [candidates[i] for i in alive])
            steps += int(data.q.shape[0] * data.q.shape[1] * plan.timeline.rates.substeps)
            ee = metrics.ee_track(data)
            per_sim = metrics.compute(data, ee)
            effort = feedback_torque_rate_rms(
                data.servo.tau,
                data.servo.ff,
                plan.servo.torque_limit,
                plan.timeline.rates.servo_dt,
            )
            for a, i in enumerate(alive):
                scored = []
                for row in range(a * S, (a + 1) * S):
                    if data.diverged[row] >= 0:
                        failures[i] = failures[i] or f"{name}: {data.reasons[row]}"
                        break
                    m, e = per_sim[row], float(effort[row])
                    scored.append([o.value(m, e) for o in self.objectives])
                    figures[i].append([x for o in self.objectives for x in o.figures(m, e)])
                    for _, why in scored[-1]:
                        if why and not failures[i]:
                            failures[i] = f"{name}: {why}"
                if len(scored) == S:
                    values[i][name] = np.mean([[v for v, _ in r] for r in scored], 0).tolist()
            if keep:
                firsts = list(range(0, len(alive) * S, S))
                kept = [per_sim[r] for r in firsts]
                runs[name] = [KeptRun(alive, _rows(data, firsts), _ee_rows(ee, firsts), kept)]
        labels = [term_label(t) for o in self.objectives for t in o.terms]
        outcomes = []
        for i in range(len(candidates)):
            if failures[i]:
                outcomes.append(Outcome((), values[i], failures[i], margins=margins[i]))
                continue
            means = np.mean([values[i][p.scenario.name] for p in self.plans], axis=0)
            terms = dict(zip(labels, np.mean(figures[i], axis=0).tolist(), strict=True))
            outcomes.append(
                Outcome(tuple(float(v) for v in means), values[i], "", terms, margins[i])
            )
        return Batch(outcomes, runs, steps)

    def seeds_of(self, s: int) -> int:
        """Simulations per candidate on scenario ``s``: the noise seeds, 1 without noise."""
        if s not in self._noisy:
            self._noisy[s] = bool(loop_spec(self.plans[s]).noise)
        return self.noise_seeds if self._noisy[s] else 1

    def unstable(self, c: Candidate) -> str:
        """Why the linear prediction says the candidate's loop is unstable ("" if it is not)."""
        g = c.gains
        for j, (plant, zoh) in enumerate(zip(self.plants, self._zoh, strict=True)):
            ki = float(g.ki[j])
            loop = loop_model(
                plant, float(g.kp[j]), ki, float(g.kd[j]), c.filter_tau, c.observer_hz or 0.0, zoh
            )
            A = loop.A
            if ki == 0:  # the integral is then a constant: a mode at z = 1 that nothing excites
                A = np.delete(np.delete(A, 2, axis=0), 2, axis=1)
            radius = float(np.abs(np.linalg.eigvals(A)).max())
            if not radius < 1.0:
                return (
                    f"predicted unstable: joint {plant.joint} has a closed-loop pole at |z| = "
                    f"{radius:.4f} (linear model at the initial configuration)"
                )
        return ""

    def _run(self, s: int, plan: Plan, group: list[Candidate]) -> RunData:
        """One batched simulation of a plan, each simulation with its candidate's servo.

        Gains, filter, anti-windup mode and, when the space searches it, the observer's bandwidth
        (then every simulation runs with an observer, 0 Hz being off).
        """
        S = self.seeds_of(s)
        group = [c for c in group for _ in range(S)]  # each candidate once per noise seed
        searched = [c.observer_hz for c in group if c.observer_hz is not None]
        key = (s, len(group), bool(searched))
        loop = self._loops.get(key)
        if loop is None:
            spec = loop_spec(plan)
            if searched and not spec.observer.on:
                top = max(max(searched), 1.0)  # the spec's default; each simulation sets its own
                observer = ObserverConfig("momentum", top, spec.observer.limit)
                spec = dataclasses.replace(spec, nominal=plan.nominal, observer=observer)
            loop = self._loops[key] = ClosedLoop(spec, len(group))
        bandwidth = None
        if searched:
            own = plan.observer.bandwidth if plan.observer.on else 0.0
            bandwidth = np.array([own if c.observer_hz is None else c.observer_hz for c in group])
        kp, ki, kd = (np.stack([getattr(c.gains, k) for c in group]) for k in ("kp", "ki", "kd"))
        seeds = np.tile(plan.scenario.seed + np.arange(S), len(group) // S)
        return run(
            plan, len(group), gains=(kp, ki, kd),
            filter_tau=np.array([c.filter_tau for c in group]),
            anti_windup=[c.anti_windup for c in group],
            seeds=seeds, loop=loop, observer_bandwidth=bandwidth,
        )  # fmt: skip


def _rows(data: RunData, rows: list[int]) -> RunData:
    """The simulations ``rows`` of a run (for recording one simulation per candidate)."""
    return dataclasses.replace(
        data,
        q=data.q[rows],
        qd=data.qd[rows],
        servo=type(data.servo)(*(x[rows] for x in data.servo)),
        gains=type(data.gains)(*(x[rows] for x in data.gains)),
        diverged=data.diverged[rows],
        reasons=tuple(data.reasons[r] for r in rows),
        seeds=None if data.seeds is None else data.seeds[rows],
    )


def _ee_rows(ee: EETrack, rows: list[int]) -> EETrack:
    """The simulations ``rows`` of an end-effector track."""
    return dataclasses.replace(
        ee, T=ee.T[rows], position=ee.position[rows], rotation=ee.rotation[rows]
    )
