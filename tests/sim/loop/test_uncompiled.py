"""The closed loop runs uncompiled too (IKSERVO_JIT=0: MuJoCo called through ctypes), to the
same results within rounding: the compiled kernels keep a reference that runs as Python."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from ikservo.sim.runs.api import run_scenario
from tests import REPO

OVERRIDES = ["duration=1.2", 'servo.observer.type="momentum"']  # every step of the tick
SCRIPT = """
import sys
import numpy as np
from ikservo.ik import _jit
from ikservo.sim.runs.api import run_scenario
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.planned import loop_spec
assert not _jit.COMPILED
run = run_scenario("circle", sys.argv[2:], seeds=2, record=False)
plan = run.data.plan
loop = ClosedLoop(loop_spec(plan), 1)
loop.reset(plan.q0)
for k in range(5):
    state = loop.step(tuple(x[k : k + 1].copy() for x in plan.setpoints))
assert "numba" not in sys.modules
np.savez(sys.argv[1], q=run.data.q, tau=run.data.servo.tau, step=state.q)
"""


def test_a_batch_and_steps_uncompiled_match_the_compiled_loop(tmp_path: Path) -> None:
    out = tmp_path / "uncompiled.npz"
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(out), *OVERRIDES],
        capture_output=True, text=True, env={**os.environ, "IKSERVO_JIT": "0"}, cwd=REPO,
        check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    uncompiled = np.load(out)
    compiled = run_scenario("circle", OVERRIDES, seeds=2, record=False)
    assert uncompiled["q"].shape == compiled.data.q.shape
    np.testing.assert_allclose(uncompiled["q"], compiled.data.q, rtol=0, atol=1e-8)
    np.testing.assert_allclose(uncompiled["tau"], compiled.data.servo.tau, rtol=1e-7, atol=1e-6)
    from ikservo.sim.loop.closed_loop import ClosedLoop
    from ikservo.sim.loop.planned import loop_spec

    plan = compiled.data.plan
    loop = ClosedLoop(loop_spec(plan), 1)
    loop.reset(plan.q0)
    for k in range(5):
        state = loop.step(tuple(x[k : k + 1].copy() for x in plan.setpoints))  # type: ignore[arg-type]
    np.testing.assert_allclose(uncompiled["step"], state.q, rtol=0, atol=1e-10)
