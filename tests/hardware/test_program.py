"""Teach and replay: program files, planning (and refusing) before anything moves, streaming
to the emulated board."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin.cli import main
from arm5_pin.hardware.jog import Waypoint, start_pose
from arm5_pin.hardware.ports import open_bridge
from arm5_pin.hardware.program import Program, ProgramError, plan_program, run_plan
from arm5_pin.hardware.servo import ServoMap

A = np.radians([90.0, 60.0, -30.0, 45.0, 90.0])
B = np.radians([60.0, 70.0, -20.0, 30.0, 90.0])


def _prog(arm):
    return Program.from_waypoints(
        arm, [Waypoint("a", A), Waypoint("b", B, "line"), Waypoint("g", B, "io"), Waypoint("a", A)], speed=0.8
    )


def test_program_round_trip_keeps_steps_and_poses(arm, tmp_path):
    prog = _prog(arm)
    path = prog.save(tmp_path / "p.toml")
    text = path.read_text()
    assert "# arm5 program" in text and "placeholder" in text
    back = Program.load(path)
    assert [s.describe() for s in back.steps] == ["joint to a", "line to b", "gripper toggle", "joint to a"]
    assert back.speed == 0.8
    assert np.allclose(back.waypoints["b"]["tool_xyz_m"], arm.fk(B)[:3, 3], atol=1e-6)


def test_plan_joint_and_line_moves_within_limits(arm):
    q0 = np.radians([80.0, 70.0, -30.0, 40.0, 90.0])
    plan = plan_program(arm, _prog(arm), q_start=q0)
    assert [s.kind for s in plan.segments] == ["joint", "line", "command", "joint"]
    t, q, events = plan.samples(50.0)
    assert np.allclose(q[0], q0) and np.allclose(q[-1], A, atol=1e-9)
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert np.all(speed <= arm.velocity_limit * 0.8 * 1.05)
    # the line: tool positions on the segment from a to b
    seg = plan.segments[1].trajectory
    _, ql = seg.resample(50.0)
    p = np.array([arm.fk(x)[:3, 3] for x in ql])
    pa, pb = arm.fk(A)[:3, 3], arm.fk(B)[:3, 3]
    u = (pb - pa) / np.linalg.norm(pb - pa)
    off = (p - pa) - np.outer((p - pa) @ u, u)
    assert np.max(np.linalg.norm(off, axis=1)) < 1e-4
    assert events and events[0][1].command == "gripper toggle"
    # half the speed takes longer
    assert plan_program(arm, _prog(arm), q_start=q0, speed=0.4).duration > plan.duration * 1.5
    assert len(plan_program(arm, _prog(arm), q_start=q0, loops=2).segments) == 7  # loop 2 starts at a


def test_refusals_name_the_step(arm, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(
        '[program]\nspeed = 0.5\n[[waypoints]]\nname = "far"\ntool_xyz_m = [1.0, 0.0, 0.0]\n'
        '[[steps]]\nmove = "joint"\nto = "far"\n'
    )
    with pytest.raises(ProgramError, match="waypoint far.*unreachable"):
        plan_program(arm, Program.load(f), q_start=A)
    f.write_text('[[waypoints]]\nname = "x"\nq_deg = [90, 60, -30, 45, 270]\n[[steps]]\nmove = "joint"\nto = "x"\n')
    with pytest.raises(ProgramError, match="outside the joint limits"):
        plan_program(arm, Program.load(f), q_start=A)
    f.write_text(
        '[[waypoints]]\nname = "x"\nq_deg = [90, 60, -30, 45, 90]\ntool_xyz_m = [0.1, 0.1, 0.1]\n'
        '[[steps]]\nmove = "joint"\nto = "x"\n'
    )
    with pytest.raises(ProgramError, match="calibration changed"):
        plan_program(arm, Program.load(f), q_start=B)
    f.write_text('[[steps]]\nmove = "joint"\nto = "nowhere"\n')
    with pytest.raises(ProgramError, match="steps\\[0\\].to"):
        Program.load(f)
    # a scene that forbids joint1 below 70 deg: the move to b collides
    with pytest.raises(ProgramError, match="step 2.*collision"):
        plan_program(arm, _prog(arm), q_start=A, is_free=lambda q: q[0] > np.radians(70))


@pytest.mark.firmware
def test_run_plan_on_the_emulated_board(arm):
    br = open_bridge("sim")
    try:
        q0 = start_pose(br, A)
        plan = plan_program(arm, _prog(arm), q_start=q0)
        rep = run_plan(br, plan)
        st = br.status()
        assert rep.setpoints == st.stream_setpoints and st.stream_gaps == 0 and st.watchdog_trips == 0
        assert rep.commands == ["gripper toggle"]
        assert np.allclose(ServoMap(br.params).angle(np.array(st.pulse_us)), A, atol=np.radians(0.1))
    finally:
        br.close()


@pytest.mark.slow
@pytest.mark.firmware
def test_cli_teach_then_run(tmp_path, capsys):
    keys = tmp_path / "keys.txt"
    keys.write_text("0.0 p down\n0.0 p up\n0.05 w down\n0.6 w up\n0.7 l down\n0.7 l up\n0.75 g down\n0.8 q down\n")
    prog = tmp_path / "prog.toml"
    start = ["--start", "90", "60", "-30", "45", "90"]
    assert main(["teach", "--port", "sim", "--keys", str(keys), "-o", str(prog), "--names", "home,out", *start]) == 0
    assert "3 steps" in capsys.readouterr().out
    p = Program.load(prog)
    assert list(p.waypoints) == ["home", "out"] and [s.move for s in p.steps] == ["joint", "line", "command"]
    assert main(["run", str(prog), "--port", "sim", "--loop", "2", "--speed", "0.8", *start]) == 0
    out = capsys.readouterr().out
    assert "ran" in out and "0 gaps, 0 watchdog trips" in out
    html = tmp_path / "preview.html"
    assert main(["run", str(prog), "--port", "sim", "--plan-only", "--preview", str(html)]) == 0
    assert html.stat().st_size > 10000
    # refused before the port is opened
    bad = tmp_path / "bad.toml"
    bad.write_text('[[waypoints]]\nname = "far"\ntool_xyz_m = [1.0, 0, 0]\n[[steps]]\nmove = "joint"\nto = "far"\n')
    assert main(["run", str(bad), "--port", "/dev/does-not-exist"]) == 2
    assert "unreachable" in capsys.readouterr().err
