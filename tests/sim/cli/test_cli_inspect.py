"""``ikservo inspect`` and ``ikservo report``: damaged files give our one line only (no Rerun
log line), seeds' reports never overwrite each other, and outputs are checked before any work."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

from ikservo.sim.cli.inspect import report_folder
from ikservo.sim.cli.main import main


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("inspect") / "run"
    argv = ["run", "circle", "--out", str(out), "--seeds", "2", "--set", "duration=1.5"]
    assert main(argv) == 0
    return out


def _damaged(run_dir: Path, tmp_path: Path) -> dict[str, Path]:
    data = (run_dir / "recording.rrd").read_bytes()
    flipped = bytearray(data)
    rng = random.Random(1)
    for _ in range(200):
        flipped[rng.randrange(64, len(flipped))] ^= 0xFF
    files = {
        "empty": b"",
        "text": b"a text file\n",
        "random": bytes(rng.randrange(256) for _ in range(4096)),
        "flipped": bytes(flipped),
        "cut": data[: len(data) // 2],
        "header": data[:12],
    }
    paths = {}
    for name, content in files.items():
        paths[name] = tmp_path / f"{name}.rrd"
        paths[name].write_bytes(content)
    return paths


def test_damaged_recordings_print_our_line_only(
    run_dir: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    for name, path in _damaged(run_dir, tmp_path).items():
        assert main(["inspect", str(path)]) == 2, name
        out, err = capfd.readouterr()
        assert out == "" and err.count("\n") == 1 and err.startswith("ikservo: error: "), err
        assert "WARN" not in err and str(path) in err


def test_report_of_each_seed_keeps_its_own_pngs(
    run_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(run_dir)]) == 0
    assert main(["report", str(run_dir / "recording_seed1.rrd")]) == 0
    capsys.readouterr()
    first = sorted(p.name for p in (run_dir / "report").glob("*.png"))
    second = sorted(p.name for p in (run_dir / "report" / "recording_seed1").glob("*.png"))
    assert first == second and len(first) >= 4
    assert report_folder(run_dir / "recording.rrd") == run_dir / "report"


def test_report_out_must_be_a_folder_that_can_be_made(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a_file = tmp_path / "notes.txt"
    a_file.write_text("mine")
    for out in (a_file, a_file / "sub"):
        assert main(["report", str(run_dir), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"ikservo: error: --out {out}") and err.count("\n") == 1
    assert a_file.read_text() == "mine" and sorted(tmp_path.iterdir()) == [a_file]


def test_inspect_json_has_no_bare_nan(run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", str(run_dir / "recording.rrd"), "--json"]) == 0
    text = capsys.readouterr().out
    assert "NaN" not in text and json.loads(text)["joints"]
