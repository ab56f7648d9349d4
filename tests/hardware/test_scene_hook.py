"""The scene hook on the command line: ``arm5 jog --scene`` slows and stops before contact,
``arm5 run --scene`` refuses a colliding program before anything is sent (emulated board)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from arm5_pin.cli import main
from arm5_pin.collision import CollisionChecker, Scene
from arm5_pin.hardware.emulator import EmulatedBoard
from arm5_pin.motion.jog import CheckerScene, JogController
from arm5_pin.planning.program import Program, Waypoint

START_DEG = [90.0, 60.0, -30.0, 45.0, 90.0]
A = np.radians(START_DEG)
B = np.radians([60.0, 70.0, -20.0, 30.0, 90.0])


def _box_file(path, size, center):
    path.write_text(
        "[[object]]\n"
        'name = "box"\n'
        'type = "box"\n'
        f"size_m = [{size}, {size}, {size}]\n"
        f"xyz_m = [{center[0]:.6f}, {center[1]:.6f}, {center[2]:.6f}]\n"
    )
    return path


def test_checker_scene_adapts_the_collision_checker(arm):
    scene = Scene()
    scene.add_box("box", (0.04, 0.04, 0.04), tuple(arm.fk(A)[:3, 3] + [0.10, 0.0, 0.0]))
    checker = CollisionChecker(arm, scene)
    s = CheckerScene(checker)
    assert s.is_free(A) and s.distance(A) == pytest.approx(checker.distance(A).distance, abs=1e-5)
    # jogging +x towards the box: slowed, then stopped short of it
    c = JogController(arm, A, linear_speed=0.03, scene=s)
    c.held.add("+x")
    steps = [c.step() for _ in range(400)]  # 8 s: far more than the 6 cm to the box
    assert any(st.reason == "obstacle" for st in steps)
    assert steps[-1].scale < 0.05
    assert 0.0 < s.distance(c.q) < c.slow_distance
    assert c.q is not None and checker.in_collision(c.q) is False


@pytest.mark.slow
@pytest.mark.firmware
def test_cli_jog_towards_a_box_stops_before_contact(arm, tmp_path, capsys):
    p0 = arm.fk(A)[:3, 3]
    scene = _box_file(tmp_path / "scene.toml", 0.04, p0 + [0.10, 0.0, 0.0])
    keys = tmp_path / "keys.txt"
    keys.write_text("0 w down\n4 w up\n")  # 4 s at 3 cm/s: 12 cm, the box is 6 cm away
    argv = ["jog", "--port", "sim", "--keys", str(keys), "--start", *map(str, START_DEG), "--scene", str(scene)]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    q = np.radians(out["q_deg"])
    checker = CollisionChecker(arm, Scene.from_file(scene))
    d = checker.distance(q).distance
    moved = np.array(out["tool_m"]) - p0
    assert moved[0] > 0.02, moved  # it did go towards the box
    assert 0.0 < d < 0.03, d  # and stopped short of it
    assert out["board_setpoints"] > 0 and out["board_state"] == "ACTIVE"


def _prog_file(arm, path):
    return Program.from_waypoints(arm, [Waypoint("a", A), Waypoint("b", B, "line")], speed=0.8).save(path)


@pytest.mark.slow
@pytest.mark.firmware
def test_cli_run_through_a_box_is_refused_before_anything_is_sent(arm, tmp_path, capsys):
    mid = (arm.fk(A)[:3, 3] + arm.fk(B)[:3, 3]) / 2  # the straight tool line goes through it
    scene = _box_file(tmp_path / "scene.toml", 0.03, mid)
    checker = CollisionChecker(arm, Scene.from_file(scene))
    assert not checker.in_collision(A) and not checker.in_collision(B)  # only the motion collides
    prog = _prog_file(arm, tmp_path / "p.toml")
    board = EmulatedBoard()
    port = board.start()
    try:
        assert main(["run", str(prog), "--port", port, "--scene", str(scene), "--yes"]) == 2
        err = capsys.readouterr().err
        assert "collid" in err and "box" in err, err
        t0 = board.board_time()
        while board.board_time() < t0 + 0.3:  # 0.3 s of the board's own time for a late frame to arrive
            time.sleep(0.01)
        assert board.pulses().delimiters.size == 0  # not one frame reached the board
        # the same program without the scene runs (--yes: a device path, the board's pose confirmed)
        assert main(["run", str(prog), "--port", port, "--yes"]) == 0
        assert board.pulses().delimiters.size > 0
    finally:
        board.close()


def test_plan_program_with_a_checker_names_the_pair(arm, tmp_path):
    from arm5_pin.planning.program import ProgramError, plan_program

    mid = (arm.fk(A)[:3, 3] + arm.fk(B)[:3, 3]) / 2
    checker = CollisionChecker(arm, Scene.from_file(_box_file(tmp_path / "s.toml", 0.03, mid)))
    prog = Program.load(_prog_file(arm, tmp_path / "p.toml"))
    with pytest.raises(ProgramError, match=r"line to b.*collides: \w+ touches box"):
        plan_program(arm, prog, checker=checker)
    # a box out of the way: planned
    far = CollisionChecker(arm, Scene.from_file(_box_file(tmp_path / "f.toml", 0.03, mid + [0.0, 0.0, 0.3])))
    assert [s.label for s in plan_program(arm, prog, checker=far).segments] == ["step 2 (line to b)"]
