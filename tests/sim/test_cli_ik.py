"""``ikservo ik``: the JSON contract, every method, exit codes 0/1/2."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from ik.chain import Chain
from ik.kinematics import fk
from sim.cli import main
from sim.trajectory import rpy_pose

POSE = ["--pose", "0.4", "0.15", "0.3", "0", "90", "0"]


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict[str, Any]]:
    code = main(["ik", "puma560", *argv, "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_rpy_convention_is_rz_ry_rx() -> None:
    a, b, c = 0.3, -0.4, 1.1
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    np.testing.assert_allclose(rpy_pose(1, 2, 3, a, b, c)[:3, :3], Rz @ Ry @ Rx, atol=1e-15)


@pytest.mark.parametrize("method", ["analytic", "nr", "dls"])
def test_every_method_returns_an_exact_solution(
    capsys: pytest.CaptureFixture[str], puma_chain: Chain, method: str
) -> None:
    q0 = ["--q0", "47", "7", "-195", "47", "95", "6"]  # near the solution, for nr
    code, out = _run(capsys, *POSE, "--method", method, *q0, "--trace")
    assert code == 0
    assert set(out) == {"solutions", "dropped_outside_limits", "reason", "iterations"}
    (s,) = out["solutions"]
    assert set(s) == {"q", "branch", "position_error", "rotation_error"}
    T = fk(puma_chain, np.array(s["q"]))
    np.testing.assert_allclose(T[:3, 3], [0.4, 0.15, 0.3], atol=1e-10)
    assert s["position_error"] < 1e-10 and s["rotation_error"] < 1e-10
    if method != "analytic":
        assert out["iterations"] and set(out["iterations"][0]) == {"q", "omega_b_norm", "v_b_norm"}


def test_all_lists_every_closed_form_solution(capsys: pytest.CaptureFixture[str]) -> None:
    code, out = _run(capsys, *POSE, "--all")
    assert code == 0 and "iterations" not in out
    assert len(out["solutions"]) + out["dropped_outside_limits"] == 8


def test_matrix_and_radians_agree_with_pose(capsys: pytest.CaptureFixture[str]) -> None:
    T = rpy_pose(0.4, 0.15, 0.3, 0.0, np.pi / 2, 0.0)
    _, by_matrix = _run(capsys, "--matrix", *map(str, T.ravel()))
    _, by_rad = _run(capsys, "--pose", "0.4", "0.15", "0.3", "0", str(np.pi / 2), "0", "--rad")
    np.testing.assert_allclose(by_matrix["solutions"][0]["q"], by_rad["solutions"][0]["q"])


def test_unreachable_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    code, out = _run(capsys, "--pose", "3", "0", "0", "0", "0", "0")
    assert code == 1 and out["solutions"] == [] and out["reason"].startswith("outside")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["ik", "puma561", *POSE], "did you mean 'puma560'"),
        (["ik", "puma560", "--matrix", *["1"] * 16], "last row"),
        (["ik", "puma560", *POSE, "--q0", "1", "2"], "--q0"),
        (["ik", "planar_2r", *POSE, "--method", "analytic", "--q0", "1", "2", "3"], "--q0"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_argparse_errors_exit_2() -> None:
    with pytest.raises(SystemExit) as e:
        main(["ik", "puma560", "--pose", "1", "2"])
    assert e.value.code == 2


def test_planar_default_method_is_analytic(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["ik", "planar_2r", "--pose", "1", "1", "0", "0", "0", "90", "--all", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and [s["branch"] for s in out["solutions"]] == ["righty", "lefty"]
