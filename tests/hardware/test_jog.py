"""Jogging with scripted keys against the firmware on the emulated board: the board's pulses."""

from __future__ import annotations

import json

import numpy as np
import pytest

from arm5_pin.cli import main
from arm5_pin.hands_on.keys import ScriptedKeys, parse_key_script
from arm5_pin.hands_on.session import JogSession, start_pose
from arm5_pin.hardware.ports import open_bridge
from arm5_pin.hardware.servo import ServoMap
from arm5_pin.motion.jog import DEFAULT_KEYS, JogController, JogError, KeyEvent, load_keymap

START = np.radians([90.0, 60.0, -30.0, 45.0, 90.0])
PINS = [2, 3, 5, 6, 7]


def test_parse_key_script_and_errors():
    ev = parse_key_script("# move\n0 w down\n0.25 space down\n1.5 plus up  # comment\n")
    assert ev == [KeyEvent(0.0, "w", True), KeyEvent(0.25, " ", True), KeyEvent(1.5, "+", False)]
    with pytest.raises(JogError, match="keys:1"):
        parse_key_script("0 w sideways")
    with pytest.raises(JogError, match="keys:2.*before"):
        parse_key_script("1 w down\n0.5 w up")
    with pytest.raises(JogError, match="not a number"):
        parse_key_script("soon w down")


def test_keymap_remap(tmp_path):
    f = tmp_path / "keys.toml"
    f.write_text('[keys]\ni = "+x"\nspace = ""\n')
    keys = load_keymap(f)
    assert keys["i"] == "+x" and "w" not in keys and " " not in keys
    assert load_keymap() == DEFAULT_KEYS
    f.write_text('[keys]\ni = "fly"\n')
    with pytest.raises(JogError, match="unknown action 'fly'"):
        load_keymap(f)


def _run(c: JogController, script: str, steps: int) -> list:
    keys = ScriptedKeys(parse_key_script(script))
    out = []
    for k in range(steps):
        for e in keys.poll(k * c.dt):
            c.handle(e)
        out.append(c.step())
    return out


def test_controller_cartesian_moves_along_the_key_and_stops(arm):
    c = JogController(arm, START, linear_speed=0.02)
    x0 = arm.fk(START)[:3, 3]
    steps = _run(c, "0 w down\n0.5 w up\n", 40)
    x1 = arm.fk(c.q)[:3, 3]
    assert all(s.moving for s in steps[:25]) and not any(s.moving for s in steps[26:])
    d = x1 - x0
    assert d[0] == pytest.approx(0.02 * 0.5, rel=0.1) and abs(d[1]) < 1e-3 and abs(d[2]) < 1e-3
    # tool frame: +x of tool0 in base axes
    c2 = JogController(arm, START, linear_speed=0.02, frame="tool")
    _run(c2, "0 w down\n0.2 w up\n", 15)
    d2 = arm.fk(c2.q)[:3, 3] - x0
    ax = arm.fk(START)[:3, 0]
    assert d2 @ ax / np.linalg.norm(d2) > 0.99


def test_controller_joint_mode_never_past_a_limit(arm):
    c = JogController(arm, START, mode="joint", joint_speed=2.0)
    _run(c, "0 1 down\n0 1 up\n0.01 plus down\n2.0 plus up\n", 100)
    assert c.q[0] == pytest.approx(arm.upper[0]) and np.allclose(c.q[1:], START[1:])
    s = c.step()
    assert not s.moving


def test_scene_hook_slows_and_stops_before_contact(arm):
    # a wall at x = x0 + 1 cm: free while the tool stays in front of it
    x_wall = arm.fk(START)[0, 3] + 0.01

    class Wall:
        def is_free(self, q):
            return arm.fk(q)[0, 3] < x_wall

        def distance(self, q):
            return x_wall - arm.fk(q)[0, 3]

    c = JogController(arm, START, linear_speed=0.02, scene=Wall(), slow_distance=0.008, stop_distance=0.002)
    steps = _run(c, "0 w down\n", 100)
    xs = [arm.fk(s.q)[0, 3] for s in steps]
    assert max(xs) < x_wall and x_wall - max(xs) < 0.003
    assert steps[-1].moving is False or steps[-1].scale < 0.05
    assert any(s.reason == "obstacle" for s in steps)
    # a plain callable is a scene too, refusing outright
    c = JogController(arm, START, scene=lambda q: False)
    assert _run(c, "0 w down\n", 3)[-1].moving is False


