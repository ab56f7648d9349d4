"""``arm5 check-collision`` and ``arm5 plan --scene``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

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
    assert check_motion(Q, checker).success  # the CSV's setpoints joined by straight lines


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


ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
PANDA = ROBOTS / "panda_description/urdf/panda.urdf"


def test_collision_pairs_of_the_paper_arm(capsys) -> None:
    assert main(["collision-pairs"]) == 0
    out = capsys.readouterr().out
    assert "41 pairs of collision shapes on different links, 9 checked, 32 not (20000 random configurations" in out
    assert "margin 10 mm; SRDF: none" in out
    rows = {tuple(line.split()[:7]) for line in out.splitlines()}
    assert ("base_link", "/", "link3", "base_link_0", "/", "link3_1", "yes") in rows  # within 1 cm: checked
    (always,) = [line.split() for line in out.splitlines() if "link3_1 / link5_1" in line]
    assert always[6:8] == ["no", "always"] and float(always[8]) >= 95.0
    assert "adjacent: links joined by a joint (or by links without shapes): not checked" in out


def test_collision_pairs_json_with_and_without_the_srdf(capsys) -> None:
    args = ["collision-pairs", "--arm", str(PANDA), "--tip", "panda_hand", "--json"]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["srdf"] == str(ROBOTS / "panda_description/srdf/panda.srdf") and d["samples"] == 20000
    assert d["enabled"] + d["disabled"] == len(d["pairs"]) and d["reasons"]["srdf"] > 20
    (row,) = [p for p in d["pairs"] if sorted(p["links"]) == ["panda_link5", "panda_link7"]]
    assert row["enabled"] is False and row["reason"] == "srdf" and row["collision_fraction"] > 0.05
    assert main([*args, "--no-srdf"]) == 0
    d2 = json.loads(capsys.readouterr().out)
    (row2,) = [p for p in d2["pairs"] if sorted(p["links"]) == ["panda_link5", "panda_link7"]]
    assert d2["srdf"] is None and row2["enabled"] is True and row2["reason"] == "sometimes"
    assert row2["collision_fraction"] == row["collision_fraction"]  # the same samples, another decision
    assert d2["enabled"] > d["enabled"]


def test_collision_pairs_bad_srdf_options(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit):
        main(["collision-pairs", "--srdf", "x.srdf", "--no-srdf"])
    assert main(["collision-pairs", "--srdf", "x.srdf"]) == 2
    assert "--srdf: only with a URDF arm" in capsys.readouterr().err
    bad = tmp_path / "bad.srdf"
    bad.write_text("<robot><disable_collisions link1='panda_link0' link2='nowhere'/></robot>")
    assert main(["collision-pairs", "--arm", str(PANDA), "--tip", "panda_hand", "--srdf", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.srdf: disable_collisions[0].link2: no link 'nowhere' in the URDF" in err


def test_collision_pairs_shows_progress_while_computing_then_caches(tmp_path: Path) -> None:
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(Arm.default().urdf)
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "arm5_pin.cli", "collision-pairs", "--arm", str(urdf)]
    first = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert "computing spheres and pairs" in first.stderr and "self pairs from 20000 samples" in first.stderr
    second = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0 and "computing" not in second.stderr
    assert second.stdout == first.stdout and "9 checked, 32 not" in first.stdout
