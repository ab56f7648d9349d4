"""Jogging from a gamepad: real pygame joystick events posted into pygame's real event queue
(no device here: the dummy video driver), through the mapping, the controller and a jog session
against the firmware on the emulated board."""

from __future__ import annotations

import json
import sys
import threading
import time

import numpy as np
import pygame  # in the dev extra
import pytest

from arm5_pin.cli import main
from arm5_pin.hands_on import JogSession, start_pose
from arm5_pin.hands_on.gamepad import (
    DEFAULT_BUTTONS,
    GamepadError,
    GamepadInput,
    GamepadMap,
    init_pygame,
    load_gamepad_map,
)
from arm5_pin.hardware.ports import open_bridge
from arm5_pin.hardware.servo import ServoMap
from arm5_pin.motion.jog import JogController

START = np.radians([90.0, 60.0, -30.0, 45.0, 90.0])


@pytest.fixture(autouse=True)
def _dummy_video(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    init_pygame()
    pygame.event.clear()
    yield
    pygame.event.clear()


def axis(n: int, value: float) -> None:
    pygame.event.post(pygame.event.Event(pygame.JOYAXISMOTION, joy=0, instance_id=0, axis=n, value=value))


def button(n: int, down: bool = True) -> None:
    kind = pygame.JOYBUTTONDOWN if down else pygame.JOYBUTTONUP
    pygame.event.post(pygame.event.Event(kind, joy=0, instance_id=0, button=n))


def press(n: int) -> None:
    button(n, True)
    button(n, False)


def test_mapping_dead_zone_and_buttons(arm):
    c = JogController(arm, START)
    pad = GamepadInput(c)
    axis(1, -0.1)  # inside the dead zone: nothing
    axis(0, 0.05)
    assert pad.poll(0.0) == []
    axis(1, -0.575)  # left stick half up: +x at half the speed
    ev = pad.poll(0.1)
    assert [(e.action, e.down, round(e.value, 3)) for e in ev] == [("+x", True, 0.5)]
    axis(0, -1.0)  # and full left: +y
    axis(4, 1.0)  # right stick down: -z
    ev = pad.poll(0.2)
    assert {(e.action, e.down, e.value) for e in ev} == {("+y", True, 1.0), ("-z", True, 1.0)}
    for e in ev:
        c.handle(e)
    axis(4, 0.1)  # right stick back into the dead zone: released
    ev = pad.poll(0.3)
    assert [(e.action, e.down) for e in ev] == [("-z", False)]
    press(1)  # B: ESTOP
    press(0)  # A: record
    acts = [e.action for e in pad.poll(0.4) if e.down]
    assert acts == ["estop", "record"]
    # unplugged: every stick action released
    pygame.event.post(pygame.event.Event(pygame.JOYDEVICEREMOVED, instance_id=0))
    assert {(e.action, e.down) for e in pad.poll(0.5)} == {("+x", False), ("+y", False)}


def test_stick_speed_joint_mode_and_joint_selection(arm):
    c = JogController(arm, START, linear_speed=0.02)
    pad = GamepadInput(c)
    x0 = arm.fk(START)[:3, 3]
    axis(1, -0.575)  # half speed forward
    for _ in range(25):
        for e in pad.poll(0.0):
            c.handle(e)
        c.step()
    d = arm.fk(c.q)[:3, 3] - x0
    assert d[0] == pytest.approx(0.5 * 0.02 * 25 * c.dt, rel=0.1) and abs(d[1]) < 1e-3 and abs(d[2]) < 1e-3
    # Y: joint mode (the held +x is released), RB twice: joint 3; stick up turns it the + way
    press(3)
    press(5)
    press(5)
    for e in pad.poll(0.5):
        c.handle(e)
    assert c.mode == "joint" and c.selected == 2 and not c.held
    q = c.q.copy()
    for e in pad.poll(0.52):  # the stick still up: joint+ at half speed
        c.handle(e)
    assert c.held == {"joint+"} and c.gain["joint+"] == pytest.approx(0.5)
    for _ in range(10):
        c.step()
    assert c.q[2] - q[2] == pytest.approx(10 * 0.5 * c.joint_speed * c.dt)
    assert np.allclose(np.delete(c.q, 2), np.delete(q, 2))
    press(4)  # LB: back to joint 2
    for e in pad.poll(0.7):
        c.handle(e)
    assert c.selected == 1
    axis(1, 0.0)  # let go: the deadman
    for e in pad.poll(0.8):
        c.handle(e)
    assert not c.step().moving


def test_gamepad_map_file(tmp_path):
    f = tmp_path / "pad.toml"
    f.write_text('dead_zone = 0.3\njoint_axis = 3\n[axes]\n3 = ["-y", "+y"]\n[buttons]\n9 = "estop"\n2 = ""\n')
    m = load_gamepad_map(f)
    assert m.dead_zone == 0.3 and m.joint_axis == 3 and m.axes[3] == ("-y", "+y") and m.axes[1] == ("+x", "-x")
    assert m.buttons[9] == "estop" and 1 not in m.buttons and m.buttons[2] == ""
    assert load_gamepad_map().buttons == DEFAULT_BUTTONS
    for text, field in [
        ('[axes]\n1 = ["fly", "-x"]\n', "axes.1"),
        ('[axes]\n1 = "+x"\n', "axes.1"),
        ('[buttons]\nA = "estop"\n', "buttons.A"),
        ("dead_zone = 1.5\n", "dead_zone"),
        ("sticks = 2\n", "sticks"),
    ]:
        f.write_text(text)
        with pytest.raises(GamepadError) as info:
            load_gamepad_map(f)
        assert info.value.field == field
    with pytest.raises(GamepadError, match="unknown action 'jump'"):
        GamepadMap(buttons={0: "jump"})


@pytest.fixture(scope="module")
def bridge():
    br = open_bridge("sim")
    yield br
    br.close()


def _post_later(script: list[tuple[float, object]]) -> threading.Thread:
    """Post events at their times (s from now) from another thread, as a pad's driver would."""

    def run():
        t0 = time.monotonic()
        for t, post in script:
            time.sleep(max(0.0, t0 + t - time.monotonic()))
            post()

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


@pytest.mark.firmware
def test_gamepad_jog_session_against_the_emulated_board(bridge, arm):
    servo = ServoMap(bridge.params)
    q0 = start_pose(bridge, START)
    c = JogController(arm, q0, linear_speed=0.03)
    pad = GamepadInput(c)
    th = _post_later(
        [
            (0.1, lambda: axis(4, -1.0)),  # right stick fully up: +z
            (0.7, lambda: axis(4, -0.05)),  # back to the middle (dead zone): the deadman
            (1.2, lambda: press(7)),  # start: quit, the arm holds
        ]
    )
    rep = JogSession(bridge, c, pad).run(max_seconds=20.0)
    th.join()
    assert 3 <= rep.setpoints <= 31 and rep.stops == 1 and not rep.estopped
    # the periods after the release sent nothing: the stop came within one period of it
    t_release = next(t for t, key, down in rep.key_times if key == "stick" and not down)
    assert all(t <= t_release + 1e-9 for t in rep.send_times)
    assert not any(m for t, m, _ in rep.timeline if t >= t_release)
    st = bridge.status()
    assert st.state.name != "ESTOP" and st.outputs_on and st.watchdog_trips == 0
    q_board = servo.angle(np.array(st.pulse_us))
    d = arm.fk(q_board)[:3, 3] - arm.fk(START)[:3, 3]
    commanded = 0.03 * 0.02 * rep.setpoints
    assert 0.5 * commanded < d[2] <= commanded + 0.0005
    assert abs(d[0]) < 0.001 and abs(d[1]) < 0.001
    assert np.all(st.pulse_us >= servo.min_us - 0.5) and np.all(st.pulse_us <= servo.max_us + 0.5)


@pytest.mark.firmware
def test_gamepad_estop_button_cuts_the_pulses(bridge, arm):
    bridge.enable()
    q0 = start_pose(bridge, START)
    c = JogController(arm, q0)
    pad = GamepadInput(c)
    th = _post_later([(0.05, lambda: axis(1, -1.0)), (0.3, lambda: press(1))])
    rep = JogSession(bridge, c, pad).run(max_seconds=20.0)
    th.join()
    assert rep.estopped and rep.setpoints >= 1
    st = bridge.status()
    assert st.state.name == "ESTOP" and not st.outputs_on
    bridge.enable()


def test_cli_gamepad_without_a_pad_or_without_pygame(capsys, monkeypatch):
    args = ["jog", "--port", "sim", "--gamepad", "--start", "90", "60", "-30", "45", "90"]
    assert main(args) == 2
    assert "no gamepad 0 found (0 plugged in)" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "pygame", None)  # as if pygame were not installed
    assert main([*args[:-6], "--json"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'arm5-pin[gamepad]'" in err and "extra 'gamepad'" in err
    with pytest.raises(ValueError):
        json.loads(capsys.readouterr().out or "x")  # nothing was printed as a report


def test_the_guides_mapping_file_loads(tmp_path):
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs/hardware.md").read_text()
    block = re.search(r"--gamepad-map pad.toml.*?```toml\n(.*?)```", doc, flags=re.S).group(1)
    f = tmp_path / "pad.toml"
    f.write_text(block)
    m = load_gamepad_map(f)
    assert m.dead_zone == 0.2 and m.buttons[1] == "estop" and m.buttons[9] == "quit" and 7 not in m.buttons
    # the table of the guide is the default mapping
    for row, action in [("button 1 (B)", "estop"), ("button 7 (start)", "quit"), ("button 3 (Y)", "mode")]:
        assert f"| {row} |" in doc and DEFAULT_BUTTONS[int(row.split()[1])] == action
