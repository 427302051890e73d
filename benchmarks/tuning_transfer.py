"""The README's tuning table: a study at several study seeds, and a scenario nobody tuned on.

For each study seed, ``ikservo tune disturbance_pulse --trials 48 --batch 16 --holdout
payload_step --seed S`` (the default objective, noise seeds and margins), then its tuned servo and
the two baselines (pole placement at the default design, the manual procedure) are scored on
``figure_eight_payload`` — a figure-eight at about 1.25 m/s with a 3 kg payload the controller's
model does not know and sensor noise, a scenario no study tunes on — with the same objective and
noise seeds, and so on three more shipped scenarios of the arm that no study here tunes on
(:data:`OTHERS`). The table gives each figure's mean ± standard deviation over the study seeds (the
baselines do not depend on the study seed: their spread is 0), and the EE position RMS [mm] and
the mean saturated fraction [%] on the unseen scenario (the objective's terms, mean over the
noise seeds).

Run: ``.venv/bin/python benchmarks/tuning_transfer.py`` (``--seeds 0 1 2 3``: other study seeds;
under a minute for the three seeds on 2 cores).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])  # benchmarks/ik.py would shadow ik

from ikservo import sim
from ikservo.controllers.gains import PIDGains
from ikservo.controllers.placement import joint_plants
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import load_scenario
from ikservo.sim.tuning.evaluate import Evaluator
from ikservo.sim.tuning.objective import parse_objective
from ikservo.sim.tuning.space import Candidate

STUDY = {"scenarios": ["disturbance_pulse"], "trials": 48, "batch": 16, "holdout": "payload_step"}
UNSEEN = "figure_eight_payload"
OTHERS = ["figure_eight", "circle", "wrist_singularity"]  # shipped, of the arm, not tuned on
NAMES = {"tuned": "tuned", "pole_placement": "pole placement", "manual": "manual"}
EE, SAT, EFFORT = "whole_run.ee_position_rms_m", "saturation_fraction", "feedback_torque_rate_rms"


def one_seed(seed: int, folder: Path) -> dict[str, dict[str, float]]:
    """One study; by candidate: training, held-out and unseen objective, unseen EE RMS and sat."""
    result = sim.tune(**STUDY, seed=seed, out=folder, say=lambda s: None)  # type: ignore[arg-type]
    rows = result.summary["candidates"]
    objectives = [parse_objective(t) for t in result.summary["objectives"]]
    plan = make_plan(load_scenario(UNSEEN))
    first = make_plan(load_scenario(STUDY["scenarios"][0]))  # type: ignore[index]
    plants = joint_plants(first.nominal, first.chain, first.q0, first.timeline.rates.servo_dt)
    cands = [
        Candidate(PIDGains(**r["gains"]), r["filter_tau_s"], r["anti_windup"], r.get("observer_hz"))
        for r in rows.values()
    ]
    seeds = result.summary["noise_seeds"]
    unseen = Evaluator([plan], objectives, plants, seeds).evaluate(cands).outcomes
    others = [
        Evaluator([make_plan(load_scenario(o))], objectives, plants, seeds).evaluate(cands).outcomes
        for o in OTHERS
    ]
    out = {}
    for i, (name, r) in enumerate(rows.items()):
        o = unseen[i]
        out[name] = {
            "training": r["objective"][0],
            "holdout": r["holdout"][0] if r["holdout"] else float("nan"),
            "unseen": o.values[0] if o.values else float("nan"),
            "ee_mm": o.terms.get(EE, float("nan")) * 1e3,
            "sat_pct": o.terms.get(SAT, float("nan")) * 100,
            "effort": o.terms.get(EFFORT, float("nan")),
        } | {
            other: (outs[i].values or [float("nan")])[0]
            for other, outs in zip(OTHERS, others, strict=True)
        }
    return out


def _cell(values: list[float]) -> str:
    mean = statistics.fmean(values)
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{mean:.4g} ± {std:.2g}"


def main() -> None:
    """Print the table (markdown)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    seeds = p.parse_args().seeds
    with tempfile.TemporaryDirectory() as tmp:
        runs = [one_seed(s, Path(tmp, f"s{s}")) for s in seeds]
    rows = [
        ("training: disturbance_pulse (objective)", "training"),
        ("held out: payload_step (objective)", "holdout"),
        (f"not tuned on: {UNSEEN} (objective)", "unseen"),
        (f"… {UNSEEN}: EE position RMS [mm]", "ee_mm"),
        (f"… {UNSEEN}: saturated ticks, mean over joints [%]", "sat_pct"),
        (f"… {UNSEEN}: feedback torque rate RMS [1/s]", "effort"),
        *((f"not tuned on: {o} (objective)", o) for o in OTHERS),
    ]
    print(f"study seeds {', '.join(map(str, seeds))}: mean ± std over them")
    print("| | " + " | ".join(NAMES.values()) + " |")
    print("|---|" + "---|" * len(NAMES))
    for label, key in rows:
        cells = [_cell([r[n][key] for r in runs]) for n in NAMES]
        print(f"| {label} | " + " | ".join(cells) + " |")
    for key in ["unseen", *OTHERS]:
        worse = [s for s, r in zip(seeds, runs, strict=True)
                 if not r["tuned"][key] <= r["pole_placement"][key]]  # fmt: skip
        name = UNSEEN if key == "unseen" else key
        print(f"study seeds whose tuned servo is worse than pole placement on {name}: "
              f"{worse or 'none'}")  # fmt: skip


if __name__ == "__main__":
    main()
