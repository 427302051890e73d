"""``ikservo tune``'s bad input, generated: every option × bad values, damaged journals, folders.

Every case runs the CLI in this process and must exit 2 with one line on stderr (no traceback)
naming where the value came from, and leave every file as it was: no folder, no journal line, no
study (the tree under the test's folder is compared, contents included). The options come from
the parser, so a new option without bad values here fails :func:`test_every_option_has_cases`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from ikservo import sim
from ikservo.sim.cli.main import build_parser, main
from ikservo.sim.runs import manifest
from ikservo.sim.tuning.folder import MANIFEST
from ikservo.sim.tuning.storage import JOURNAL

SHORT = "duration=1.5"
BASE = ["planar_2r", "--set", SHORT, "--trials", "1", "--batch", "1"]


def _tree(root: Path) -> dict[str, str]:
    """Every entry under ``root`` with its kind and content (a symbolic link: its target)."""
    out = {}
    for top, dirs, files in os.walk(root):
        for name in dirs + files:
            p = Path(top, name)
            rel = str(p.relative_to(root))
            if p.is_symlink():
                out[rel] = "-> " + os.readlink(p)
            elif p.is_dir():
                out[rel] = "dir"
            else:
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _call(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code if isinstance(exc.code, int) else 2
    return code, capsys.readouterr().err


def _refused(
    cases: list[tuple[str, list[str]]], root: Path, capsys: pytest.CaptureFixture[str]
) -> list[str]:
    """Run each case; the failures (not exit 2, not one line, a traceback, or a write)."""
    failures = []
    for source, argv in cases:
        before = _tree(root)
        code, err = _call(["tune", *argv], capsys)
        lines = err.splitlines()
        after = _tree(root)
        changed = {k for k in before.keys() | after.keys() if before.get(k) != after.get(k)}
        named = bool(lines) and source in lines[0]
        if code != 2 or len(lines) != 1 or "Traceback" in err or changed or not named:
            failures.append(f"{argv} -> exit {code}, {len(lines)} lines, changed {changed}: {err}")
    return failures


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small planar-arm study: 2 trials, its outputs and journal (never changed by a case)."""
    out = tmp_path_factory.mktemp("study") / "s"
    sim.tune(["planar_2r"], 2, batch=2, out=out, overrides=[SHORT], seed=0, say=lambda s: None)
    return out


def _files(root: Path) -> dict[str, Path]:
    """Input files for the cases."""
    f = {
        "missing": root / "missing.toml",
        "folder": root / "a_folder",
        "latin1": root / "latin1.toml",
        "syntax": root / "syntax.toml",
        "random": root / "random.bin",
        "file": root / "a_file",
    }
    f["folder"].mkdir()
    f["latin1"].write_bytes(b"# caf\xe9\nname = 'x'\n")
    f["syntax"].write_text("[groups\n")
    f["random"].write_bytes(bytes(range(256)) * 8)
    f["file"].write_text("not a folder\n")
    spaces = {
        "unknown_key": "bandwith_hz = [1.0, 2.0]",
        "unknown_joint": "[groups.a]\njoints = ['j1', 'j9']\n[groups.b]\njoints = ['j2']",
        "no_group": "[groups.a]\njoints = ['j1']",
        "past_nyquist": "bandwidth_hz = [1.0, 1e6]",
        "nan_bound": "damping = [nan, 1.0]",
        "fixed": "bandwidth_hz = 5.0\ndamping = 0.8\nfilter_tau_s = 0.0\nanti_windup = 'clamp'",
        "bad_mode": "anti_windup = ['maybe']",
    }
    for name, text in spaces.items():
        f[f"space_{name}"] = root / f"space_{name}.toml"
        f[f"space_{name}"].write_text(text + "\n")
    return f


