"""sim.run_scenario: its documented example, the CLI's use of it, gains and sweeps, its files."""

from __future__ import annotations

import doctest
import json
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ikservo import sim
from ikservo.controllers.gains import PIDGains
from ikservo.models.errors import IkservoError
from ikservo.sim.cli.main import main
from ikservo.sim.loop import planned as loop
from ikservo.sim.runs import api

SHORT = ["duration=1.2"]  # the approach and a little of the path
REQUIRED = {
    "ee_position_rms_m", "ee_position_max_m", "ee_orientation_rms_rad", "joint_rms_rad",
    "saturation_fraction", "ik_failures", "realtime_factor", "recording_id",
}  # fmt: skip


def test_the_documented_example_runs() -> None:
    results = doctest.testmod(api)
    assert results.attempted >= 8 and results.failed == 0


def test_ikservo_run_is_run_scenario(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    calls: list[tuple[tuple[Any, ...], dict[str, Any]]] = []
    real = api.run_scenario

    def spy(*args: Any, **kwargs: Any) -> api.RunResult:
        calls.append((args, kwargs))
        return real(*args, **kwargs)

    monkeypatch.setattr(api, "run_scenario", spy)
    out = tmp_path / "c"
    argv = ["run", "circle", "--set", SHORT[0], "--out", str(out), "--json", "--no-record"]
    assert main(argv) == 0
    ((args, kwargs),) = calls
    assert args == ("circle", SHORT) and kwargs["out"] == str(out) and not kwargs["record"]
    assert json.loads(capsys.readouterr().out) == json.loads((out / "metrics.json").read_text())


def test_what_it_writes_is_what_it_returns(tmp_path: Path) -> None:
    result = sim.run_scenario("circle", SHORT, out=tmp_path / "r")
    assert result.folder == tmp_path / "r"
    names = ["ikservo-run.json", "metrics.json", "recording.rrd", "scenario.toml"]
    assert sorted(result.paths) == names and all(p.is_file() for p in result.paths.values())
    assert json.loads(result.paths["metrics.json"].read_text()) == result.metrics
    assert set(result.metrics) >= REQUIRED and result.metrics["recording_id"]
    assert result.scenario.name == "circle" and result.data.q.shape[0] == 1
    nothing = sim.run_scenario("circle", SHORT)
    assert (
        nothing.folder is None and nothing.paths == {} and nothing.metrics["recording_id"] is None
    )


def test_one_gain_set_is_what_scenario_toml_records(tmp_path: Path) -> None:
    kp, ki, kd = [2000.0] * 6, [0.0] * 6, [100.0] * 6
    result = sim.run_scenario("circle", SHORT, gains=PIDGains(kp, ki, kd), out=tmp_path / "g")
    servo = tomllib.loads(result.paths["scenario.toml"].read_text())["servo"]
    assert "design" not in servo and servo["gains"] == {"kp": kp, "ki": ki, "kd": kd}
    assert result.metrics["gains"] == {"kp": kp, "ki": ki, "kd": kd}
    as_arrays = sim.run_scenario("circle", SHORT, gains=(np.array(kp), ki, kd))
    assert as_arrays.metrics["ee_position_rms_m"] == result.metrics["ee_position_rms_m"]


def test_a_sweep_runs_one_simulation_per_row_each_as_it_runs_alone(tmp_path: Path) -> None:
    kp = np.array([[2000.0] * 6, [4000.0] * 6])
    ki, kd = np.zeros((2, 6)), np.full((2, 6), 100.0)
    result = sim.run_scenario("circle", SHORT, gains=(kp, ki, kd), out=tmp_path / "s")
    assert result.metrics["simulations"] == 2
    assert [m["gains"]["kp"][0] for m in result.runs] == [2000.0, 4000.0]
    assert result.paths["scenario.toml"].read_text().startswith("# The gains were swept")
    assert sorted(result.paths)[2:4] == ["recording.rrd", "recording_seed1.rrd"]
    alone = sim.run_scenario("circle", SHORT, gains=PIDGains(kp[1], ki[1], kd[1]))
    assert result.runs[1]["ee_position_rms_m"] == alone.metrics["ee_position_rms_m"]
    assert result.runs[0]["ee_position_rms_m"] != alone.metrics["ee_position_rms_m"]


ONES = np.ones((2, 6))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gains": (ONES, ONES, np.ones((3, 6)))}, "gains: expected a gains file"),
        ({"gains": (np.ones((2, 5)),) * 3}, "gains: kp[0]: expected 6 values"),
        ({"gains": (-ONES, ONES, ONES)}, "gains: kp[0]: gains must be ≥ 0"),
        ({"gains": (ONES, ONES * np.nan, ONES)}, "gains: ki[0]: every value must be finite"),
        ({"gains": (ONES, ONES, ONES), "seeds": 3}, "2 gain sets run 2 simulations; seeds=3"),
        ({"gains": 5}, "gains: expected a gains file"),
        ({"seeds": 0}, "seeds: must be an integer >= 1"),
        ({"seeds": True}, "seeds: must be an integer >= 1"),
        ({"out": "a", "runs_dir": "b"}, "not both"),
    ],
)
def test_bad_arguments_are_one_line_before_anything_is_simulated_or_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kwargs: dict[str, Any], message: str
) -> None:
    def simulate(*args: object, **kwargs: object) -> None:
        raise AssertionError("simulated")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(loop, "run", simulate)
    with pytest.raises(IkservoError, match=re.escape(message)) as raised:
        sim.run_scenario("circle", SHORT, **kwargs)
    assert "\n" not in str(raised.value) and list(tmp_path.iterdir()) == []