@pytest.fixture(scope="module")
def bridge():
    br = open_bridge("sim")
    yield br
    br.close()


def _pulses_after(board, pin, t_from):
    t, w = board.pulses().on(pin)
    return t[t >= t_from], w[t >= t_from]


@pytest.mark.firmware
def test_jog_session_against_the_emulated_board(bridge, arm):
    servo = ServoMap(bridge.params)
    q0 = start_pose(bridge, START)
    c = JogController(arm, q0, linear_speed=0.03)
    keys = ScriptedKeys(parse_key_script("0.1 r down\n0.8 r up\n"))
    rep = JogSession(bridge, c, keys, tail=0.6).run()
    trace0 = _settled_trace(bridge.board)  # before STATUS adds a frame
    # each period steps 0.03 m/s x 20 ms; a loaded machine (the emulator runs slower than real
    # time) may fit fewer periods into the 0.7 s: the distance follows the setpoints sent
    assert 3 <= rep.setpoints <= 36 and rep.stops == 1 and not rep.estopped
    st = bridge.status()
    assert st.stream_setpoints >= rep.setpoints and st.watchdog_trips == 0
    # the board's last pulses: the tool went up, and only up
    q_board = servo.angle(np.array(st.pulse_us))
    d = arm.fk(q_board)[:3, 3] - arm.fk(START)[:3, 3]
    # (the deadman's STOP halts the board where its ramp is: within one period of the last
    # setpoint on a real board, several when the emulator runs slower than the host)
    commanded = 0.03 * 0.02 * rep.setpoints
    assert 0.5 * commanded < d[2] <= commanded + 0.0005
    assert abs(d[0]) < 0.001 and abs(d[1]) < 0.001
    # the trace by the emulated clock, until 0.3 s past the last frame (the deadman's STOP)
    trace = trace0
    t_stop = trace.delimiters.max()
    for j, pin in enumerate(PINS):
        t, w = trace.on(pin)
        # never past a limit
        assert w.min() >= servo.min_us[j] - 0.5 and w.max() <= servo.max_us[j] + 0.5
        # stopped: from the next period after the STOP on (the compare registers hold the last
        # step already), not one pulse changes. The emulated edges jitter by a few cycles of
        # 1/16 us each; a change is at least one tick (0.5 us) away from the others
        after = w[t > t_stop + 0.021]
        assert after.size >= 5 and np.abs(after - np.median(after)).max() < 0.4


#: Safety net of every wait on the board (s of wall clock): only an emulator that stopped gets there.
PATIENCE = 600.0


def _board_wait(board, until):
    """Wait until the emulated board's own clock reads ``until`` (s), however slowly it runs."""
    import time

    end = time.monotonic() + PATIENCE
    while board.board_time() < until:
        assert time.monotonic() < end, "the emulated board's clock stopped"
        time.sleep(0.01)


def _settled_trace(board, past=0.3):
    """The pin trace once the board's clock is ``past`` s (of its own time) beyond the last frame."""
    _board_wait(board, board.pulses().delimiters.max() + past)
    return board.pulses()


@pytest.mark.firmware
def test_estop_key_cuts_the_pulses(bridge, arm):
    bridge.enable()
    q0 = start_pose(bridge, START)
    c = JogController(arm, q0)
    rep = JogSession(bridge, c, ScriptedKeys(parse_key_script("0 w down\n0.3 space down\n"))).run()
    assert rep.estopped
    st = bridge.status()
    assert st.state.name == "ESTOP" and not st.outputs_on
    bridge.enable()


