"""``ikservo gains design`` and ``ikservo gains step``: the table, the TOML snippet, the plot."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from ikservo.sim.cli.main import main

DESIGN = ["gains", "design", "puma560", "--bandwidth", "5", "--damping", "0.8"]
MODEL = b'[model]\nname = "puma560"\n'


def test_design_writes_a_snippet_that_step_reads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "gains.toml"
    assert main([*DESIGN, "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "Kp" in table and "PM deg" in table and len(re.findall(r"\nj\d ", table)) == 6
    written = tomllib.loads(out.read_text())
    gains = written["servo"]["gains"]
    assert set(gains) == {"kp", "ki", "kd"} and len(gains["kp"]) == 6
    assert written["model"] == {"name": "puma560"}  # the model it was made for
    png = tmp_path / "j6.png"
    code = main(
        ["gains", "step", "puma560", "--joint", "j6", "--gains", str(out), "--png", str(png)]
    )
    assert code == 0
    report = capsys.readouterr().out
    assert "predicted" in report and "overshoot" in report
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["gains", "design", "puma560", "--bandwidth", "500", "--damping", "0.8"], "too high"),
        (
            ["gains", "design", "puma560", "--bandwidth", "5", "1", "--damping", "0.8"],
            "--bandwidth",
        ),
        ([*DESIGN, "--dt", "0.0015"], "--dt"),
        (["gains", "step", "puma560", "--joint", "j7", "--gains", "x.toml"], "unknown joint"),
        (
            ["gains", "step", "puma560", "--joint", "j1", "--gains", "/nonexistent.toml"],
            "cannot read",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert main([*argv, "--out", str(tmp_path / "g.toml")] if argv[1] == "design" else argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_bad_gains_file_names_the_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_bytes(MODEL + b"[servo.gains]\nkp = [1, 2]\nki = 0\nkd = 0\n")
    assert main(["gains", "step", "puma560", "--joint", "j1", "--gains", str(bad)]) == 2
    assert "servo.gains.kp" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"\x00\x89PNG\xff" * 20, "not UTF-8 text"),
        (b"# caf\xe9\n[servo.gains]\nkp = 1\nki = 0\nkd = 0\n", "not UTF-8 text (byte 0xe9"),
        (b"servo = 5\n", "servo: must be a table"),
        (MODEL + b"[servo.design]\nbandwidth = 5.0\n", "servo.design: not in a gains file"),
        (MODEL + b"[servo.gains]\nkp = nan\nki = 0\nkd = 0\n", "servo.gains.kp: must be a finite"),
        (MODEL + b"[servo.gains]\nkp = 1\nki = 0\nkd = 0\nkx = 1\n", "servo.gains.kx: unknown key"),
        (b"[servo.gains]\nkp = 1\nki = 0\nkd = 0\n", "model.name: missing"),
        (
            MODEL.replace(b"puma560", b"stanford") + b"[servo.gains]\nkp = 1\nki = 0\nkd = 0\n",
            "model.name: 'stanford': these gains were made for stanford, not for puma560",
        ),
        (
            MODEL + b'[servo]\nanti_windup = "maybe"\n[servo.gains]\nkp = 1\nki = 0\nkd = 0\n',
            "servo.anti_windup: 'maybe' is not allowed",
        ),
        (
            MODEL + b"[servo.gains]\nkp = 1\nki = 0\nkd = 0\n[trajectory]\nradius = 0.1\n",
            "trajectory: unknown key; allowed: model, servo",
        ),
    ],
)
def test_a_bad_gains_file_is_one_line_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes, message: str
) -> None:
    bad = tmp_path / "g.toml"
    bad.write_bytes(content)
    png = tmp_path / "p.png"
    argv = ["gains", "step", "puma560", "--joint", "j1", "--gains", str(bad), "--png", str(png)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ikservo: error: {bad}: ") and message in err and err.count("\n") == 1
    assert not png.exists()


def test_design_checks_out_before_the_work_and_writes_whole_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for out, message in (
        (tmp_path / "missing" / "g.toml", "does not exist"),
        (tmp_path, "is a folder"),
    ):
        assert main([*DESIGN, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"ikservo: error: --out {out}") and message in err
        assert "Kp" not in capsys.readouterr().out  # refused before designing
    assert list(tmp_path.iterdir()) == []
    out = tmp_path / "g.toml"
    assert main([*DESIGN, "--out", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml"]  # no temporary left


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--duration", "-1", "--duration: must be > 0, got -1"),
        ("--duration", "1e9", "--duration: at most 1000 s"),
        ("--size", "0", "--size: must be a non-zero step"),
    ],
)
def test_step_options_are_checked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str, message: str
) -> None:
    gains = tmp_path / "g.toml"
    gains.write_bytes(MODEL + b"[servo.gains]\nkp = 100\nki = 0\nkd = 10\n")
    png = tmp_path / "p.png"
    argv = ["gains", "step", "puma560", "--joint", "j1", "--gains", str(gains), "--png", str(png)]
    assert main([*argv, option, value]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and not png.exists()


def test_a_slide_is_designed_and_stepped_in_metres(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "g.toml"
    design = ["gains", "design", "stanford", "--bandwidth", "5", "--damping", "0.8"]
    assert main([*design, "--out", str(out), "--q", "0", "90", "0.8", "0", "45", "0"]) == 0
    table = capsys.readouterr().out
    assert "q [deg, slides in m] = [0.00, 90.00, 0.8, 0.00, 45.00, 0.00]" in table
    assert "slides (j3) kg, N/m, N/(m·s), N·s/m" in table and "40.11" not in table
    inertia = {row.split()[0]: float(row.split()[1]) for row in table.splitlines()[2:8]}
    assert main([*design, "--out", str(out)]) == 0  # at home: the boom 0.7 m out
    at_home = {
        row.split()[0]: float(row.split()[1]) for row in capsys.readouterr().out.splitlines()[2:8]
    }
    assert inertia["j1"] > at_home["j1"]  # the boom further out: more inertia about the base
    assert inertia["j3"] == at_home["j3"]  # the boom's own mass [kg], wherever it is
    png = tmp_path / "j3.png"
    step = ["gains", "step", "stanford", "--joint", "j3", "--gains", str(out), "--png", str(png)]
    assert main(step) == 0
    report = capsys.readouterr().out
    assert "j3: 0.005 m step" in report and report.rstrip().splitlines()[-2].endswith(" m")
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize(("joint", "unit"), [("j1", "deg"), ("j3", "mm")])
def test_a_step_plot_shows_a_hinge_in_degrees_and_a_slide_in_millimetres(
    joint: str, unit: str
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ikservo.controllers.gains import PIDGains
    from ikservo.controllers.placement import joint_plants
    from ikservo.ik.chain import Chain
    from ikservo.models.loader import keyframe_qpos, load
    from ikservo.sim.gains import draw_step

    model = load("stanford").model
    chain = Chain.from_model(model)
    k = chain.joint_names.index(joint)
    assert bool(chain.revolute[k]) == (unit == "deg")
    q = keyframe_qpos(model)[chain.qpos_adr]
    plant = joint_plants(model, chain, q, float(model.opt.timestep))[k]
    gains = PIDGains(*(np.full(chain.n, v) for v in (400.0, 100.0, 40.0)))
    t = np.arange(50, dtype=np.float64) * float(model.opt.timestep)
    fig, ax = plt.subplots()
    draw_step(ax, plant, gains, k, t, np.full(50, 0.004), 0.005, unit == "deg")
    assert ax.get_ylabel() == f"{joint} displacement [{unit}]"
    scale = 1e3 if unit == "mm" else np.degrees(1.0)
    assert np.asarray(ax.lines[1].get_ydata())[0] == pytest.approx(0.004 * scale)
    plt.close(fig)


def test_step_says_which_servo_options_of_the_file_it_does_not_use(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gains = tmp_path / "g.toml"
    gains.write_bytes(
        MODEL + b'[servo]\nanti_windup = "clamp"\n[servo.gains]\nkp = 100\nki = 0\nkd = 10\n'
    )
    png = tmp_path / "p.png"
    argv = ["gains", "step", "puma560", "--joint", "j6", "--gains", str(gains), "--png", str(png)]
    assert main([*argv, "--duration", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "the step test runs the servo's default options, not the file's servo.anti_windup" in out
