"""``arm5 ik``: solutions printed, unreachable targets exit 1 with the reason, bad input exits 2."""

from __future__ import annotations

import json

import numpy as np

from arm5_pin import Arm
from arm5_pin.cli import main


def test_position_and_axis_solutions(arm: Arm, capsys) -> None:
    q = np.radians([30.0, 60.0, 40.0, -20.0, 90.0])
    T = arm.fk(q)
    args = ["ik", *map(str, T[:3, 3]), "--approach", *map(str, T[:3, 2]), "--all", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["status"] == "converged"
    sols = np.array(out["solutions"])
    assert len(sols) == 2 and np.min(np.abs(sols - q).max(axis=1)) < 1e-6
    assert main(["ik", *map(str, T[:3, 3]), "--deg"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("converged") and "q [deg]" in text and "position error [m]" in text


def test_unreachable_exits_1_with_reason(capsys) -> None:
    assert main(["ik", "1.0", "0.0", "0.0"]) == 1
    out = capsys.readouterr().out
    assert out.startswith("unreachable") and "beyond the arm's reach" in out
    assert main(["ik", "0.15", "0.1", "0.2", "--approach", "0", "1", "0"]) == 1
    assert "orientation_unreachable" in capsys.readouterr().out


def test_bad_input_exits_2(capsys) -> None:
    assert main(["ik", "nan", "0", "0"]) == 2
    assert "target" in capsys.readouterr().err
    assert main(["ik", "0.1", "0.1", "0.2", "--approach", "0", "0", "2"]) == 2
    assert "approach" in capsys.readouterr().err
    assert main(["ik", "0.1", "0.1", "0.2", "--q0", "1", "2"]) == 2
    assert "--q0" in capsys.readouterr().err
    assert main(["ik", "0.1", "0.1", "0.2", "--roll", "0.3"]) == 2
    assert main(["ik", "0.1", "0.1", "0.2", "--mode", "pose", "--approach", "0", "0", "-1"]) == 2
    assert "--roll" in capsys.readouterr().err


def test_pose_mode_with_roll(arm: Arm, capsys) -> None:
    q = np.radians([30.0, 60.0, 40.0, -20.0, 70.0])
    T = arm.fk(q)
    args = ["ik", *map(str, T[:3, 3]), "--approach", *map(str, T[:3, 2]), "--roll", "70", "--deg"]
    assert main([*args, "--mode", "pose", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.allclose(out["solutions"][0], np.degrees(q), atol=1e-5)
