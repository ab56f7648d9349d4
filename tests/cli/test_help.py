"""Every command of `arm5` answers `--help`, and a call without its required arguments is a
one-line usage error with exit code 2 (never a traceback).

The commands are discovered from the parser, so a new command is covered without a new test.
"""

from __future__ import annotations

import argparse

import pytest

from arm5_pin.cli import build_parser, main


def _commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], object]]:
    """Every command path (``("paper", "table2")``, ...) with its parser, depth first."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append(((*path, name), sub))
                out += _commands(sub, (*path, name))
    return out


def _required(parser: argparse.ArgumentParser) -> list[str]:
    """What a call without arguments lacks: required positionals, options and subcommands."""
    names = []
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            if a.required:
                names.append(a.metavar or a.dest)
        elif not a.option_strings and a.nargs not in ("?", "*", argparse.SUPPRESS):
            names.append(a.metavar or a.dest)
        elif a.option_strings and a.required:
            names.append("/".join(a.option_strings))
    return names


COMMANDS = _commands(build_parser())
IDS = [" ".join(path) for path, _ in COMMANDS]
WITH_REQUIRED = [(path, sub) for path, sub in COMMANDS if _required(sub)]


def test_the_commands_are_found() -> None:
    names = set(IDS)
    assert {"ik", "fk", "plan", "view", "animate", "demo", "paper", "paper table2", "paper workspace"} <= names
    assert ("ik",) in [p for p, _ in WITH_REQUIRED] and ("demo",) not in [p for p, _ in WITH_REQUIRED]


@pytest.mark.parametrize(("path", "sub"), COMMANDS, ids=IDS)
def test_help(path: tuple[str, ...], sub: argparse.ArgumentParser, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main([*path, "--help"])
    out, err = capsys.readouterr()
    assert exit_.value.code == 0, err
    assert out.startswith(f"usage: arm5 {' '.join(path)}"), out[:200]
    assert err == ""


@pytest.mark.parametrize(("path", "sub"), WITH_REQUIRED, ids=[" ".join(p) for p, _ in WITH_REQUIRED])
def test_missing_arguments_are_a_one_line_error(
    path: tuple[str, ...], sub: argparse.ArgumentParser, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(list(path))
    out, err = capsys.readouterr()
    assert exit_.value.code == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"arm5 {' '.join(path)}: error: "), err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["ik"], "arm5 ik: error: the following arguments are required: X, Y, Z"),
        (["ik", "1", "2"], "arm5 ik: error: the following arguments are required: Z"),
        (["ik", "1", "2", "a"], "arm5 ik: error: argument Z: invalid float value: 'a'"),
    ],
)
def test_ik_position_errors(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert capsys.readouterr().err.strip() == message
