"""The Python examples of docs/ik.md run as written (in order, one namespace)."""

from __future__ import annotations

import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "ik.md"


def test_doc_examples_run() -> None:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) >= 6
    ns: dict = {}
    for code in blocks:
        exec(compile(code, str(DOC), "exec"), ns)  # noqa: S102 - the documentation's own examples
    # the values the text promises
    assert ns["res"].success and ns["T"].shape == (4, 4)
    assert ns["valid"].shape == (10_000, 4)
    assert ns["arm"].within_limits(ns["q_next"])
    # the closed form's starts: the answer's own branch first, within the limits
    assert ns["inside"][0] and abs(ns["starts"][0] - ns["q_made"]).max() < 1e-9
    assert ns["starts"].shape[1] == 5 and ns["inside"].shape == (len(ns["starts"]),)
