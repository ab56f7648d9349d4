"""docs/benchmarks.md holds what `make bench` printed: a block per benchmark script, put there by
benchmarks/splice_doc.py, and numbers that agree with each other (ratios with the times they
divide, goals with the numbers they judge, line limits with the bytes and the baud rate)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]
DOC = ROOT / "docs" / "benchmarks.md"
TEXT = DOC.read_text(encoding="utf-8")


def _splice_module():
    spec = importlib.util.spec_from_file_location("splice_doc", ROOT / "benchmarks" / "splice_doc.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


SPLICE = _splice_module()
BLOCKS = SPLICE.blocks(TEXT)


def _rows(block: str, header: str) -> list[list[str]]:
    """The rows (cells) of the markdown table in ``block`` whose header row starts with ``header``."""
    lines = block.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith(f"| {header}"))
    rows = []
    width = lines[start].count("|")
    for line in lines[start + 2 :]:
        if not line.startswith("|") or line.count("|") != width or set(line) <= set("|-: "):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


def _x(cell: str) -> float:
    return float(cell.replace("x", "").replace(",", "").split()[0])


def _half(cell: str) -> float:
    """Half a unit of the last printed digit of a number cell (its rounding)."""
    digits = cell.replace("x", "").replace(",", "").split()[0]
    return 0.5 * 10.0 ** -(len(digits.split(".")[1]) if "." in digits else 0)


def _ratio_agrees(ratio: str, num: str, den: str) -> bool:
    """``ratio`` (printed) is ``num / den`` (printed) within the rounding of all three."""
    a, b, r = _x(num), _x(den), _x(ratio)
    lo, hi = (a - _half(num)) / (b + _half(den)), (a + _half(num)) / (b - _half(den))
    return lo - _half(ratio) - 1e-12 <= r <= hi + _half(ratio) + 1e-12


def test_every_benchmark_script_has_its_block_and_every_block_a_script() -> None:
    scripts = {p.name for p in (ROOT / "benchmarks").glob("bench_*.py")}
    assert scripts == set(BLOCKS), (
        f"without a block: {scripts - set(BLOCKS)}; without a script: {set(BLOCKS) - scripts}"
    )
    assert all(TEXT.count(SPLICE.begin(s)) == 1 and TEXT.count(SPLICE.end(s)) == 1 for s in scripts)
    assert all(BLOCKS[s].strip() for s in scripts), "an empty block: run make bench"


def test_make_bench_writes_this_page_and_the_readme_points_here() -> None:
    makefile = (ROOT / "Makefile").read_text()
    target = makefile[makefile.index("\nbench:") : makefile.index("\nfirmware:")]
    assert "> $(OUT)/bench/$$name.md" in target and "benchmarks/splice_doc.py $(OUT)/bench docs/benchmarks.md" in target
    readme = (ROOT / "README.md").read_text()
    assert "[docs/benchmarks.md](docs/benchmarks.md)" in readme and "| solver |" not in readme


def test_the_splice_replaces_blocks_keeps_prose_and_adds_new_scripts(tmp_path: Path) -> None:
    doc = "# B\n\nprose one\n\n" + SPLICE.begin("bench_a.py") + "old\n" + SPLICE.end("bench_a.py") + "\nprose two\n"
    out = SPLICE.splice(
        doc, {"bench_a.py": "| a | b |\n|---|---|\n| 1 | 2 |\n", "bench_z.py": "x  y\n1  2\n"}, "*h*\n\n"
    )
    assert out.startswith("# B\n\nprose one\n\n") and out.count("prose two") == 1 and "old" not in out
    assert SPLICE.blocks(out)["bench_a.py"] == "*h*\n\n| a | b |\n|---|---|\n| 1 | 2 |\n"
    assert SPLICE.blocks(out)["bench_z.py"] == "*h*\n\n```text\nx  y\n1  2\n```\n"  # fixed-width: a text block
    assert SPLICE.splice(out, {}, "*h*\n\n") == out
    (tmp_path / "bench_a.py.md").write_text("| a |\n|---|\n| 3 |\n")
    page = tmp_path / "benchmarks.md"
    page.write_text(doc)
    assert SPLICE.main([str(tmp_path), str(page)]) == 0
    assert "| 3 |" in SPLICE.blocks(page.read_text())["bench_a.py"] and "make bench` on" in page.read_text()


def test_kinematics_ratios_and_goals() -> None:
    block = BLOCKS["bench_kinematics.py"]
    rows = _rows(block, "quantity")
    for quantity in ("FK", "Jacobian"):
        mine = [r for r in rows if r[0] == quantity]
        assert "raw Pinocchio" in mine[0][1]
        for r in mine:
            assert _ratio_agrees(r[3], r[2], mine[0][2]), r
    for name, limit, ratio, verdict in re.findall(
        r"- (Arm\.\w+) at most (\d+)x raw Pinocchio: ([\d.]+)x -> (\w+)", block
    ):
        row = next(r for r in rows if f"arm5_pin {name}" in r[1])
        assert _x(row[3]) == float(ratio) and verdict == ("met" if float(ratio) <= float(limit) else "not met")


def test_urdf_and_dynamics_ratios() -> None:
    for r in _rows(BLOCKS["bench_urdf.py"], "arm"):
        assert _ratio_agrees(r[4], r[2], r[3]), r
        assert r[5] == ("yes" if _x(r[4]) <= 1.5 else "no"), r
    for r in _rows(BLOCKS["bench_dynamics.py"], "per call"):
        assert _ratio_agrees(r[3], r[1], r[2]), r


def test_ik_medians_against_roboticstoolbox() -> None:
    block = BLOCKS["bench_ik.py"]
    rows = _rows(block, "solver")
    header = next(line for line in block.splitlines() if line.startswith("| solver"))
    columns = [c.strip() for c in header.strip().strip("|").split("|")]
    median = next(k for k, c in enumerate(columns) if c.startswith("median per solve"))
    versus = columns.index("median vs rtb ik_LM")
    rtb = next(r for r in rows if r[0] == "roboticstoolbox ETS.ik_LM (C++)")
    for r in rows:
        ratio, word = r[versus].split(" ")
        slower = _ratio_agrees(ratio, r[median], rtb[median]) and word == "slower"
        faster = _ratio_agrees(ratio, rtb[median], r[median]) and word == "faster"
        assert slower or faster, r
        success, within, reached = (float(c.rstrip("%")) for c in r[1:4])
        assert success <= min(within, reached), r  # a success is within the limits and reaches


def test_trajectory_ratios_to_ruckig() -> None:
    rows = _rows(BLOCKS["bench_trajectory.py"], "planner")
    assert rows[0][0].startswith("ruckig") and float(rows[0][2]) == 1.0 and len(rows) >= 10
    for r in rows:
        assert _ratio_agrees(r[2], r[1], rows[0][1]), r
    said = re.search(r"within 2x ruckig: ([\d.]+)x \((met|not met)", BLOCKS["bench_trajectory.py"])
    planner = next(r for r in rows if "MovePlanner(arm).plan" in r[0])
    assert said and float(said[1]) == float(planner[2]) and said[2] == ("met" if float(said[1]) <= 2 else "not met")


def test_collision_checks_against_raw_pinocchio() -> None:
    rows = _rows(BLOCKS["bench_collision.py"], "check")
    assert rows[0][0].startswith("raw pinocchio") and len(rows) == 4
    for r in rows:
        assert _ratio_agrees(r[2], r[1], rows[0][1]), r


def test_the_serial_line_limits_are_the_bytes_at_the_baud_rate() -> None:
    for r in _rows(BLOCKS["bench_serial.py"], "exchange"):
        limit = int(r[1]) * 10 / 115200 * 1e3  # ms: 10 bits a byte
        assert float(r[2]) == pytest.approx(limit, abs=0.006), r
        assert _ratio_agrees(r[4], r[3], r[2]), r
