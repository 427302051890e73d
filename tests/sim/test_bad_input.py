"""Bad input never hangs, crashes or escapes: generated cases through the CLI, in this process.

Every scenario key the schema declares gets NaN, infinities, a negative where the key has a lower
bound, an integer too big, the wrong type, a too-long or control-character string, and the shape
errors of its kind; then come damaged files, bad model files, names and paths. Each case must exit
2 with exactly one line on stderr, no traceback, and write nothing. The key list comes from the
schema's declarations, so a new key is covered without touching this file.
"""

from __future__ import annotations

import os
import types
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Union

import pytest

from ikservo.sim.cli.main import main
from ikservo.sim.scenario.scenario import Disturbance, GainsSpec, Scenario, TrajectorySpec
from ikservo.sim.scenario.schema import Declared, Record
from ikservo.sim.scenario.schema_paths import keys_of

BASE = """
name = "b"
[model]
name = "puma560"
[trajectory]
type = "{kind}"
duration = 1.0
{path}
{servo}
[[disturbance]]
type = "payload"
time = 0.5
mass_kg = 1.0
[[disturbance]]
type = "wrench"
time = 0.5
duration = 0.1
[[disturbance]]
type = "sensor_noise"
position_std = 1e-6
"""
PATHS = {
    "circle": "center = [0.6, -0.15, 0.5]\nnormal = [1.0, 0.0, 0.0]",
    "line": "start = [0.6, -0.15, 0.5]\nend = [0.6, -0.1, 0.5]",
    "waypoints": "points = [[0.6, -0.15, 0.5, 0, 0, 0], [0.6, -0.1, 0.5, 0, 0, 0]]",
}
GAINS = "[servo.gains]\nkp = 100.0\nki = 0.0\nkd = 10.0"
LONG = "x" * 5000


def _strip_none(tp: Any) -> Any:
    if typing.get_origin(tp) in (Union, types.UnionType):
        rest = [a for a in typing.get_args(tp) if a is not type(None)]
        return rest[0] if len(rest) == 1 else Union[tuple(rest)]  # noqa: UP007
    return tp


def _bad_values(d: Declared) -> Iterator[str]:
    """TOML literals that the declaration must refuse."""
    tp, k = _strip_none(d.type), d.key
    wrong_type = ['"text"', "true", "{ a = 1 }"]
    if tp is float or tp == float | list[float]:
        yield from ("nan", "inf", "-inf", *wrong_type)
        if k.ge is not None or k.gt is not None:
            yield "-1.0"
    elif tp is int:
        yield from ("1.5", "nan", "18446744073709551616", *wrong_type)
        if k.ge is not None:
            yield "-1"
    elif tp is bool:
        yield from ("1", '"yes"', "[true]")
    elif tp is str:
        yield from ("5", "true", "[1]", '"a\\u0000b"', f'"{LONG}"')
        if k.choices or k.pattern or k.check:
            yield '"no such thing"'
    elif tp == list[float]:
        n = k.length or 3
        yield from (f"[nan{', 0' * (n - 1)}]", f"[inf{', 0' * (n - 1)}]", '["a"]', "5", "true")
        if k.length:
            yield "[1.0]"
        if k.ge is not None:
            yield f"[-1{', 0' * (n - 1)}]"
    else:  # rows of numbers
        yield from ("[[1, 2]]", "5", "[[nan, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]", '[["a"]]')


def _base_for(path: str, owner: type[Record], d: Declared) -> tuple[str, str]:
    """The base scenario (kind, servo table) where a key applies, and the key's path in it."""
    kinds = d.key.kinds
    if owner is TrajectorySpec and kinds:
        kind = "circle" if "circle" in kinds else kinds[0]
        return kind, ""
    if owner is Disturbance:
        index = ["payload", "wrench", "sensor_noise"].index(kinds[0]) if kinds else 0
        return "circle", path.replace("[0]", f"[{index}]")
    if owner is GainsSpec:
        return "circle", GAINS
    return "circle", ""


def _scenario_cases(tmp_path: Path) -> Iterator[list[str]]:
    files: dict[tuple[str, str], str] = {}
    for path, d, owner in keys_of(Scenario):
        kind, servo_or_path = _base_for(path, owner, d)
        key_path = servo_or_path if owner is Disturbance else path
        servo = GAINS if owner is GainsSpec else ""
        if (kind, servo) not in files:
            name = tmp_path / f"base_{kind}_{len(files)}.toml"
            name.write_text(BASE.format(kind=kind, path=PATHS[kind], servo=servo))
            files[kind, servo] = str(name)
        for value in _bad_values(d):
            yield ["run", files[kind, servo], "--set", f"{key_path}={value}"]
    circle = files["circle", ""]
    for table in ("model", "trajectory", "servo", "ik", "rates", "initial", "servo.feedforward"):
        yield ["run", circle, "--set", f"{table}=5"]
    yield from (
        ["run", circle, "--set", "disturbance=5"],
        ["run", circle, "--set", "disturbance[7].time=1"],
        ["run", circle, "--set", "trajectory.normal=[0, 0, 0]"],
        ["run", circle, "--set", "nonsense"],
        ["run", circle, "--set", "a..b=1"],
        ["run", circle, "--set", "name='../../x'"],
        ["run", circle, "--set", "name='/tmp/x'"],
        ["run", circle, "--set", f"name='{'n' * 65}'"],
        ["run", circle, "--set", "duration=1e-3", "--set", "rates.ik_dt=0.5"],
        ["run", circle, "--set", "disturbance[0].time=1e300"],
    )


