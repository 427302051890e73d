"""Gains files: each names its model and is refused for another; nothing in one is ignored.

The cases are generated from the declarations: every key a gains file declares gets the bad
values ``tests/sim/test_bad_input.py`` gives a scenario's; every other table and key of a scenario
is an unknown key of a gains file; every ordered pair of shipped models is a foreign file. Each
is one line naming the file and the key; through the CLI, exit 2 and nothing written.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path

import pytest

from ikservo.models.errors import IkservoError
from ikservo.models.loader import available
from ikservo.sim.cli.main import main
from ikservo.sim.scenario.gains_file import GainsFile, gains_file_text, model_id, read_gains_file
from ikservo.sim.scenario.scenario import Scenario, load_scenario
from ikservo.sim.scenario.schema import declared
from ikservo.sim.scenario.schema_paths import keys_of
from ikservo.sim.scenario.tables import ModelSpec
from tests.sim.test_bad_input import _bad_values

MODEL = '[model]\nname = "puma560"\n'
GAINS = "[servo.gains]\nkp = 100.0\nki = 0.0\nkd = 10.0\n"
GOOD = MODEL + GAINS


def _with(path: str, value: str) -> str:
    """The good file with the key ``path`` (dotted) set to the TOML literal ``value``."""
    table, _, name = path.rpartition(".")
    tables = {
        "model": {"name": '"puma560"'},
        "servo.gains": {"kp": "100.0", "ki": "0.0", "kd": "10.0"},
    }
    tables.setdefault(table, {})[name] = value
    return "".join(
        f"[{t}]\n" + "".join(f"{k} = {v}\n" for k, v in keys.items()) for t, keys in tables.items()
    )


def bad_files() -> Iterator[tuple[str, str, str]]:
    """(case, file text, the key the message must name), generated from the declarations."""
    for path, d, _ in keys_of(GainsFile):
        named = "servo.design" if path.startswith("servo.design.") else path  # not a gains file's
        for value in _bad_values(d):
            yield f"{path}={value}", _with(path, value), named
    paths = [p for p, _, _ in keys_of(Scenario)]
    groups = {p.split(".")[0].split("[")[0] for p in paths} - {"model", "servo"}
    for group in sorted(groups):  # a scenario's other tables and keys: not a gains file's
        table = any(p.startswith((f"{group}.", f"{group}[")) for p in paths)
        text = GOOD + f"[{group}]\nx = 1\n" if table else f"{group} = 1\n" + GOOD
        yield group, text, group
    for d in declared(ModelSpec):
        if d.path != "name":
            yield f"model.{d.path}", _with(f"model.{d.path}", "1.0"), f"model.{d.path}"
    yield "servo.design", GOOD + "[servo.design]\nbandwidth = 5.0\n", "servo.design"
    yield "servo.gainz", GOOD.replace("[servo.gains]", "[servo.gainz]"), "servo.gainz"
    yield "no gains", MODEL, "servo.gains"
    yield "no model", GAINS, "model.name"
    yield "empty model", GOOD.replace('"puma560"', '"  "'), "model.name"
    yield "top-level kp", "kp = 1\nki = 0\nkd = 0\n" + MODEL, "kp"
    yield "servo = 5", "servo = 5\n" + MODEL, "servo"


CASES = list(bad_files())


def test_the_generated_cases_cover_every_key() -> None:
    named = {key for _, _, key in CASES}
    assert {p for p, _, _ in keys_of(GainsFile) if not p.startswith("servo.design.")} <= named
    assert "servo.design" in named
    assert {"trajectory", "ik", "rates", "initial", "disturbance", "name"} <= named
    assert len(CASES) >= 60


def test_every_bad_gains_file_is_one_line_naming_the_file_and_the_key(tmp_path: Path) -> None:
    failures = []
    for i, (case, text, key) in enumerate(CASES):
        path = tmp_path / f"g{i}.toml"
        path.write_text(text)
        try:
            load_scenario("circle", gains_file=path)
        except IkservoError as exc:
            line = str(exc)
            if not line.startswith(f"{path}: {key}") or "\n" in line:
                failures.append(f"{case}: {line}")
        else:
            failures.append(f"{case}: accepted")
    assert not failures, "\n".join(failures)


def test_through_the_cli_each_exits_2_with_one_line_and_writes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    failures = []
    first = {key: i for i, (_, _, key) in reversed(list(enumerate(CASES)))}  # a case per key
    for i in sorted(first.values()):
        case, text, key = CASES[i]
        path = tmp_path / f"g{i}.toml"
        path.write_text(text)
        before = sorted(tmp_path.iterdir())
        for argv in (
            ["run", "circle", "--gains", str(path), "--out", str(tmp_path / "out")],
            ["gains", "step", "puma560", "--joint", "j1", "--gains", str(path)],
        ):
            code = main(argv)
            err = capsys.readouterr().err
            if code != 2 or err.count("\n") != 1 or f"{path}: {key}" not in err:
                failures.append(f"{argv[0]} {case}: exit {code}: {err}")
            if sorted(tmp_path.iterdir()) != before:
                failures.append(f"{argv[0]} {case}: wrote {sorted(tmp_path.iterdir())}")
    assert not failures, "\n".join(failures[:10])


PAIRS = list(itertools.permutations(available(), 2))


@pytest.mark.parametrize(("made_for", "used_for"), PAIRS)
def test_a_file_made_for_another_model_is_refused(
    tmp_path: Path, made_for: str, used_for: str
) -> None:
    path = tmp_path / "g.toml"
    path.write_text(gains_file_text(made_for, {"gains": {"kp": 1.0, "ki": 0.0, "kd": 0.1}}))
    with pytest.raises(IkservoError) as refused:
        load_scenario("circle", [f"model.name={used_for}"], gains_file=path)
    line = str(refused.value)
    assert line.startswith(f"{path}: model.name: {made_for!r}") and f"not for {used_for}" in line
    assert "--set model.name" in line and "\n" not in line
    xml = tmp_path / f"{used_for}.xml"  # an MJCF path is the model of its stem
    assert model_id(str(xml)) == used_for
    s = load_scenario("circle", [f"model.name={made_for}"], gains_file=path)
    assert s.servo.gains == {"kp": 1.0, "ki": 0.0, "kd": 0.1}


def test_the_servo_keys_a_file_sets_are_taken_and_set_wins(tmp_path: Path) -> None:
    path = tmp_path / "g.toml"
    path.write_text(MODEL + '[servo]\nanti_windup = "clamp"\nfilter_tau = 0.002\n' + GAINS)
    s = load_scenario("circle", gains_file=path)
    assert (s.servo.anti_windup, s.servo.filter_tau) == ("clamp", 0.002)
    assert s.origin("servo.anti_windup") == f"--gains {path}"
    assert s.servo.bias == load_scenario("circle").servo.bias  # not set: the scenario's
    s = load_scenario("circle", ["servo.anti_windup=none"], gains_file=path)
    assert s.servo.anti_windup == "none"


def test_an_older_file_without_a_model_says_how_to_fix_it(tmp_path: Path) -> None:
    path = tmp_path / "old.toml"
    path.write_text(GAINS)
    with pytest.raises(IkservoError, match=r'old\.toml: model\.name: missing.*name = "puma560"'):
        read_gains_file(path)
    path.write_text(MODEL + GAINS)
    assert read_gains_file(path).model == "puma560"
