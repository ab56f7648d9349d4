"""``arm5 check-collision`` and ``arm5 plan --scene``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.cli import main
from arm5_pin.collision import CollisionChecker, Scene, check_motion
from arm5_pin.trajectory.io import read_csv

CRATE = """
[[object]]
name = "table"
type = "plane"
z_m = -0.02
allow = ["base_link", "link1"]

[[object]]
name = "crate"
type = "box"
size_m = [0.06, 0.06, 0.5]
xyz_m = [0.0, 0.12, 0.25]
"""


def test_check_collision_names_the_pair_and_exits_1(capsys) -> None:
    assert main(["check-collision", "90", "0", "-30", "0", "90", "--deg", "--scene", "paper"]) == 1
    out = capsys.readouterr().out
    assert "in collision: link5 / table" in out and "minimum distance -" in out
    assert main(["check-collision", "90", "90", "0", "0", "90", "--deg", "--scene", "paper", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["in_collision"] is False and d["pairs"] == [] and d["min_distance_m"] > 0.01
    assert d["scene"] == ["table", "conveyor", "conveyor_return", "station"]
    assert main(["check-collision", "1.57", "1.57", "0", "0", "1.57", "--json"]) == 0  # self only
    assert json.loads(capsys.readouterr().out)["scene"] == []


def test_plan_with_a_scene_goes_around_the_crate(tmp_path, capsys) -> None:
    scene_file = tmp_path / "crate.toml"
    scene_file.write_text(CRATE)
    out = tmp_path / "plan"
    args = ["plan", "--scene", str(scene_file), "--from", "30", "90", "0", "0", "90"]
    assert main([*args, "--to", "150", "90", "0", "0", "90", "--deg", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "solved with rrtconnect" in err
    arm = Arm.default()
    t, Q = read_csv(out / "trajectory.csv", arm.joint_names)
    checker = CollisionChecker(arm, Scene.from_file(scene_file))
    assert np.allclose(Q[0], np.radians([30, 90, 0, 0, 90]), atol=1e-9)
    assert np.allclose(Q[-1], np.radians([150, 90, 0, 0, 90]), atol=1e-9)
    assert check_motion(Q, checker).free  # the CSV's setpoints joined by straight lines


def test_plan_without_a_path_exits_1_with_the_reason(tmp_path, capsys) -> None:
    out = tmp_path / "none"
    code = main(
        ["plan", "--scene", "paper", "--from", "90", "90", "0", "0", "90", "--to", "90", "0", "-30", "0", "90"]
        + ["--deg", "--out", str(out)]
    )
    assert code == 1
    err = capsys.readouterr().err
    assert "no collision-free motion (goal_in_collision)" in err and "link5 / table" in err
    assert not out.exists()
    with pytest.raises(SystemExit):
        main(["check-collision", "1", "--scene", ""])


@pytest.mark.browser
def test_view_and_animate_take_a_scene(tmp_path, capsys) -> None:
    assert main(["view", "90", "0", "-30", "0", "90", "--deg", "--scene", "paper", "--exit-after", "0"]) == 0
    assert "in collision: link5 / table (shown red)" in capsys.readouterr().err
    out = tmp_path / "move.html"
    args = ["animate", "--from", "30", "90", "0", "0", "90", "--to", "150", "90", "0", "0", "90", "--deg"]
    assert main([*args, "--scene", "paper", "--out", str(out)]) == 0
    assert "collision check: free (clearance >=" in capsys.readouterr().err
    assert out.stat().st_size > 10_000
    args = ["animate", "--from", "90", "90", "0", "0", "90", "--to", "90", "0", "-30", "0", "90", "--deg"]
    assert main([*args, "--scene", "paper", "--out", str(out)]) == 0
    assert "warning: the motion collides: link5 / table at" in capsys.readouterr().err
