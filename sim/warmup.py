"""Compile every numba kernel once, into numba's on-disk cache: ``python -m ikservo.sim.warmup``.

The kernels compile on their first call and are cached beside their sources; without this, the
first ``ikservo run`` after an install would wait 30-40 s in silence. ``make demo`` and
``make test`` run it right after installing (one line on stderr, then the time it took). It runs
each shipped scenario, each IK method on each shipped model, and a step of the reach env in each
mode, with the same argument types as the real uses, so that they find every kernel in the cache
(without the env's, its first step after an install waited 12 s).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def warm() -> float:
    """Compile (or load) every kernel; return the seconds it took."""
    import numpy as np

    from ikservo.ik import kinematics_many
    from ikservo.ik.chain import Chain
    from ikservo.ik.closed_form import puma
    from ikservo.ik.closed_form.dispatch import closed_form_solver
    from ikservo.ik.kinematics import fk
    from ikservo.ik.numerical.dls import solve_dls
    from ikservo.ik.numerical.newton import newton_body
    from ikservo.models.loader import available, keyframe_qpos, load
    from ikservo.sim.runs.api import run_scenario
    from ikservo.sim.scenario.scenario import shipped

    start = time.perf_counter()
    for name in sorted(shipped()):  # whole runs: a second each once compiled
        run_scenario(name, record=False)
    run_scenario("payload_step", seeds=2, record=False)  # a batch
    with tempfile.TemporaryDirectory() as folder:  # a recording (the 3D arm's link poses)
        run_scenario("circle", ["duration=1.5"], out=Path(folder) / "run")
    for name in available():
        model = load(name).model
        chain = Chain.from_model(model)
        q = keyframe_qpos(model)[chain.qpos_adr]
        T = fk(chain, q)
        solver = closed_form_solver(chain, "pose")
        if solver is not None:
            solver(T, q)
        solve_dls(chain, T, q)
        newton_body(chain, T, q + 1e-3)
    # the threaded kernels, which only large batches call: the metrics of many seeds (FK), and
    # batches of closed-form solves
    model = load("puma560").model
    chain = Chain.from_model(model)
    q = keyframe_qpos(model)[chain.qpos_adr]
    kinematics_many.fk_many(chain, np.tile(q, (kinematics_many.THREADED_FROM, 1)))
    poses = np.tile(fk(chain, q), (puma.THREADED_FROM, 1, 1))
    puma.PumaIK.from_chain(chain).solve_batch(poses)
    _warm_env()
    return time.perf_counter() - start


def _warm_env() -> None:
    """A step of the reach env in each action and IK mode, each task and arm, and a vector env."""
    import gymnasium as gym

    from ikservo.sim.env import FETCH_ID, POSE_ID, register
    from ikservo.sim.env.arms import ARMS
    from ikservo.sim.env.config import ACTION_MODES, IK_MODES

    register()  # FETCH_ID: v0's code, and no gymnasium notice that a newer version exists
    envs: list[gym.Env[Any, Any] | gym.vector.VectorEnv[Any, Any, Any]] = [
        gym.make(FETCH_ID, action_mode=mode) for mode in ACTION_MODES
    ]
    envs += [gym.make(FETCH_ID, ik_mode=mode) for mode in IK_MODES]
    envs += [gym.make(POSE_ID)] + [gym.make(FETCH_ID, model=model) for model in ARMS]
    envs.append(gym.make_vec(FETCH_ID, num_envs=2, vectorization_mode="vector_entry_point"))
    for env in envs:
        env.reset(seed=0)
        env.step(env.action_space.sample())
        env.close()


def main() -> None:
    """Warm the cache, saying so on stderr."""
    print("ikservo: compiling the numba kernels into the cache (once per install)...",
          file=sys.stderr, flush=True)  # fmt: skip
    seconds = warm()
    print(f"ikservo: kernels ready ({seconds:.0f} s)", file=sys.stderr)


if __name__ == "__main__":
    main()
