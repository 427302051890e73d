"""``ikservo ik``: the JSON contract, every method and target kind, exit codes 0/1/2."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.kinematics import fk
from ikservo.models.loader import load
from ikservo.sim.cli.main import main
from ikservo.sim.planning.trajectory import rpy_pose

POSE = ["--pose", "0.4", "0.15", "0.3", "0", "90", "0"]


def _run(
    capsys: pytest.CaptureFixture[str], *argv: str, model: str = "puma560"
) -> tuple[int, dict[str, Any]]:
    code = main(["ik", model, *argv, "--json"])
    return code, json.loads(capsys.readouterr().out)


def _numbers(a: np.ndarray) -> list[str]:
    return [repr(float(v)) for v in a.ravel()]


# Modern Robotics Example 6.1 typed as printed: the target is rounded (1.7e-5 from reachable)
BOOK = ["--pose", "0.366", "1.366", "0", "0", "0", "120", "--method", "nr", "--q0", "0", "30"]
BOOK_THETA_DEG = [(0.00, 30.00), (34.23, 79.18), (29.98, 90.22), (30.00, 90.00)]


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
    code, out = _run(capsys, "--position", "1", "1", "0", "--all", model="planar_2r")
    assert code == 0 and [s["branch"] for s in out["solutions"]] == ["righty", "lefty"]
    assert all(s["rotation_error"] is None for s in out["solutions"])  # not a target
    # as a pose, only the branch with that orientation (θ1 + θ2 = 90°) reaches it
    code, out = _run(capsys, "--pose", "1", "1", "0", "0", "0", "90", "--all", model="planar_2r")
    assert code == 0 and [s["branch"] for s in out["solutions"]] == ["righty"]


@pytest.mark.parametrize("method", ["analytic", "nr", "dls"])
def test_a_pose_a_planar_arm_cannot_take_fails_with_the_reason(
    capsys: pytest.CaptureFixture[str], method: str
) -> None:
    # issue 11: exit 0, "1 solution(s); inside the workspace", 1.0 m position error
    argv = ["--pose", "1", "0.8", "1", "0", "0", "0", "--method", method, "--q0", "30", "60"]
    code, out = _run(capsys, *argv, model="planar_2r")
    assert code == 1 and out["solutions"] == []
    assert "1 m" in out["reason"] or "closest" in out["reason"]
    code, out = _run(capsys, "--pose", "1", "0.8", "0", "0", "0", "0", model="planar_2r")
    assert code == 1 and "cannot take this orientation" in out["reason"]
    assert "--position X Y Z" in out["reason"]  # its position alone is reachable


@pytest.mark.parametrize("method", ["analytic", "nr", "dls"])
def test_position_target_on_the_puma(
    capsys: pytest.CaptureFixture[str], puma_chain: Chain, method: str
) -> None:
    q0 = ["--q0", "47", "7", "-195", "47", "95", "6"]
    code, out = _run(capsys, "--position", "0.4", "0.15", "0.3", "--method", method, *q0)
    assert code == 0, out["reason"]
    (s,) = out["solutions"]
    np.testing.assert_allclose(fk(puma_chain, np.array(s["q"]))[:3, 3], [0.4, 0.15, 0.3], atol=1e-9)
    assert s["rotation_error"] is None


def test_position_is_exclusive_with_pose_and_matrix() -> None:
    with pytest.raises(SystemExit) as e:
        main(["ik", "puma560", *POSE, "--position", "1", "2", "3"])
    assert e.value.code == 2


def test_book_example_stops_at_iterate_3_with_the_book_tolerances(
    capsys: pytest.CaptureFixture[str], planar_chain: Chain
) -> None:
    eps = ["--eps-omega", "0.001", "--eps-v", "1e-4"]
    code, out = _run(capsys, *BOOK, *eps, "--trace", model="planar_2r")
    assert code == 0 and out["reason"] == "converged"
    thetas = [np.rad2deg(it["q"]) for it in out["iterations"]]
    np.testing.assert_allclose(thetas, BOOK_THETA_DEG, atol=0.006)
    assert main(["ik", "planar_2r", *BOOK, *eps, "--trace"]) == 0  # the table, for people
    table = capsys.readouterr().out
    assert "iter   3: q = (29.9995, 90.0015) deg  p = (0.366, 1.366, 0.000) m" in table
    assert "iter   4" not in table


def test_book_example_at_the_strict_default_says_how_far_it_is(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out = _run(capsys, *BOOK, model="planar_2r")
    assert code == 1 and "closest reachable pose: 1.7e-05 m, 1.7e-05 rad away" in out["reason"]
    assert "not converged after 50" not in out["reason"]


def test_dls_takes_the_same_tolerances(capsys: pytest.CaptureFixture[str]) -> None:
    dls = [*BOOK[:7], "--method", "dls", "--q0", "0", "30"]
    code, out = _run(capsys, *dls, model="planar_2r")
    assert code == 1 and "closest pose found" in out["reason"]
    code, out = _run(capsys, *dls, "--eps-omega", "0.001", "--eps-v", "1e-4", model="planar_2r")
    assert code == 0 and out["solutions"][0]["position_error"] < 1e-4


def test_nr_solution_outside_the_limits_is_wrapped_back(
    capsys: pytest.CaptureFixture[str], puma_chain: Chain
) -> None:
    q_true = np.array([0.3, 0.5, -2.5, 0.2, 0.6, -0.4])
    T = fk(puma_chain, q_true)
    q0 = q_true + np.array([0.01, 0.01, 0.01, 2 * np.pi, 0.01, 0.01])  # j4 outside its range
    argv = ["--matrix", *_numbers(T), "--method", "nr", "--rad", "--q0", *_numbers(q0)]
    code, out = _run(capsys, *argv)
    assert code == 0
    np.testing.assert_allclose(out["solutions"][0]["q"], q_true, atol=1e-9)


def test_nr_solution_with_no_representative_inside_the_limits_fails(
    capsys: pytest.CaptureFixture[str], puma_chain: Chain
) -> None:
    q_true = np.array([0.3, 0.5, 1.5, 0.2, 0.6, -0.4])  # j3 = 1.5 rad, its range ends at 0.785
    T = fk(puma_chain, q_true)
    argv = ["--matrix", *_numbers(T), "--method", "nr", "--rad", "--q0", *_numbers(q_true + 0.01)]
    code, out = _run(capsys, *argv)
    assert code == 1 and out["reason"].startswith("converged outside the joint limits: j3")


@pytest.mark.parametrize(
    ("matrix", "message"),
    [
        (np.diag([1.0, 1.0, 2.0, 1.0]), "must be a rotation"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "reflection"),
        (np.vstack([np.eye(4)[:3], [0.0, 0.0, 1.0, 1.0]]), "last row"),
    ],
)
def test_matrix_must_be_a_rigid_transform(
    capsys: pytest.CaptureFixture[str], matrix: np.ndarray, message: str
) -> None:
    assert main(["ik", "puma560", "--matrix", *map(str, matrix.ravel())]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_matrix_printed_to_six_digits_is_accepted(
    capsys: pytest.CaptureFixture[str], puma_chain: Chain
) -> None:
    T = fk(puma_chain, np.array([0.3, 0.5, -2.5, 0.2, 0.6, -0.4]))
    code, out = _run(capsys, "--matrix", *(f"{v:.6f}" for v in T.ravel()), "--all")
    assert code == 0
    for s in out["solutions"]:  # solved for the nearest rotation: exact against it
        assert s["position_error"] < 1e-12 and s["rotation_error"] < 1e-12


@pytest.mark.parametrize(
    "argv",
    [
        ["--matrix", *["nan"] * 16],
        [*POSE, "--q0", "0", "0", "inf", "0", "0", "0"],
        ["--position", "0", "-nan", "0"],
        [*POSE, "--eps-v", "nan"],
        [*POSE, "--eps-omega", "-inf"],
    ],
)
def test_non_finite_numbers_exit_2_with_one_line(
    capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    with pytest.raises(SystemExit) as e:
        main(["ik", "puma560", *argv])
    assert e.value.code == 2
    assert capsys.readouterr().err.strip().count("\n") == 0


@pytest.mark.parametrize("option", ["--eps-v", "--eps-omega"])
@pytest.mark.parametrize("value", ["0", "-1e-05"])
def test_tolerances_must_be_positive(
    capsys: pytest.CaptureFixture[str], option: str, value: str
) -> None:
    assert main(["ik", "puma560", *POSE, "--method", "nr", option, value]) == 2
    err = capsys.readouterr().err
    assert option in err and "positive" in err and err.count("\n") == 1


def test_stanford_pose_lists_its_solutions_with_the_slide_in_metres(
    capsys: pytest.CaptureFixture[str],
) -> None:
    chain = Chain.from_model(load("stanford").model)
    code, out = _run(
        capsys, "--pose", "0.5", "0.3", "0.6", "0", "90", "0", "--all", model="stanford"
    )
    assert code == 0 and len(out["solutions"]) + out["dropped_outside_limits"] == 8
    assert "approach_range" not in out  # not a 4-DOF position target
    for s in out["solutions"]:
        assert set(s) == {"q", "branch", "position_error", "rotation_error"}
        np.testing.assert_allclose(fk(chain, np.array(s["q"]))[:3, 3], [0.5, 0.3, 0.6], atol=1e-12)
    assert main(["ik", "stanford", "--pose", "0.5", "0.3", "0.6", "0", "90", "0"]) == 0
    text = capsys.readouterr().out
    assert "(angles in deg; j3 in m)" in text
    q3 = float(text.splitlines()[-2].split()[5])  # the slide's column, as typed: metres
    assert 0.3 < q3 < 1.3


def test_4dof_position_and_approach(capsys: pytest.CaptureFixture[str]) -> None:
    chain = Chain.from_model(load("arm4dof").model)
    arm = Arm4DofIK.from_chain(chain)
    p = ["--position", "0.2", "0.05", "0.1"]
    code, out = _run(capsys, *p, "--approach", "45", "--all", model="arm4dof")
    assert code == 0 and out["solutions"] and out["approach"] == pytest.approx(np.pi / 4)
    for s in out["solutions"]:
        q = np.array(s["q"])
        np.testing.assert_allclose(fk(chain, q)[:3, 3], [0.2, 0.05, 0.1], atol=1e-12)
        assert (
            arm.approach(q) == pytest.approx(np.pi / 4, abs=1e-12) and s["rotation_error"] < 1e-12
        )
    (interval,) = out["approach_range"]
    assert set(interval) == {"branch", "lower", "upper"}
    assert interval["lower"] < np.pi / 4 < interval["upper"]
    code, free = _run(capsys, *p, model="arm4dof")  # φ free: solved inside the range
    assert code == 0 and free["approach_range"] == out["approach_range"]
    assert interval["lower"] <= free["approach"] <= interval["upper"]
    assert all(s["rotation_error"] is None for s in free["solutions"])
    code, steep = _run(capsys, *p, "--approach", "-80", model="arm4dof")  # outside the range
    assert code == 1 and steep["solutions"] == [] and steep["approach_range"]
    assert main(["ik", "arm4dof", *p]) == 0
    assert "reachable approach angles [deg]: [" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["ik", "puma560", "--position", "0.4", "0.1", "0.3", "--approach", "10"], "no approach"),
        (
            ["ik", "arm4dof", "--pose", "0.2", "0", "0.1", "0", "90", "0", "--approach", "0"],
            "only with --position",
        ),
        (
            [
                "ik",
                "arm4dof",
                "--position",
                "0.2",
                "0",
                "0.1",
                "--approach",
                "0",
                "--method",
                "dls",
            ],
            "closed form only",
        ),
    ],
)
def test_approach_mistakes_exit_2_with_one_line(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_4dof_pose_through_the_closed_form(capsys: pytest.CaptureFixture[str]) -> None:
    # pitch 90: the tool level (its z axis along +x); 180: pointing down
    code, out = _run(
        capsys, "--pose", "0.2", "0", "0.05", "0", "180", "0", "--all", model="arm4dof"
    )
    assert code == 0 and out["solutions"]
    assert all(
        s["position_error"] < 1e-12 and s["rotation_error"] < 1e-12 for s in out["solutions"]
    )
    code, out = _run(capsys, "--pose", "0.2", "0", "0.05", "30", "180", "0", model="arm4dof")
    assert code == 1 and out["reason"].startswith("orientation not reachable")
