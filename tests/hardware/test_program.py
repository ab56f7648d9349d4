"""Teach and replay: program files, planning (and refusing) before anything moves, streaming
to the emulated board."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin.cli import main
from arm5_pin.hands_on import run_plan, start_pose
from arm5_pin.hardware.ports import open_bridge
from arm5_pin.hardware.servo import ServoMap
from arm5_pin.planning.program import Program, ProgramError, Waypoint, plan_program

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
    plan = plan_program(arm, _prog(arm), q0=q0)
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
    assert plan_program(arm, _prog(arm), q0=q0, speed=0.4).duration > plan.duration * 1.5
    assert len(plan_program(arm, _prog(arm), q0=q0, loops=2).segments) == 7  # loop 2 starts at a
    assert np.array_equal(plan.q0, q0)
    # the old names keep working for one release, with a warning at the caller's line
    with pytest.warns(DeprecationWarning, match=r"plan_program\(q_start=\.\.\.\) is deprecated: use q0=") as w:
        old = plan_program(arm, _prog(arm), q_start=q0)
    assert w[0].filename == __file__ and old.duration == plan.duration
    with pytest.warns(DeprecationWarning, match="q_start is deprecated"):
        assert np.array_equal(old.q_start, old.q0)


def test_refusals_name_the_step(arm, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(
        '[program]\nspeed = 0.5\n[[waypoints]]\nname = "far"\ntool_xyz_m = [1.0, 0.0, 0.0]\n'
        '[[steps]]\nmove = "joint"\nto = "far"\n'
    )
    with pytest.raises(ProgramError, match="waypoint far.*unreachable"):
        plan_program(arm, Program.load(f), q0=A)
    f.write_text('[[waypoints]]\nname = "x"\nq_deg = [90, 60, -30, 45, 270]\n[[steps]]\nmove = "joint"\nto = "x"\n')
    with pytest.raises(ProgramError, match="outside the joint limits"):
        plan_program(arm, Program.load(f), q0=A)
    f.write_text(
        '[[waypoints]]\nname = "x"\nq_deg = [90, 60, -30, 45, 90]\ntool_xyz_m = [0.1, 0.1, 0.1]\n'
        '[[steps]]\nmove = "joint"\nto = "x"\n'
    )
    with pytest.raises(ProgramError, match="calibration changed"):
        plan_program(arm, Program.load(f), q0=B)
    f.write_text('[[steps]]\nmove = "joint"\nto = "nowhere"\n')
    with pytest.raises(ProgramError, match="steps\\[0\\].to"):
        Program.load(f)
    # a scene that forbids joint1 below 70 deg: the move to b collides
    with pytest.raises(ProgramError, match="step 2.*collision"):
        plan_program(arm, _prog(arm), q0=A, is_free=lambda q: q[0] > np.radians(70))


@pytest.mark.firmware
def test_run_plan_on_the_emulated_board(arm):
    br = open_bridge("sim")
    try:
        q0 = start_pose(br, A)
        plan = plan_program(arm, _prog(arm), q0=q0)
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


# Waypoints taught from the stretched elbow (--start 90 90 0 0 90): the jog's steps leave the
# elbow bent by a degree or two, on either side of straight.
ABOVE = np.radians([90.0, 88.39, 2.57, 6.65, 90.0])
ACROSS = np.radians([90.0, 90.41, -0.86, -2.07, 90.0])


def test_a_line_across_the_stretched_elbow_ends_in_the_taught_angles(arm):
    prog = Program.from_waypoints(arm, [Waypoint("above", ABOVE), Waypoint("grasp", ACROSS, "line")], speed=0.5)
    plan = plan_program(arm, prog, q0=ABOVE, speed=0.3)
    line = plan.segments[-1]
    assert line.kind == "line"
    t, q = line.trajectory.resample(50.0)
    assert np.allclose(q[-1], ACROSS, atol=1e-12) and np.allclose(q[0], ABOVE, atol=1e-9)
    # the tool stays on the straight line between the two waypoints, within 1 mm
    p = arm.fk(q)[:, :3, 3]
    a, b = arm.fk(ABOVE)[:3, 3], arm.fk(ACROSS)[:3, 3]
    u = (b - a) / np.linalg.norm(b - a)
    off = (p - a) - np.outer((p - a) @ u, u)
    assert np.linalg.norm(off, axis=1).max() <= 1e-3
    assert arm.within_limits(q, tol=1e-9).all()


def test_a_line_that_cannot_be_made_says_why_and_what_to_do(arm):
    # from the stretched elbow itself, sideways: a straight line needs unbounded joint accelerations
    start = np.radians([90.0, 90.0, 0.0, 0.0, 90.0])
    side = np.radians([87.06, 82.72, 0.31, 7.55, 90.0])
    prog = Program.from_waypoints(arm, [Waypoint("a", start), Waypoint("b", side, "line")], speed=0.5)
    with pytest.raises(ProgramError, match=r"step 2 \(line to b\)") as exc:
        plan_program(arm, prog, q0=start, speed=0.3)
    msg = str(exc.value)
    assert "singularity" in msg and "joint move (key p" in msg
    # as a joint move the same waypoints plan
    prog.steps[-1].move = "joint"
    assert plan_program(arm, prog, q0=start, speed=0.3).segments[-1].kind == "joint"


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('q_deg = ["90", 60.0, -30.0, 45.0, 90.0]', "waypoints[0].q_deg"),
        ("q_deg = [true, 60.0, -30.0, 45.0, 90.0]", "waypoints[0].q_deg"),
        ('q_deg = "90 60 -30 45 90"', "waypoints[0].q_deg"),
        ("q_deg = [90.0, 60.0, -30.0, 45.0, 90.0]\nspeed = 2", "waypoints[0].speed"),
    ],
)
def test_program_files_with_non_numbers_are_refused_naming_the_field(tmp_path, text, field, capsys):
    path = tmp_path / "p.toml"
    steps = '[[steps]]\nmove = "joint"\nto = "a"\n'
    path.write_text(f'[program]\nspeed = 0.5\n\n[[waypoints]]\nname = "a"\n{text}\n\n{steps}')
    with pytest.raises(ProgramError) as exc:
        Program.load(path)
    assert exc.value.field == field, str(exc.value)
    assert main(["run", str(path), "--port", "sim", "--plan-only"]) == 2
    assert field in capsys.readouterr().err


@pytest.mark.parametrize(
    ("steps", "field"),
    [
        ('[[steps]]\nmove = "joint"\nto = "a"\nsped = 0.5', "steps[0].sped"),
        ('[[steps]]\nmove = "joint"\nto = "a"\nspeed = "0.5"', "steps[0].speed"),
        ('[[steps]]\ncommand = "laser"\nvalue = "on"', "steps[0].command"),
        ('[[steps]]\ncommand = "gripper"\nvalue = 1', "steps[0].value"),
        ('[[steps]]\ncommand = "gripper"\nseconds = "1"', "steps[0].seconds"),
        ('[[steps]]\nmove = "joint"\nto = "a"\n\n[extra]\nx = 1', "extra"),
    ],
)
def test_unknown_program_commands_and_keys_are_refused(tmp_path, steps, field):
    path = tmp_path / "p.toml"
    path.write_text(f'[program]\nspeed = 0.5\n\n[[waypoints]]\nname = "a"\nq_deg = [90, 60, -30, 45, 90]\n\n{steps}\n')
    with pytest.raises(ProgramError) as exc:
        Program.load(path)
    assert exc.value.field == field, str(exc.value)


def test_run_with_a_tiny_speed_is_a_one_line_error(arm, tmp_path, capsys):
    path = _prog(arm).save(tmp_path / "p.toml")
    assert main(["run", str(path), "--port", "sim", "--plan-only", "--speed", "1e-300"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "step 2" in err and "speed 1e-300" in err and "Traceback" not in err
