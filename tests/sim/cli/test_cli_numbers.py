"""Every numeric option of every command reads back what ``repr`` or numpy printed, exactly."""

from __future__ import annotations

import argparse
from collections.abc import Iterator

import numpy as np
import pytest

from ikservo.sim.cli.args import finite_float
from ikservo.sim.cli.main import build_parser


def _leaves(
    parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prefix, parser
    for action in subs:
        for name, sub in action.choices.items():
            yield from _leaves(sub, (*prefix, name))


def _count(action: argparse.Action) -> int:
    return action.nargs if isinstance(action.nargs, int) else 1 if action.nargs is None else 3


def _numeric_options() -> list[tuple[tuple[str, ...], argparse.ArgumentParser, argparse.Action]]:
    return [
        (path, parser, action)
        for path, parser in _leaves(build_parser())
        for action in parser._actions
        if action.type is finite_float
    ]


def _argv_around(
    path: tuple[str, ...], parser: argparse.ArgumentParser, under_test: argparse.Action
) -> list[str]:
    """The command with its positionals and the other required options filled in."""
    argv = list(path)
    for a in parser._actions:
        if not a.option_strings and not isinstance(a, argparse._SubParsersAction):
            argv.append("x")
        elif a.required and a is not under_test:
            argv += [a.option_strings[0], *["1"] * _count(a)]
    for group in parser._mutually_exclusive_groups:
        if group.required and under_test not in group._group_actions:
            first = group._group_actions[0]
            argv += [first.option_strings[0], *["1"] * _count(first)]
    return argv


def _tokens(rng: np.random.Generator, k: int) -> tuple[list[str], list[float]]:
    """k floats, mostly negative and tiny or huge, printed by repr or by numpy."""
    values = -(10.0 ** rng.uniform(-320, 308, k)) * rng.uniform(1, 10, k)
    values[rng.random(k) < 0.2] *= -1
    values[0] = -5e-05
    printers = (repr, np.format_float_scientific, np.format_float_positional, str)
    tokens = [str(printers[i % len(printers)](float(v))) for i, v in enumerate(values)]
    return tokens, [float(t) for t in tokens]


def test_there_are_numeric_options_to_check() -> None:
    names = {a.option_strings[0] for _, _, a in _numeric_options()}
    assert {"--pose", "--matrix", "--q0", "--bandwidth", "--size", "--duration"} <= names


@pytest.mark.parametrize("seed", range(3))
def test_every_float_that_python_or_numpy_prints_is_read_back_exactly(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for path, parser, action in _numeric_options():
        tokens, expected = _tokens(rng, _count(action))
        flags = [a for a in parser._actions if isinstance(a, argparse._StoreTrueAction)]
        after = [flags[0].option_strings[0]] if flags else []  # a real option ends the numbers
        argv = [*_argv_around(path, parser, action), action.option_strings[0], *tokens, *after]
        ns = build_parser().parse_args(argv)
        got = getattr(ns, action.dest)
        assert (got if isinstance(got, list) else [got]) == expected, argv
        if flags:
            assert getattr(ns, flags[0].dest) is True


def test_the_tricky_spellings() -> None:
    for token, value in (("-1E-3", -1e-3), ("-.5e1", -5.0), ("-0.", -0.0), ("-1_000.5", -1000.5)):
        ns = build_parser().parse_args(["ik", "m", "--pose", "1", token, "0", "0", "0", "0"])
        assert ns.pose[1] == value


@pytest.mark.parametrize("token", ["nan", "-nan", "inf", "-inf", "-Infinity", "1e999", "abc"])
def test_non_finite_values_exit_2_with_one_line(
    token: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["ik", "m", "--pose", "1", "2", token, "0", "0", "0"])
    assert exc.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "--pose" in line and ("finite" in line or "not a number" in line)
