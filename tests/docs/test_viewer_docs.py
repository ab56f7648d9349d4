"""docs/viewer.md: its Python examples run and write what they say, and its command-line table
states the defaults the commands use."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from arm5_pin import Arm
from arm5_pin.cli import build_parser, main
from arm5_pin.trajectory import plan_move

DOC = Path(__file__).resolve().parents[2] / "docs" / "viewer.md"
TEXT = DOC.read_text(encoding="utf-8")
BLOCKS = re.findall(r"```python\n(.*?)```", TEXT, flags=re.S)


def _row(option: str) -> list[str]:
    """The cells of the command-line table's row for ``option``."""
    for line in TEXT.splitlines():
        if line.startswith(f"| `{option}"):
            return [c.strip() for c in line.strip("|").split("|")]
    raise AssertionError(f"no table row for {option}")


def _subparser(name: str):
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return sub.choices[name]


@pytest.mark.browser
@pytest.mark.slow
def test_python_examples_write_what_they_say(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert len(BLOCKS) == 4
    monkeypatch.chdir(tmp_path)  # out/ does not exist: save_html and save_png create it
    ns: dict = {}
    try:
        for code in BLOCKS:
            exec(compile(code, str(DOC), "exec"), ns)  # noqa: S102 - the documentation's own examples
        html = (tmp_path / "out" / "motion.html").read_text(encoding="utf-8")
        assert "MeshCat" in html
        assert Image.open(tmp_path / "out" / "motion.png").size == (800, 600)
        assert Image.open(tmp_path / "out" / "arm.png").size == (800, 600)
        assert ns["viewer"].url.startswith("http://127.0.0.1:")
        assert "srcdoc" in ns["viewer"].static_cell(height=400).data  # the snapshot cell, no server URL
    finally:
        for name in ("viewer", "server"):
            if name in ns:
                ns[name].close()


def test_the_duration_default_is_the_one_stated(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cells = _row("--duration S")
    stated = re.search(r"([0-9.]+) s for `--from ([-0-9 ]+) --to ([-0-9 ]+)`", cells[2])
    assert stated, cells
    seconds, q_from, q_to = float(stated[1]), stated[2].split(), stated[3].split()
    assert "at least 1 s" not in TEXT
    planned = plan_move(np.array(q_from, float), np.array(q_to, float), profile="quintic", arm=Arm.default())
    assert round(planned.duration, 3) == seconds
    out = tmp_path / "motion.html"
    assert main(["animate", "--from", *q_from, "--to", *q_to, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"animation of --from/--to: {seconds:.3f} s at 30 Hz" in err
    assert out.exists()


def test_the_table_states_the_parser_defaults() -> None:
    animate = _subparser("animate")
    defaults = {a.dest: a.default for a in animate._actions}
    assert defaults["profile"] == "quintic" and f"`{defaults['profile']}`" in _row("--profile P")[2]
    assert _row("--rate HZ")[2] == f"{defaults['rate']:g}"
    for profile in ("cubic", "quintic", "trapezoid", "scurve"):
        assert f"`{profile}`" in _row("--profile P")[1]
    assert _row("--port P")[2] == "first free from 7000"


def test_the_remote_jupyter_advice_keeps_the_server_local() -> None:
    tunnel = re.search(r"\$ ssh -N -L 7000:127\.0\.0\.1:7000 \S+", TEXT)
    assert tunnel, "the SSH tunnel command"
    assert "0.0.0.0" not in TEXT.split("## In Jupyter")[1]


def test_the_decimate_option_is_the_one_stated() -> None:
    animate = _subparser("animate")
    defaults = {a.dest: a.default for a in animate._actions}
    assert defaults["decimate"] is None and _row("--decimate F")[2] == "all triangles"
    args = build_parser().parse_args(["animate", "--from", "0", "0", "0", "0", "0", "--to", "0", "1", "-1", "0", "0"])
    assert args.decimate is None
    assert "decimate=None" in TEXT and "`tests/viz/test_animation_size.py`" in TEXT
