"""The two baselines a tuned servo is compared with, on the same objective and scenarios.

- ``pole_placement``: :func:`ikservo.controllers.placement.place_all` at the scenario schema's
  default design (``[servo.design]``'s bandwidth and damping), on the first tuning scenario's
  plants;
- ``manual``: the textbook procedure :func:`ikservo.controllers.step_test.manual_tuning` run on each
  joint in turn (raise kp until the step reaches the target, then kd until it is still, then ki
  until the steady-state error is gone), the other joints held by the pole-placement gains, from the
  first scenario's initial configuration. A joint keeps the gains of its last trial that met a
  stage's goal (a stage that never meets it adds nothing: ki = 0 when the integral only made it
  worse).

Both keep the first scenario's own anti-windup mode and derivative filter. Computed once, when
the study is created, and stored with it (``ikservo tune … --trials 0`` computes and writes them
without tuning); kept between studies of the same arm by :mod:`~.baseline_cache`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ikservo.controllers.gains import PIDGains
from ikservo.controllers.placement import JointPlant, place_all
from ikservo.controllers.step_test import TuningTrial, manual_tuning_joints
from ikservo.sim.planning.plan import Plan
from ikservo.sim.scenario.scenario import DesignSpec
from ikservo.sim.tuning.space import Candidate


@dataclass(frozen=True)
class Baselines:
    """The baselines' servos, and the manual procedure's trials.

    Attributes:
        candidates: by name (``pole_placement``, ``manual``).
        manual_trials: every trial of the manual procedure, by joint.
    """

    candidates: dict[str, Candidate]
    manual_trials: dict[str, list[dict[str, Any]]]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready data, as the study stores it."""
        return {
            "candidates": {k: _candidate_dict(c) for k, c in self.candidates.items()},
            "manual_trials": self.manual_trials,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Baselines:
        """Rebuild what :meth:`as_dict` stored."""
        candidates = {
            k: Candidate(
                PIDGains(c["kp"], c["ki"], c["kd"]),
                c["filter_tau_s"],
                c["anti_windup"],
                c.get("observer_hz"),
            )
            for k, c in data["candidates"].items()
        }
        return cls(candidates, data["manual_trials"])


def _candidate_dict(c: Candidate) -> dict[str, Any]:
    g = c.gains
    return {
        "kp": g.kp.tolist(),
        "ki": g.ki.tolist(),
        "kd": g.kd.tolist(),
        "filter_tau_s": c.filter_tau,
        "anti_windup": c.anti_windup,
    }


def compute_baselines(plan: Plan, plants: list[JointPlant]) -> Baselines:
    """Design both baselines for the plan's arm (about 1.8 s for the PUMA: the manual steps)."""
    design = DesignSpec()
    placed = place_all(plants, design.bandwidth, design.damping)
    tau, mode = plan.servo.filter_tau, plan.servo.anti_windup.value
    chain, model = plan.chain, plan.nominal
    gains = np.stack([placed.kp, placed.ki, placed.kd])
    trials: dict[str, list[dict[str, Any]]] = {}
    every = manual_tuning_joints(model, chain, placed, list(chain.joint_names), q0=plan.q0)
    for j, joint in enumerate(chain.joint_names):
        tried = every[joint]  # each joint's procedure on its own, simulated in lockstep
        trials[joint] = [_trial_dict(t) for t in tried]
        accepted = [t for t in tried if t.accepted]
        kp, ki, kd = (accepted[-1].kp, accepted[-1].ki, accepted[-1].kd) if accepted else (0, 0, 0)
        gains[:, j] = kp, ki, kd
    return Baselines(
        {
            "pole_placement": Candidate(placed, tau, mode),
            "manual": Candidate(PIDGains(*gains), tau, mode),
        },
        trials,
    )


def _trial_dict(t: TuningTrial) -> dict[str, Any]:
    r = t.response
    return {
        "stage": t.stage,
        "kp": t.kp,
        "ki": t.ki,
        "kd": t.kd,
        "accepted": t.accepted,
        "peak": r.peak,
        "overshoot_pct": r.overshoot,
        "settling_time_s": r.settling_time,
        "steady_state_error_rad": r.steady_state_error,
    }
