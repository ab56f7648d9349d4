"""docs/paper.md shows what the commands print and the library returns: every printed block is
the output of the command it stands for, the examples run as doctests, the tables hold the
constants."""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import paper
from arm5_pin.cli import build_parser, main

DOC = Path(__file__).resolve().parents[2] / "docs" / "paper.md"
TEXT = DOC.read_text(encoding="utf-8")


def fenced_blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced block, in order."""
    out, lang, body = [], None, []
    for line in text.splitlines():
        if line.startswith("```"):
            if lang is None:
                lang, body = line[3:].strip(), []
            else:
                out.append((lang, "\n".join(body)))
                lang = None
        elif lang is not None:
            body.append(line)
    return out


BLOCKS = fenced_blocks(TEXT)


@pytest.mark.parametrize(
    "what",
    ["equations", "conclusions", pytest.param("table2", marks=pytest.mark.slow), "workspace"],
)
def test_printed_blocks_are_the_commands_output(what: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["paper", what]) == 0
    printed = capsys.readouterr().out.rstrip("\n")
    first = printed.splitlines()[0]
    shown = [body for lang, body in BLOCKS if not lang and body.splitlines()[:1] == [first]]
    assert len(shown) == 1, f"docs/paper.md shows no block of `arm5 paper {what}` (first line {first!r})"
    assert shown[0] == printed


def test_the_usage_lines_parse() -> None:
    usage = BLOCKS[0][1].splitlines()
    assert len(usage) == 4
    for line in usage:
        argv = re.sub(r"\[[^\]]*\]", "", line).split()[1:]
        build_parser().parse_args(argv)


def test_python_examples_are_doctests(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # the workspace example writes into out/
    examples = [body for lang, body in BLOCKS if lang == "python"]
    assert len(examples) >= 2
    parser, runner = doctest.DocTestParser(), doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    globs: dict = {}
    for k, body in enumerate(examples):
        runner.run(parser.get_doctest(body, globs, f"paper.md[{k}]", str(DOC), 0))
    assert runner.failures == 0 and runner.tries >= 6
    assert (tmp_path / "out" / "workspace_side.png").exists() and (tmp_path / "out" / "workspace_top.png").exists()


def test_the_recovered_cases_table() -> None:
    rows = re.findall(r"^\| (\d) \| (-?[\d.]+) \| (-?[\d.]+) \| (-?[\d.]+) \| (-?[\d.]+) \| (-?[\d.]+) \|$", TEXT, re.M)
    table = np.array([[float(x) for x in r[1:]] for r in rows])
    np.testing.assert_array_equal(table, paper.RECOVERED_CASES_DEG)
