"""Per-call cost of the chain's FK and Jacobians next to MuJoCo's, measured in the same run.

Baseline: ``mj_kinematics`` + ``mj_comPos`` + ``mj_jacSite`` on the same model (what MuJoCo needs to
produce a site pose and Jacobian). Ratios > 1 mean slower than the baseline.

Run: ``.venv/bin/python benchmarks/kinematics.py``
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

# Run as a script, this folder comes first on sys.path and benchmarks/ik.py would shadow the ik
# package: put the repository root there instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])
from benchmarks._timing import per_call_seconds
from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk, fk_kernel, jacobian_body, jacobian_space, mujoco_jacobians
from ikservo.models.loader import load


def measure(name: str) -> None:
    """Print the table for one model."""
    model = load(name).model
    chain = Chain.from_model(model)
    data = mujoco.MjData(model)
    q = np.random.default_rng(0).uniform(-1, 1, chain.n)
    data.qpos[chain.qpos_adr] = q
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    def mujoco_pose_and_jacobian() -> None:
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, jacr, chain.site_id)

    def mujoco_converted() -> None:
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco_jacobians(model, data, chain)

    cases: list[tuple[str, Callable[[], object]]] = [
        ("mj_kinematics + mj_comPos + mj_jacSite (baseline)", mujoco_pose_and_jacobian),
        ("  the same, converted to (T, J_s, J_b) in numpy", mujoco_converted),
        ("chain fk (PoE, space form)", lambda: fk(chain, q)),
        ("  its compiled kernel alone", lambda: fk_kernel(chain.S_space, chain.M, q)),
        ("chain jacobian_space", lambda: jacobian_space(chain, q)),
        ("chain jacobian_body", lambda: jacobian_body(chain, q)),
    ]
    times = [(label, per_call_seconds(fn)) for label, fn in cases]
    base = times[0][1]
    print(f"{name} ({chain.n} joints)")
    print(f"  {'':52} {'per call [us]':>14} {'x baseline':>11}")
    for label, seconds in times:
        print(f"  {label:52} {seconds * 1e6:14.2f} {seconds / base:11.2f}")


if __name__ == "__main__":
    for model_name in ("puma560", "planar_2r"):
        measure(model_name)
