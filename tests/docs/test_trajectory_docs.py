"""The Python examples of docs/trajectory.md run and print what the text says."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "trajectory.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)


def test_the_document_has_examples():
    assert len(BLOCKS) >= 4


@pytest.mark.parametrize("code", BLOCKS, ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_example_runs(code, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, str(DOC), "exec"), {})  # noqa: S102 - the documentation's own examples
    out = capsys.readouterr().out
    if "0.728 s" in code:
        assert out.strip() == "0.728 s"
        assert (tmp_path / "out" / "move.csv").exists() and (tmp_path / "out" / "move.png").exists()
    if "[0. 0.]" in code:
        lines = out.strip().splitlines()
        assert lines[-1] == "[0. 0.]"