def _option_cases(root: Path, f: dict[str, Path]) -> Iterator[tuple[str, str, list[str]]]:
    """(option, what the message must name, argv) for every option's bad values.

    The message names the option, or for a scenario argument its name or file, or ``tune``
    for a problem between two of them.
    """
    out = ["--out", str(root / "new_out")]
    values: dict[str, list[str]] = {
        "--trials": ["-1", "x", "1.5"],
        "--study": ["../../escape", "a/b", ".hidden", "x" * 65, "", "a b", "caf\u00e9"],
        "--storage": [
            "mysql://x",
            "",
            f"sqlite:///{root / 'no_dir' / 'x.db'}",
            f"sqlite:///{f['random']}",
            f"sqlite:///{f['folder']}",
            "postgresql+psycopg://nobody@127.0.0.1:1/db",
        ],
        "--sampler": ["bayes"],
        "--space": [str(f[k]) for k in f if k.startswith("space_")]
        + [str(f["missing"]), str(f["folder"]), str(f["latin1"]), str(f["syntax"])],
        "--objective": [
            "",
            "ee",
            "saturation_fraction[j9]",
            "ee_position_rms_m[j1]",
            "1e999*ee_position_rms_m",
            "x*ee_position_rms_m",
            "joint_rms_rad + + ee",
        ],
        "--batch": ["0", "-3", "x", "100000000"],
        "--workers": ["0", "x"],
        "--timeout": ["0", "-1", "nan", "inf", "x"],
        "--record": ["some"],
        "--set": ["duration=1", "nokey=1", "duration=nan", "trajectory.radius=-1", "duration"],
        "--holdout": ["circle", "stanford_circle", "planar_2r", "no_such", str(f["missing"])],
        "--seed": ["-1", "2147483648", "x"],
        "--heartbeat": ["0", "x"],
        "--total-trials": ["0", "-1", "x", "1.5"],
        "--noise-seeds": ["0", "65", "x", "1.5"],
        "--min-gain-margin": ["-1", "41", "nan", "x"],
        "--min-phase-margin": ["-1", "91", "inf", "x"],
        "--max-compliance": ["-41", "41", "nan", "x"],
    }
    for option, bad in values.items():
        for value in bad:
            yield option, option, [*BASE, *out, option, value]
    for value in [str(f["file"]), str(f["file"] / "below"), "bad\0path", str(f["random"])]:
        yield "--out", "--out", [*BASE, "--out", value]
    scenarios: list[list[str]] = [
        ["no_such_scenario"],
        [str(f["missing"])],
        [str(f["latin1"])],
        [str(f["syntax"])],
        ["planar_2r", "planar_2r"],
        ["planar_2r", "circle"],
        ["stanford_circle", "circle"],
    ]
    for names in scenarios:
        source = "tune" if len(names) > 1 else Path(names[0]).name
        yield "scenario", source, [*names, *BASE[1:], *out]


def test_every_option_has_cases(tmp_path: Path) -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    tune = sub.choices["tune"]
    options = {a.option_strings[0] for a in tune._actions if a.option_strings} - {"-h"}
    covered = {o for o, _, _ in _option_cases(tmp_path, _files(tmp_path))}
    assert options <= covered, options - covered
    assert "scenario" in covered


def test_every_bad_option_exits_2_with_one_line_and_writes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    cases = [(named, argv) for _, named, argv in _option_cases(tmp_path, _files(tmp_path))]
    failures = _refused(cases, tmp_path, capsys)
    assert len(cases) >= 70
    assert not failures, "\n".join(failures[:15]) + f"\n({len(failures)} of {len(cases)})"


def _output_names(study: Path) -> list[str]:
    found = manifest.read(study, MANIFEST)
    assert found is not None
    return sorted(found.files)