def test_notes_on_recovered_temporaries_go_to_notify(tmp_path: Path) -> None:
    stranded = tmp_path / "runs" / "circle" / f".20261214T153012Z-{'a' * 8}.ikservo-new-{'a' * 32}"
    stranded.mkdir(parents=True)
    (stranded / "recording.rrd").write_bytes(b"\0" * 2_000_000)
    notes: list[str] = []
    result = sim.run_scenario("circle", SHORT, runs_dir=tmp_path / "runs", notify=notes.append)
    assert [n.split(" (")[0] for n in notes] == [f"removed {stranded}"] and "2.0 MB" in notes[0]
    assert not stranded.exists() and result.folder is not None
    assert (tmp_path / "runs" / "circle" / "latest").resolve() == result.folder.resolve()


def test_noise_seed_pins_every_row_of_a_sweep() -> None:
    """Common random numbers: rows of a sweep meet the same noise only when the seed is pinned."""
    noisy = ["duration=1.6"]  # disturbance_pulse has sensor noise; 1.6 s: the push included
    kp, ki, kd = (g[0, 0] for g in sim.run_scenario("disturbance_pulse", noisy).data.gains)
    same = (np.stack([kp, kp]), np.stack([ki, ki]), np.stack([kd, kd]))
    free = sim.run_scenario("disturbance_pulse", noisy, gains=same, record=False)
    a, b = (m["ee_position_rms_m"] for m in free.runs)
    assert a != b and [m["seed"] for m in free.runs] == [0, 1]  # seed + row: other noise
    pinned = sim.run_scenario("disturbance_pulse", noisy, gains=same, noise_seed=7, record=False)
    assert [m["seed"] for m in pinned.runs] == [7, 7]
    assert np.array_equal(pinned.data.q[0], pinned.data.q[1])
    rows = sim.run_scenario("disturbance_pulse", noisy, gains=same, noise_seed=[1, 7], record=False)
    assert np.array_equal(rows.data.q[0], free.data.q[1])  # seed 1 is seed 1, in any row
    assert np.array_equal(rows.data.q[1], pinned.data.q[0])


@pytest.mark.parametrize("bad", [-1, True, 1.5, "3", [1, 2, 3], [1, -2]])
def test_a_bad_noise_seed_is_one_line(bad: Any) -> None:
    gains = (np.ones((2, 6)), np.ones((2, 6)), np.ones((2, 6)))
    with pytest.raises(IkservoError, match=r"^noise_seed: .*allowed: an integer") as caught:
        sim.run_scenario("circle", SHORT, gains=gains, noise_seed=bad)
    assert "\n" not in str(caught.value)
