"""``ikservo gains design`` and ``ikservo gains step``: the table, the TOML snippet, the plot."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from sim.cli import main

DESIGN = ["gains", "design", "puma560", "--bandwidth", "5", "--damping", "0.8"]


def test_design_writes_a_snippet_that_step_reads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "gains.toml"
    assert main([*DESIGN, "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "Kp" in table and "PM deg" in table and len(re.findall(r"\nj\d ", table)) == 6
    gains = tomllib.loads(out.read_text())["servo"]["gains"]
    assert set(gains) == {"kp", "ki", "kd"} and len(gains["kp"]) == 6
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
    bad.write_text("[servo.gains]\nkp = [1, 2]\nki = 0\nkd = 0\n")
    assert main(["gains", "step", "puma560", "--joint", "j1", "--gains", str(bad)]) == 2
    assert "servo.gains.kp" in capsys.readouterr().err