def test_out_refuses_what_tune_did_not_write(
    study: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A user's file of each output's name, a run folder, a link, an edit: refused, untouched."""
    cases = []
    for name in [*_output_names(study), JOURNAL, MANIFEST]:
        folder = tmp_path / f"user_{name.replace('/', '_')}"
        (folder / name).parent.mkdir(parents=True)
        (folder / name).write_text("the user's own\n")
        cases.append(("--out", [*BASE, "--out", str(folder)]))
    run = tmp_path / "a_run"
    assert main(["run", "planar_2r", "--set", SHORT, "--no-record", "--out", str(run)]) == 0
    cases.append(("--out", [*BASE, "--out", str(run)]))
    link = tmp_path / "link"
    link.symlink_to(study)
    cases.append(("--out", [*BASE, "--out", str(link)]))
    for name in _output_names(study)[:4]:
        copy = tmp_path / f"edited_{name}"
        shutil.copytree(study, copy, symlinks=True)
        with (copy / name).open("ab") as fh:
            fh.write(b"# edited\n")
        cases.append(("--out", [*BASE, "--out", str(copy)]))
    extra = tmp_path / "extra"
    shutil.copytree(study, extra, symlinks=True)
    (extra / "notes.txt").write_text("mine\n")
    cases.append(("--out", [*BASE, "--out", str(extra)]))
    damaged = tmp_path / "damaged_manifest"
    shutil.copytree(study, damaged, symlinks=True)
    (damaged / MANIFEST).write_text("{not json")
    cases.append(("--out", [*BASE, "--out", str(damaged)]))
    capsys.readouterr()
    failures = _refused(cases, tmp_path, capsys)
    assert not failures, "\n".join(failures[:15]) + f"\n({len(failures)} of {len(cases)})"
    code, err = _call(["run", "planar_2r", "--set", SHORT, "--no-record", "--out", str(study)],
                      capsys)  # fmt: skip
    assert code == 2 and "not an ikservo run" in err  # and run does not take a tuning folder


def test_continuing_with_other_settings_is_refused_naming_the_option(
    study: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """No duplicate create-study line, no study attribute: the journal stays byte for byte."""
    space = tmp_path / "space.toml"
    space.write_text("damping = [0.5, 1.0]\n")
    out = ["--out", str(study)]
    cases = [
        ("--space", [*BASE, *out, "--space", str(space)]),
        ("--objective", [*BASE, *out, "--objective", "joint_rms_rad"]),
        ("--sampler nsga2", [*BASE, *out, "--sampler", "nsga2"]),
        (
            "--objective",
            [*BASE, *out, "--objective", "joint_rms_rad", "--objective", "ik_failures"],
        ),
        ("--set", [*BASE[:2], "duration=2", *BASE[3:], *out]),
    ]
    failures = _refused(cases, study.parent, capsys)
    assert not failures, "\n".join(failures)


def test_a_refused_objective_stores_no_study(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The corrected command then runs (before, the refused one had stored its objective)."""
    out = ["--out", str(tmp_path / "o")]
    code, err = _call(["tune", *BASE, *out, "--objective", "saturation_fraction[j9]"], capsys)
    assert code == 2 and "--objective" in err and not (tmp_path / "o").exists()
    code, err = _call(["tune", *BASE, *out, "--objective", "saturation_fraction[j2]"], capsys)
    assert code == 0, err


def _damaged_journals(journal: bytes) -> Iterator[tuple[str, bytes, int]]:
    """(what, content, the line the message must name) for journals that are not a crash's."""
    lines = journal.split(b"\n")[:-1]
    n = len(lines)
    for k in (1, n // 2, n):
        for bad in (b"garbage", b'{"op_code": 1, "x": \xff}', b'{"no_op": 1}', b"[1, 2]", b""):
            broken = [*lines[: k - 1], bad, *lines[k:]]
            yield f"line {k} -> {bad!r}", b"\n".join(broken) + b"\n", k
    yield "random bytes", bytes(range(7, 256)) * 4, 1
    yield "random tail", journal + b"\x00\x01garbage", n + 1
    yield "a record Optuna cannot replay", journal + b'{"op_code":99,"worker_id":"w"}\n', n + 1


def test_a_damaged_journal_is_one_line_naming_the_file_and_line(
    study: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    journal = (study / JOURNAL).read_bytes()
    failures = []
    for what, content, line in _damaged_journals(journal):
        folder = tmp_path / "d"
        shutil.rmtree(folder, ignore_errors=True)
        shutil.copytree(study, folder, symlinks=True)
        (folder / JOURNAL).write_bytes(content)
        before = _tree(folder)
        code, err = _call(["tune", *BASE, "--out", str(folder)], capsys)
        lines = err.splitlines()
        ok = code == 2 and len(lines) == 1 and f"{JOURNAL}: line {line}:" in err
        if not ok or _tree(folder) != before:
            failures.append(f"{what}: exit {code}: {err}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("keep", [1, 12, -1])
def test_a_journal_cut_by_a_crash_is_recovered_in_one_line(
    study: Path, tmp_path: Path, keep: int, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "cut"
    shutil.copytree(study, folder, symlinks=True)
    journal = (study / JOURNAL).read_bytes()
    last = journal[:-1].rsplit(b"\n", 1)[1]
    cut = journal + last[: keep % len(last)]  # a crash while appending one more line
    (folder / JOURNAL).write_bytes(cut)
    code, err = _call(["tune", *BASE, "--trials", "0", "--out", str(folder)], capsys)
    assert code == 0, err
    (line,) = err.splitlines()
    assert "recovered" in line and JOURNAL in line
    assert (folder / JOURNAL).read_bytes().startswith(journal)
    for record in (folder / JOURNAL).read_bytes().splitlines():
        json.loads(record)


@pytest.mark.parametrize("url", ["sqlite:///{dir}/study.db", "sqlite:///{dir}/out/study.db"])
def test_a_database_storage_prints_no_third_party_warning(
    tmp_path: Path, url: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """Optuna's ExperimentalWarning goes to warnings.log, not the terminal; continued: the same."""
    storage = url.format(dir=tmp_path)
    argv = ["tune", *BASE, "--storage", storage, "--out", str(tmp_path / "out")]
    for _ in range(2):  # the second continues the study (a database file in --out is its own)
        code, err = _call(argv, capsys)
        assert code == 0 and err == "", err
    assert "ExperimentalWarning" in (tmp_path / "out" / "warnings.log").read_text()


def test_an_interrupted_output_write_is_finished_by_the_next_run(
    study: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A kill between the renames of the outputs: half new, half old; the next run completes."""
    folder = tmp_path / "half"
    shutil.copytree(study, folder, symlinks=True)
    staging = folder / f".outputs.ikservo-new-{'a' * 32}"
    staging.mkdir()
    names = _output_names(study)[:2]
    for name in names:
        (staging / name).write_text(f"the new {name}\n")
    staged = manifest.describe(staging, "a" * 32, "2026-12-25T00:00:00Z", names)
    manifest.write(staging, staged, MANIFEST)
    os.replace(staging / names[0], folder / names[0])  # killed after the first rename
    code, err = _call(["tune", *BASE, "--trials", "0", "--out", str(folder)], capsys)
    assert code == 0, err
    assert "finished writing" in err and not staging.exists()
    found = manifest.read(folder, MANIFEST)
    assert found is not None and not manifest.foreign(
        folder, found, MANIFEST, lambda r: r == JOURNAL
    )