@pytest.mark.firmware
def test_cli_jog_with_keys_file_and_stdin(tmp_path, capsys, monkeypatch):
    keys = tmp_path / "keys.txt"
    keys.write_text("0 m down\n0 m up\n0.05 2 down\n0.1 plus down\n0.6 plus up\n0.7 q down\n")
    assert main(["jog", "--port", "sim", "--keys", str(keys), "--start", "90", "60", "-30", "45", "90", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["setpoints"] >= 3
    assert out["q_deg"][1] == pytest.approx(60 + 30 * 0.02 * out["setpoints"], abs=0.1)  # 30 deg/s
    assert np.allclose(np.array(out["q_deg"])[[0, 2, 3, 4]], [90, -30, 45, 90])
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO("0 s down\n0.3 s up\n"))
    assert main(["jog", "--port", "sim", "--start", "90", "60", "-30", "45", "90"]) == 0
    assert "setpoints" in capsys.readouterr().out


def test_terminal_keys_on_a_pseudo_terminal():
    import os
    import pty

    from arm5_pin.hands_on.keys import TerminalKeys

    master, slave = pty.openpty()
    with os.fdopen(slave, "rb", buffering=0) as tty:
        keys = TerminalKeys(hold=0.2, stream=tty)
        try:
            os.write(master, b"w")
            assert keys.wait(PATIENCE, 1.0)  # the key has arrived (the terminal passes it on in a while)
            assert keys.poll(1.0) == [KeyEvent(1.0, "w", True)]
            os.write(master, b"w")  # auto-repeat: still held, no new event
            assert keys.wait(PATIENCE, 1.1)
            assert keys.poll(1.1) == []
            assert keys.wait(0.01, 1.1) is False
            assert keys.poll(1.35) == [KeyEvent(1.35, "w", False)]  # released after `hold`
            os.write(master, b" ")
            assert keys.wait(1.0, 1.4) is True
            assert keys.poll(1.4) == [KeyEvent(1.4, " ", True)]
        finally:
            keys.close()
    os.close(master)


@pytest.mark.slow
@pytest.mark.firmware
def test_board_watchdog_holds_when_the_host_dies_mid_motion(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    from arm5_pin.hardware.bridge import ServoBridge
    from arm5_pin.hardware.emulator import EmulatedBoard
    from arm5_pin.hardware.protocol import Flag

    keys = tmp_path / "keys.txt"
    keys.write_text("0 w down\n30 w up\n")  # held for 30 s: the host dies long before
    with EmulatedBoard() as board:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
        cmd = [sys.executable, "-m", "arm5_pin", "jog", "--port", board.port, "--keys", str(keys), "--yes", "--start"]
        proc = subprocess.Popen([*cmd, "90", "60", "-30", "45", "90"], env=env, stderr=subprocess.DEVNULL)
        try:
            end = time.monotonic() + PATIENCE  # (only a jog that never starts gets there)
            while time.monotonic() < end and len(board.pulses().delimiters) < 30:  # streaming
                time.sleep(0.05)
            assert len(board.pulses().delimiters) >= 30
        finally:
            os.kill(proc.pid, signal.SIGKILL)  # the host crashes: no STOP is sent
            proc.wait()
        with ServoBridge(board.port, timeout=2.0) as br:
            # the watchdog (250 ms) trips within a second of the board's clock after the last frame
            st = killed = br.status()
            while not st.flags & Flag.WATCHDOG and st.uptime < killed.uptime + 1.0:
                st = br.wait_board_time(0.01)
            assert st.watchdog_trips == 1 and st.flags & Flag.WATCHDOG and st.outputs_on  # "hold"
            assert not st.flags & Flag.STREAMING and not st.flags & Flag.MOVING
            assert br.wait_board_time(0.3).pulse_us == st.pulse_us  # holds the pose (15 periods later)


def _turned(arm, q0, q1):
    """Rotation of the tool from q0 to q1 as a rotation vector in the tool frame at q0 (rad)."""
    import pinocchio as pin

    return pin.log3(arm.fk(q0)[:3, :3].T @ arm.fk(q1)[:3, :3])


def test_rotation_keys_turn_the_tool_with_the_point_held(arm):
    p0 = arm.fk(START)[:3, 3]
    # tool frame: i = about +x of tool0 (the pitch of this arm), u = about +z (the wrist roll)
    # (k, the other way, straightens the elbow: see the singularity below)
    for key, axis, sign in (("i", 0, 1.0), ("u", 2, 1.0), ("o", 2, -1.0)):
        c = JogController(arm, START, frame="tool", angular_speed=0.5)
        steps = _run(c, f"0 {key} down\n0.2 {key} up\n", 20)
        assert all(s.moving for s in steps[:10]) and not any(s.moving for s in steps[11:])
        r = _turned(arm, START, c.q)
        assert r[axis] == pytest.approx(sign * 0.5 * 0.2, rel=0.1), (key, r)
        assert np.linalg.norm(np.delete(r, axis)) < 1e-3, (key, r)
        assert np.linalg.norm(arm.fk(c.q)[:3, 3] - p0) < 2e-4, key
    # the roll is the wrist roll alone
    c = JogController(arm, START, frame="tool", angular_speed=0.5)
    _run(c, "0 u down\n0.2 u up\n", 20)
    assert np.allclose(c.q[:-1], START[:-1], atol=1e-6) and c.q[-1] - START[-1] == pytest.approx(0.1, rel=0.05)
    # about tool0 y this arm cannot turn with the point held: nothing moves, and it says why
    c = JogController(arm, START, frame="tool", angular_speed=0.5)
    steps = _run(c, "0 y down\n0.2 y up\n", 12)
    assert np.linalg.norm(_turned(arm, START, c.q)) < 1e-3
    assert np.linalg.norm(arm.fk(c.q)[:3, 3] - p0) < 1e-4
    assert steps[0].reason == "turn"


def test_rotation_keys_in_the_base_frame_and_limits(arm):
    p0 = arm.fk(START)[:3, 3]
    # base x is tool0 x at START (joint1 at 90 deg): the same pitch as in the tool frame
    c = JogController(arm, START, frame="base", angular_speed=0.5)
    _run(c, "0 i down\n0.2 i up\n", 12)
    import pinocchio as pin

    r_base = pin.log3(arm.fk(c.q)[:3, :3] @ arm.fk(START)[:3, :3].T)
    assert r_base[0] == pytest.approx(0.1, rel=0.1) and np.linalg.norm(r_base[1:]) < 1e-3
    assert np.linalg.norm(arm.fk(c.q)[:3, 3] - p0) < 2e-4
    # far too fast a turn: every joint stays within its speed limit, the point stays
    c = JogController(arm, START, frame="tool", angular_speed=50.0)
    q = START.copy()
    for s in _run(c, "0 i down\n", 20):
        assert np.all(np.abs(s.q - q) <= arm.velocity_limit * c.dt + 1e-9)
        q = s.q
    assert np.linalg.norm(arm.fk(c.q)[:3, 3] - p0) < 1e-3
    assert arm.within_limits(c.q, tol=1e-9)
    # turning towards the stretched elbow (a singularity) stops there instead of oscillating
    c = JogController(arm, START, frame="tool", angular_speed=0.5)
    steps = _run(c, "0 k down\n", 100)
    assert not steps[-1].moving and np.linalg.norm(arm.fk(c.q)[:3, 3] - p0) < 1e-3


def test_rotation_keys_are_remappable(tmp_path, arm):
    f = tmp_path / "keys.toml"
    f.write_text('[keys]\nj = "+rz"\n')
    keys = load_keymap(f)
    assert keys["j"] == "+rz" and "u" not in keys and keys["i"] == "+rx"
    c = JogController(arm, START, frame="tool", keymap=keys)
    _run(c, "0 j down\n0.2 j up\n", 12)
    assert c.q[-1] > START[-1] + 0.05


@pytest.mark.firmware
def test_rotation_keys_against_the_emulated_board(bridge, arm):
    servo = ServoMap(bridge.params)
    q0 = start_pose(bridge, START)
    c = JogController(arm, q0, frame="tool", angular_speed=0.5)
    rep = JogSession(bridge, c, ScriptedKeys(parse_key_script("0.1 i down\n0.5 i up\n")), tail=0.5).run()
    assert rep.setpoints >= 3 and rep.stops == 1
    q_board = servo.angle(np.array(bridge.status().pulse_us))
    # the board's pose: the tool pitched about tool0 x, its point where it was (within the
    # 0.5 us pulse resolution)
    r = _turned(arm, START, q_board)
    assert r[0] > 0.5 * 0.5 * 0.02 * rep.setpoints and abs(r[1]) < 0.01 and abs(r[2]) < 0.01
    assert np.linalg.norm(arm.fk(q_board)[:3, 3] - arm.fk(START)[:3, 3]) < 2e-3


@pytest.mark.firmware
def test_cli_jog_rotation_keys_and_turn_speed(tmp_path, capsys):
    keys = tmp_path / "keys.txt"
    keys.write_text("0 u down\n0.3 u up\n")  # roll about the approach axis, tool frame
    argv = ["jog", "--port", "sim", "--keys", str(keys), "--start", "90", "60", "-30", "45", "90"]
    assert main([*argv, "--frame", "tool", "--tool-turn-speed", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    q = np.array(out["q_deg"])
    # only the wrist roll turned, at 20 deg/s for the periods the keys were down
    assert np.allclose(q[:-1], [90, 60, -30, 45], atol=1e-4)
    assert q[-1] - 90.0 == pytest.approx(20.0 * 0.02 * out["setpoints"], rel=0.05)
    assert 0.5 * 20.0 * 0.3 < q[-1] - 90.0 <= 20.0 * 0.3 + 0.5


@pytest.mark.firmware
def test_cli_teach_shows_the_status_and_each_recorded_waypoint(tmp_path, capsys):
    keys = tmp_path / "keys.txt"
    keys.write_text("0 p down\n0 p up\n0.05 r down\n0.4 r up\n0.5 p down\n0.5 p up\n0.6 m down\n0.6 m up\n")
    out = tmp_path / "p.toml"
    argv = ["teach", "--port", "sim", "--keys", str(keys), "--start", "90", "60", "-30", "45", "90", "-o", str(out)]
    assert main([*argv, "--names", "home,above"]) == 0
    err = capsys.readouterr().err
    lines = err.splitlines()
    # not a terminal: plain lines, one per change (and every 0.5 s while moving), no redraws
    assert "\r" not in err and "\x1b" not in err
    first = next(ln for ln in lines if ln.startswith("cartesian mode"))
    assert first.startswith("cartesian mode, base frame, tool 30 mm/s, turn 30 deg/s | stopped | q 90.0 60.0 -30.0")
    assert "waypoint recorded: home (joint move)" in lines and "waypoint recorded: above (joint move)" in lines
    moving = [ln for ln in lines if "| moving |" in ln]
    assert 1 <= len(moving) <= 3
    stopped = lines[lines.index("waypoint recorded: above (joint move)") - 1]
    assert "| stopped |" in stopped and "tool" in stopped  # the pose where it was recorded
    assert any(ln.startswith("joint mode, base frame, 30 deg/s, joint1 selected | stopped") for ln in lines)


@pytest.mark.firmware
def test_jog_status_is_one_line_redrawn_in_place_on_a_terminal(tmp_path, monkeypatch):
    import io
    import os
    import pty
    import threading

    keys = tmp_path / "keys.txt"
    keys.write_text("0 w down\n0.3 w up\n0.4 t down\n0.4 t up\n0.5 p down\n0.5 p up\n")
    master, slave = pty.openpty()
    got = bytearray()

    def read() -> None:
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:
                return
            if not chunk:
                return
            got.extend(chunk)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    tty = io.TextIOWrapper(os.fdopen(slave, "wb", buffering=0), encoding="utf-8", write_through=True)
    monkeypatch.setattr("sys.stderr", tty)
    try:
        code = main(["jog", "--port", "sim", "--keys", str(keys), "--start", "90", "60", "-30", "45", "90"])
    finally:
        monkeypatch.undo()
        tty.close()
        reader.join(timeout=5)
        os.close(master)
    assert code == 0
    text = got.decode("utf-8", errors="replace")
    redraws = text.count("\r\x1b[2K")
    assert redraws >= 20  # one per 20 ms period: the line lives
    # the status line changed in place: the frame key turned it to the tool frame
    assert "cartesian mode, base frame" in text and "cartesian mode, tool frame" in text
    assert "\r\x1b[2Kwaypoint recorded: wp1 (joint move)\r\n" in text or "waypoint recorded: wp1 (joint move)\n" in text
    # few whole lines for many redraws: the banner, the event, the end
    assert text.count("\n") <= 6 < redraws
