"""`arm5 demo`, the main job: run end to end on one case, streaming to the emulated board."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from arm5_pin.cli import main


def test_demo_runs_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo"
    code = main(["demo", "--out", str(out), "--cases", "1"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    for k in range(1, 9):
        assert f"[{k}/8]" in printed
    assert "every printed digit reproduced: True" in printed
    assert "within speed and acceleration limits: True" in printed
    assert "in the scene (table, conveyor, conveyor_return, station)" in printed
    found = re.search(
        r"(\d+) joint moves by plan_path \((.*)\); independent continuous check \(coal\): collision free, "
        r"clearance along the motion >= (\d+\.\d) mm \((\d+) distance queries\)",
        printed,
    )
    assert found, printed
    assert int(found[1]) == 3 and float(found[3]) > 1.0  # home -> case 1 -> station -> home
    # every acknowledged setpoint applied once, none missing (a retry under load is answered from the
    # board's cache and counted in duplicates, never applied twice, so duplicates may be > 0)
    streamed = re.search(
        r"(\d+) setpoints acknowledged at [\d.]+ Hz, board counted (\d+) applied, (\d+) missing", printed
    )
    assert streamed, printed
    assert int(streamed[1]) == int(streamed[2]) > 0 and int(streamed[3]) == 0
    assert "setpoints: 100%" in printed
    for name in (
        "arm5.urdf",
        "pick_and_place.csv",
        "pick_and_place.png",
        "pick_and_place.html",
        "arm.png",
        "workspace_side.png",
        "workspace_top.png",
        "figure4/figure4_case1_cubic.png",
    ):
        assert (out / name).stat().st_size > 0, name
    assert "MeshCat" in (out / "pick_and_place.html").read_text()


@pytest.mark.browser
def test_demo_animation_holds_the_scene(tmp_path: Path, chromium) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--cases", "2", "--no-stream"]) == 0
    page = chromium().new_page()
    page.goto((out / "pick_and_place.html").as_uri())
    page.wait_for_function(
        "() => ['table', 'conveyor', 'conveyor_return', 'station'].every(n => viewer.scene.getObjectByName(n))",
        timeout=30_000,
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--cases", "7"], "cases: expected case numbers among 1, 2, 3, 4, got [7]"),
        (["--rate", "0"], "--rate: must be 1..1000 Hz, got 0"),
    ],
)
def test_demo_refuses_bad_arguments_before_doing_anything(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, argv: list[str], message: str
) -> None:
    out = tmp_path / "never"
    assert main(["demo", "--out", str(out), *argv]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
