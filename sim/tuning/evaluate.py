"""Batched evaluation: many candidate servos on the tuning scenarios, one simulation batch each.

Each scenario is planned once (:func:`ikservo.sim.planning.plan.make_plan`) and its plan reused by
every batch. The whole batch is one batched simulation per scenario: gains, derivative filter and
anti-windup mode are set per simulation (``ClosedLoop.reset``; the compiled tick takes one
anti-windup mode per call, so the candidates are ordered by mode and each thread runs its block in
runs of one mode). The loops are kept between batches (one per scenario and batch size). Every
simulation of a scenario uses the scenario's seed, so all candidates meet the same sensor noise.

A candidate fails, with its reason, when the linear prediction of a joint's loop (the discrete
model of :func:`ikservo.controllers.design.loops` at the first scenario's initial configuration) is
unstable — it is then not simulated — or when a simulation diverges, or when an objective is
undefined.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import numpy.typing as npt

from ikservo.controllers.observer import ObserverConfig
from ikservo.controllers.placement import JointPlant
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.planned import RunData, loop_spec, run
from ikservo.sim.planning.plan import Plan
from ikservo.sim.tuning.objective import Objective, feedback_torque_rate_rms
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
    """

    values: tuple[float, ...]
    per_scenario: dict[str, list[float]] = field(default_factory=dict)
    failure: str = ""


class KeptRun(NamedTuple):
    """One scenario's batched simulation of a group of candidates, kept for recording.

    Attributes:
        sims: the candidates' indices, in the order of the simulations.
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
    """

    def __init__(
        self, plans: Sequence[Plan], objectives: Sequence[Objective], plants: Sequence[JointPlant]
    ) -> None:
        """Keep the plans; loops are built on first use."""
        self.plans, self.objectives, self.plants = list(plans), list(objectives), list(plants)
        self._plant_models = [_sampled(p) for p in plants]
        self._loops: dict[tuple[int, int, bool], ClosedLoop] = {}

    def evaluate(self, candidates: Sequence[Candidate], keep: bool = False) -> Batch:
        """Score every candidate on every scenario (see the module docstring)."""
        from ikservo.sim.metrics import compute as metrics

        failures = [self.unstable(c) for c in candidates]
        values: list[dict[str, list[float]]] = [{} for _ in candidates]
        runs: dict[str, list[KeptRun]] = {}
        steps = 0
        alive = [i for i in range(len(candidates)) if not failures[i]]
        for s, plan in enumerate(self.plans):
            if not alive:
                break
            name = plan.scenario.name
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
            for row, (i, m) in enumerate(zip(alive, per_sim, strict=True)):
                if data.diverged[row] >= 0:
                    failures[i] = failures[i] or f"{name}: {data.reasons[row]}"
                    continue
                scored = [o.value(m, float(effort[row])) for o in self.objectives]
                for _, why in scored:
                    if why and not failures[i]:
                        failures[i] = f"{name}: {why}"
                values[i][name] = [v for v, _ in scored]
            if keep:
                runs[name] = [KeptRun(alive, data, ee, per_sim)]
        outcomes = []
        for i in range(len(candidates)):
            if failures[i]:
                outcomes.append(Outcome((), values[i], failures[i]))
                continue
            means = np.mean([values[i][p.scenario.name] for p in self.plans], axis=0)
            outcomes.append(Outcome(tuple(float(v) for v in means), values[i]))
        return Batch(outcomes, runs, steps)

    def unstable(self, c: Candidate) -> str:
        """Why the linear prediction says the candidate's loop is unstable ("" if it is not)."""
        from ikservo.controllers.design import loops

        for j, (name, Ad, Bd, dt) in enumerate(self._plant_models):
            ki = c.gains.ki[j]
            A = _closed_loop(Ad, Bd, dt, c.gains.kp[j], ki, c.gains.kd[j], c.filter_tau)
            if c.observer_hz:  # the loop with the observer (design.loops' T: one more state)
                g = c.gains
                _, T, _ = loops(self.plants[j], g.kp[j], ki, g.kd[j], c.filter_tau, c.observer_hz)
                A = np.asarray(T.A)
            if ki == 0:  # the integral is then a constant: a mode at z = 1 that nothing excites
                A = np.delete(np.delete(A, 2, axis=0), 2, axis=1)
            radius = float(np.abs(np.linalg.eigvals(A)).max())
            if not radius < 1.0:
                return (
                    f"predicted unstable: joint {name} has a closed-loop pole at |z| = "
                    f"{radius:.4f} (linear model at the initial configuration)"
                )
        return ""

    def _run(self, s: int, plan: Plan, group: list[Candidate]) -> RunData:
        """One batched simulation of a plan, each simulation with its candidate's servo.

        Gains, filter, anti-windup mode and, when the space searches it, the observer's bandwidth
        (then every simulation runs with an observer, 0 Hz being off).
        """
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
        return run(
            plan, len(group), gains=(kp, ki, kd),
            filter_tau=np.array([c.filter_tau for c in group]),
            anti_windup=[c.anti_windup for c in group],
            seeds=np.full(len(group), plan.scenario.seed), loop=loop,
            observer_bandwidth=bandwidth,
        )  # fmt: skip


def _sampled(plant: JointPlant) -> tuple[str, Array, Array, float]:
    """The plant's zero-order-hold model (Ad, Bd) at its period, as controllers.design builds it."""
    from ikservo.controllers.design import loops

    L, _, _ = loops(plant, 0.0, 0.0, 0.0)
    A_L, B_L = np.asarray(L.A), np.asarray(L.B)
    return plant.joint, A_L[:2, :2].copy(), B_L[:2].copy(), plant.dt


def _closed_loop(
    Ad: Array, Bd: Array, dt: float, kp: float, ki: float, kd: float, filter_tau: float
) -> Array:
    """The closed loop's state matrix (plant y, ẏ; servo I, D), as :func:`controllers.design.loops`.

    A test checks it against that function's setpoint loop T.
    """
    alpha = dt / (filter_tau + dt)
    k_e = kp + ki * dt
    K_x = np.array([[-k_e, -alpha * kd]])
    K_s = np.array([[1.0, 1.0 - alpha]])
    A_s = np.array([[1.0, 0.0], [0.0, 1.0 - alpha]])
    B_s = np.array([[-ki * dt, 0.0], [0.0, -alpha * kd]])
    return np.block([[Ad + Bd @ K_x, Bd @ K_s], [B_s, A_s]])