def _files(tmp_path: Path) -> dict[str, Path]:
    """Damaged and foreign files, and model files that are not what they claim."""
    out = {
        "binary": b"\x00\xff\xfe\x89PNG" + bytes(range(256)),
        "latin1": b"# caf\xe9\n[model]\nname = 'puma560'\n",
        "empty": b"",
        "syntax": b"[model\nname = 1\n",
        "gains5": b"servo = 5\n",
        "not_xml.xml": b"not xml at all",
        "not_mjcf.xml": b"<robot name='x'/>",
        "outside.xml": b"<mujoco><include file='/etc/hostname'/></mujoco>",
        "entity.xml": b"<!DOCTYPE m [<!ENTITY e SYSTEM 'file:///etc/passwd'>]><mujoco/>",
        "text.rrd": b"hello, this is not a recording\n",
        "random.rrd": bytes((i * 7919) % 256 for i in range(4096)),
        "cut.rrd": b"RRF2\x00\x29\x00\x00\x01\x02",
    }
    paths = {}
    for name, data in out.items():
        paths[name] = tmp_path / name
        paths[name].write_bytes(data)
    return paths


def _file_cases(tmp_path: Path) -> Iterator[list[str]]:
    f = _files(tmp_path)
    gains = tmp_path / "gains_ok.toml"
    gains.write_text('[model]\nname = "puma560"\n' + GAINS + "\n")  # a gains file names its model
    step = ["gains", "step", "puma560", "--joint", "j1", "--gains", str(gains)]
    design = ["gains", "design", "puma560", "--bandwidth", "5", "--damping", "0.8"]
    for name in ("binary", "latin1", "empty", "syntax"):
        yield ["run", str(f[name])]
        yield ["gains", "step", "puma560", "--joint", "j1", "--gains", str(f[name])]
    for name in ("not_xml.xml", "not_mjcf.xml", "outside.xml", "entity.xml"):
        yield ["run", "circle", "--set", f"model.name='{f[name]}'"]
        yield [*design[:2], str(f[name]), *design[3:], "--out", str(tmp_path / "g.toml")]
    for name in ("text.rrd", "random.rrd", "cut.rrd", "empty", "binary"):
        yield ["inspect", str(f[name])]
        yield ["report", str(f[name]), "--out", str(tmp_path / "pngs")]
    yield from (
        ["gains", "step", "puma560", "--joint", "j1", "--gains", str(f["gains5"])],
        ["run", str(tmp_path)],
        ["run", "no_such_file.toml"],
        ["run", "a\0b"],
        ["run", LONG + ".toml"],
        ["inspect", "a\0b.rrd"],
        ["inspect", str(tmp_path)],
        ["report", str(tmp_path / "nothing_here")],
        [*design, "--out", str(tmp_path / "no_such_folder" / "g.toml")],
        [*design, "--out", str(tmp_path)],
        [*design, "--out", str(f["empty"] / "g.toml")],
        [*design, "--out", "g\0.toml"],
        [*design[:4], "-5", *design[5:], "--out", str(tmp_path / "g.toml")],
        [*design[:6], "0", "--out", str(tmp_path / "g.toml")],
        [*design, "--filter-tau", "-1", "--out", str(tmp_path / "g.toml")],
        [*step, "--duration", "-1"],
        [*step, "--duration", "1e12"],
        [*step, "--size", "nan"],
        [*step, "--size", "0"],
        [*step, "--joint", "j1\0"],
        [*step, "--png", str(tmp_path)],
        ["gains", "step", "puma560", "--joint", "j1", "--gains", "missing.toml"],
        ["ik", "puma560", "--pose", "nan", "0", "0", "0", "0", "0"],
        ["ik", "no\0model", "--pose", "0.5", "0", "0.5", "0", "0", "0"],
    )


def _snapshot(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def test_generated_bad_inputs_exit_2_with_one_line_and_write_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    cases = [*_scenario_cases(tmp_path), *_file_cases(tmp_path)]
    before = _snapshot(tmp_path)
    failures = []
    for argv in cases:
        out = tmp_path / "out"
        full = [*argv, "--out", str(out)] if argv[0] == "run" else argv
        try:
            code = main(full)
        except SystemExit as exc:  # argparse's own usage errors
            code = exc.code if isinstance(exc.code, int) else 2
        err = capsys.readouterr().err
        lines = err.splitlines()
        written = _snapshot(tmp_path) - before
        if code != 2 or len(lines) != 1 or "Traceback" in err or written:
            failures.append(
                f"{full[:6]} -> exit {code}, {len(lines)} lines, wrote {written}: {err}"
            )
        for name in written:  # keep the cases independent
            path = tmp_path / name
            if path.is_file():
                path.unlink()
    assert len(cases) >= 60
    assert not failures, "\n".join(failures[:20]) + f"\n({len(failures)} of {len(cases)})"
    assert os.getcwd() == str(tmp_path)
