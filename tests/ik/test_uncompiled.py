"""The kernels run uncompiled (IKSERVO_JIT=0, as ``ikservo ik`` runs them) to the same results."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from ikservo.sim.cli.main import main
from tests import REPO

CASES = [
    ["puma560", "--pose", "0.4", "0.15", "0.3", "0", "90", "0", "--all"],
    ["puma560", "--pose", "0.4", "0.15", "0.3", "0", "90", "0", "--method", "dls"],
    ["puma560", "--pose", "0.4", "0.15", "0.3", "0", "90", "0", "--method", "nr",
     "--q0", "47", "7", "-195", "47", "95", "6"],
    ["planar_2r", "--position", "1.2", "0.6", "0", "--all"],
    ["stanford", "--pose", "0.5", "0.3", "0.6", "0", "90", "0", "--all"],
    ["arm4dof", "--position", "0.2", "0.05", "0.1", "--approach", "45", "--all"],
]  # fmt: skip
SCRIPT = """
import json, sys
from ikservo.sim.cli.main import main
from ikservo.ik import _jit
assert not _jit.COMPILED and "numba" not in sys.modules
main(["ik", *json.loads(sys.argv[1]), "--json"])
"""


def test_every_closed_form_and_solver_gives_the_same_answer_uncompiled(
    capsys: pytest.CaptureFixture[str],
) -> None:
    env = {**os.environ, "IKSERVO_JIT": "0"}
    for argv in CASES:
        done = subprocess.run(
            [sys.executable, "-c", SCRIPT, json.dumps(argv)],
            capture_output=True, text=True, env=env, cwd=REPO, check=False,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        uncompiled = json.loads(done.stdout)
        assert main(["ik", *argv, "--json"]) == 0
        compiled = json.loads(capsys.readouterr().out)
        assert [s["branch"] for s in uncompiled["solutions"]] == [
            s["branch"] for s in compiled["solutions"]
        ], argv
        for a, b in zip(uncompiled["solutions"], compiled["solutions"], strict=True):
            np.testing.assert_allclose(a["q"], b["q"], rtol=0, atol=1e-12, err_msg=str(argv))
        assert uncompiled["reason"] == compiled["reason"]
