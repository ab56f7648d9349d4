"""The panel's controller and server against the real firmware on the emulated board, without
a browser: the server's checks (token, Host, Origin, websocket), the controller's checks (joint
ranges, the collision callable, refused programs), the IK move, the command line."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from arm5_pin.hardware.bridge import ServoBridge
from arm5_pin.hardware.jog import Waypoint
from arm5_pin.hardware.program import Program
from arm5_pin.hardware.protocol import State
from arm5_pin.hardware.servo import ServoRangeError
from arm5_pin.kinematics.model import Arm
from arm5_pin.panel import PanelController, PanelError, PanelInputError, PanelServer

pytestmark = [pytest.mark.firmware]

LIMIT = math.radians(150.0)  # the collision callable below: joint1 beyond 150 deg "collides"


def is_free(q: np.ndarray) -> bool:
    return bool(q[0] <= LIMIT)


@pytest.fixture(scope="module")
def bridge():
    b = ServoBridge("sim", timeout=1.0)
    yield b
    b.close()


@pytest.fixture
def controller(bridge):
    c = PanelController(bridge, is_free=is_free, heartbeat_timeout=5.0)
    try:
        c.start()
        c.estop()
        c.enable()
        yield c
    finally:
        c.close()  # also when the set-up failed: no control thread may outlive its test


def settle(c: PanelController, timeout: float = 20.0) -> None:
    end = time.monotonic() + timeout
    while c._motion is not None and time.monotonic() < end:
        c.heartbeat()
        time.sleep(0.05)
    assert c._motion is None, "the motion did not end"
    time.sleep(0.3)
    c._poll_status()


def test_values_are_checked_as_the_library_checks_them(controller) -> None:
    c = controller
    with pytest.raises(ServoRangeError, match="joint2"):
        c.set_joint(1, math.radians(190.0))
    with pytest.raises(ValueError, match="finite"):
        c.set_joint(0, float("nan"))
    with pytest.raises(PanelInputError, match="index"):
        c.set_joint(7, 0.0)
    with pytest.raises(PanelInputError, match="direction"):
        c.jog([0, 0, 0])
    with pytest.raises(PanelInputError, match="axes"):
        c.jog([1, 2, 0])  # the keys of a jog: an axis or a sum of axes
    with pytest.raises(PanelInputError, match="frame"):
        c.jog([1, 0, 0], frame="world")
    with pytest.raises(PanelInputError, match="step"):
        c.jog([1, 0, 0], mode="step", step=1.0)
    with pytest.raises(PanelInputError, match="speed"):
        c.set_speed(3.0)
    with pytest.raises(PanelError, match="collision"):
        c.set_joint(0, math.radians(160.0))
    assert c._motion is None


def test_motion_stops_before_a_configuration_in_collision(controller) -> None:
    c = controller
    c.move_joints(np.radians([140, 90, 0, 0, 90]))
    settle(c)
    # a jog along +y turns joint1 further; it must stop at the collision limit
    c.jog([0, 1, 0], mode="step", step=0.05, speed=0.1)
    settle(c)
    assert c.q_cmd[0] <= LIMIT + 1e-9
    assert c.board_q()[0] <= LIMIT + 1e-3
    # a program through a colliding waypoint is refused before anything moves
    c.programs.clear()
    c.add_program("ok", [np.radians([120, 90, 0, 0, 90])])
    with pytest.raises(PanelError, match="collision"):
        c.add_program("bad", [np.radians([170, 90, 0, 0, 90])])  # its waypoint is refused at once
    arm = Arm(c.params)
    c.programs["bad"] = Program.from_waypoints(arm, [Waypoint("w", np.radians([170, 90, 0, 0, 90]))], name="bad")
    q = c.q_cmd.copy()
    with pytest.raises(PanelError, match="program bad: .*collision"):
        c.run_program("bad")
    assert c._motion is None and np.array_equal(c.q_cmd, q)


def test_ik_target_previewed_then_run(controller) -> None:
    c = controller
    arm = Arm(c.params)
    c.move_joints(np.radians([90, 90, 0, 0, 90]))
    settle(c)
    target = arm.fk(np.radians([70, 70, -20, -30, 90]))[:3, 3]
    prev = c.preview_target(target)
    assert prev["duration"] > 0 and len(prev["path"]) >= 2
    assert c._motion is None, "a preview moves nothing"
    c.run_preview()
    settle(c)
    np.testing.assert_allclose(arm.fk(c.board_q())[:3, 3], target, atol=1e-3)
    with pytest.raises(PanelError, match="preview"):
        c.run_preview()  # a preview runs once
    with pytest.raises(PanelError, match="IK"):
        c.preview_target([2.0, 0.0, 0.0])  # out of reach


def test_program_pause_resume_and_loop(controller) -> None:
    c = controller
    c.move_joints(np.radians([90, 90, 0, 0, 90]))
    settle(c)
    c.add_program("p", [np.radians([60, 90, 0, 0, 90]), np.radians([120, 90, 0, 0, 90])])
    c.run_program("p", loop=True)
    time.sleep(0.5)
    c.pause()
    time.sleep(0.3)
    c._poll_status()
    q1 = c.board_q()
    time.sleep(0.4)
    c._poll_status()
    np.testing.assert_allclose(c.board_q(), q1, atol=1e-9)  # paused: holds
    c.resume()
    end = time.monotonic() + 30
    while time.monotonic() < end and (c.snapshot()["motion"] or {}).get("loops", 0) < 1:
        c.heartbeat()
        time.sleep(0.05)
    assert c.snapshot()["motion"]["loops"] >= 1, "the program did not loop"
    c.halt("test")
    settle(c)


def test_estop_needs_an_explicit_enable(controller) -> None:
    c = controller
    c.move_joints(np.radians([100, 90, 0, 0, 90]))
    time.sleep(0.2)
    c.estop()  # written while the control thread streams: the frame takes the bridge's next seq
    st = c._poll_status()
    assert st.state == State.ESTOP and not st.outputs_on and c._motion is None
    with pytest.raises(PanelError, match="enable"):
        c.set_joint(0, 1.0)
    c.enable()  # protocol 2 refuses a frame behind the newest: nothing here may be stale
    assert c.status.state == State.ARMED


def test_estop_during_a_stream_leaves_nothing_stale(controller) -> None:
    c = controller
    for k in range(5):
        c.move_joints(np.radians([60 + 20 * (k % 2), 90, 0, 0, 90]))
        time.sleep(0.05 + 0.03 * k)  # E-STOP at varying points of the stream
        c.estop()
        c.enable()
    st = c._poll_status()
    assert st.state == State.ARMED
    assert not [e for _, e in c.events if "refused ENABLE" in e or "refused STATUS" in e]


@pytest.fixture
def server(bridge):
    c = PanelController(bridge)
    s = PanelServer(c)
    s.start()
    yield s
    s.stop()


def _code(url: str, headers: dict | None = None) -> int:
    req = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status
    except urllib.error.HTTPError as e:
        return e.code


def test_server_refuses_without_token_and_from_other_sites(server) -> None:
    base = f"http://127.0.0.1:{server.port}"
    assert server.url.startswith("http://127.0.0.1:")
    assert _code(server.url) == 200
    for path in ("/", "/static/panel.js", "/static/meshcat.js", "/ws"):
        assert _code(base + path) == 403
    assert _code(f"{base}/static/meshcat.js?token={server.token}") == 200
    assert _code(server.url, {"Host": "attacker.example"}) == 403  # DNS rebinding
    assert _code(server.url, {"Origin": "http://attacker.example"}) == 403
    ws = f"ws://127.0.0.1:{server.port}/ws"
    for url, origin in (
        (ws, None),
        (ws + "?token=x", None),
        (ws + f"?token={server.token}", "http://attacker.example"),
        (ws + f"?token={server.token}", "null"),
    ):
        with pytest.raises(InvalidStatus) as info:
            connect(url, origin=origin, open_timeout=5).close()
        assert info.value.response.status_code == 403
    with connect(ws + f"?token={server.token}", origin=f"http://127.0.0.1:{server.port}", open_timeout=5) as c:
        hello = json.loads(c.recv(timeout=5))
        assert hello["type"] == "hello" and len(hello["joints"]) == 5
    # two tokens are never the same
    assert PanelServer(server.controller).token != server.token


def test_second_client_is_view_only(server) -> None:
    url = server.url.replace("http://", "ws://").replace("/?", "/ws?")
    origin = f"http://127.0.0.1:{server.port}"
    with connect(url, origin=origin) as a, connect(url, origin=origin) as b:
        a.recv(timeout=5)
        b.recv(timeout=5)
        server.controller.enable()
        b.send(json.dumps({"type": "joint", "index": 0, "value": 1.0}))
        end = time.monotonic() + 5
        msg = {}
        while time.monotonic() < end and msg.get("type") != "error":
            m = b.recv(timeout=5)
            msg = json.loads(m) if isinstance(m, str) else {}
        assert "view-only" in msg["message"]
        assert server.controller._motion is None


def test_cli_prints_the_url_and_stops_by_itself() -> None:
    env = dict(os.environ)
    proc = subprocess.Popen(
        [sys.executable, "-m", "arm5_pin", "panel", "--port", "sim", "--timeout", "6"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and "?token=" in url
        assert _code(url) == 200
        assert _code(url.split("?")[0]) == 403
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()


def test_jog_in_the_tool_frame_moves_along_the_tool_axis(controller) -> None:
    c = controller
    arm = Arm(c.params)
    c.move_joints(np.radians([90, 60, -30, -30, 90]))
    settle(c)
    T0 = arm.fk(c.board_q())
    c.jog([0, 0, 1], frame="tool", mode="step", step=0.01)
    settle(c)
    d = arm.fk(c.board_q())[:3, 3] - T0[:3, 3]
    np.testing.assert_allclose(d, 0.01 * T0[:3, 2], atol=1.5e-3)


def test_programs_are_hardware_program_files_with_line_moves(controller, tmp_path) -> None:
    c = controller
    arm = Arm(c.params)
    c.move_joints(np.radians([90, 60, -30, -30, 90]))
    settle(c)
    c.programs.clear()
    assert c.teach("pp") == 1
    c.move_joints(np.radians([60, 70, -20, -40, 90]))
    settle(c)
    assert c.teach("pp", move="line") == 2
    with pytest.raises(PanelInputError, match="move"):
        c.teach("pp", move="circle")
    path = c.save_program("pp", tmp_path / "pp.toml")
    c.programs.clear()
    prog = c.load_program(path)
    assert [s.move for s in prog.steps] == ["joint", "line"]
    # run from the first waypoint: the line move keeps the tool on the straight line
    c.move_joints(np.radians([90, 60, -30, -30, 90]))
    settle(c)
    p0 = arm.fk(c.q_cmd)[:3, 3]
    p1 = arm.fk(np.radians([60, 70, -20, -40, 90]))[:3, 3]
    c.run_program("pp")
    off = 0.0
    end = time.monotonic() + 30
    while c._motion is not None and time.monotonic() < end:
        c.heartbeat()
        p = arm.fk(c.q_cmd)[:3, 3]
        t = np.clip(np.dot(p - p0, p1 - p0) / np.dot(p1 - p0, p1 - p0), 0, 1)
        off = max(off, float(np.linalg.norm(p - (p0 + t * (p1 - p0)))))
        time.sleep(0.02)
    settle(c)
    assert off < 1e-3, f"the tool left the line by {off * 1e3:.2f} mm"
    np.testing.assert_allclose(arm.fk(c.board_q())[:3, 3], p1, atol=1e-3)
    tw = c.snapshot()["twin"]
    # the emulated board models its servos: the twin compares the command with the servo model
    assert tw is not None and tw["source"] == "servo model" and tw["max_error"] < np.radians(0.5)


def test_program_folder_is_loaded_and_the_page_saves_into_it(bridge, tmp_path) -> None:
    arm = Arm(bridge.params)
    Program.from_waypoints(arm, [Waypoint("a", np.radians([90, 60, -30, -30, 90]))], name="home").save(
        tmp_path / "home.toml"
    )
    c = PanelController(bridge)
    s = PanelServer(c, programs_dir=tmp_path)
    assert list(c.programs) == ["home"]
    with pytest.raises(PanelInputError, match="programs_dir"):
        PanelServer(c, programs_dir=tmp_path / "missing")
    s.start()
    try:
        url = s.url.replace("http://", "ws://").replace("/?", "/ws?")
        with connect(url, origin=f"http://127.0.0.1:{s.port}", open_timeout=5) as ws:

            def reply(msg: dict) -> dict:
                ws.send(json.dumps(msg))
                while True:
                    m = ws.recv(timeout=5)
                    if isinstance(m, str) and json.loads(m)["type"] in ("saved", "error", "taught"):
                        return json.loads(m)

            assert reply({"type": "teach", "program": "new", "move": "joint"})["steps"] == 1
            assert reply({"type": "save_program", "name": "new"})["file"] == "new.toml"
            assert [st.move for st in Program.load(tmp_path / "new.toml").steps] == ["joint"]
            assert "file name" in reply({"type": "save_program", "name": "../x"})["message"]
            assert "no program" in reply({"type": "save_program", "name": "nothing"})["message"]
        assert sorted(p.name for p in tmp_path.iterdir()) == ["home.toml", "new.toml"]
    finally:
        s.stop()


def test_cli_with_a_scene_and_a_program_folder(tmp_path) -> None:
    scene = tmp_path / "scene.toml"
    programs = tmp_path / "programs"
    programs.mkdir()
    scene.write_text('[[object]]\nname = "box"\ntype = "box"\nsize_m = [0.05, 0.05, 0.05]\nxyz_m = [0.2, 0.0, 0.05]\n')
    proc = subprocess.Popen(
        [sys.executable, "-m", "arm5_pin", "panel", "--port", "sim", "--timeout", "6"]
        + ["--scene", str(scene), "--programs", str(programs)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and "?token=" in url, proc.stderr.read()
        ws = url.replace("http://", "ws://").replace("/?", "/ws?")
        with connect(ws, origin=url.split("/?")[0], open_timeout=5) as c:
            c.recv(timeout=5)  # hello
            drawn = b""
            end = time.monotonic() + 5
            while time.monotonic() < end and b"/meshcat/scene/box" not in drawn:
                m = c.recv(timeout=5)
                drawn += m if isinstance(m, bytes) else b""
            assert b"/meshcat/scene/box" in drawn, "the scene's box is not drawn"
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()


def test_jog_towards_a_box_slows_and_stops_before_contact(bridge) -> None:
    from arm5_pin.collision import CollisionChecker, Scene

    arm = Arm(bridge.params)
    q0 = np.radians([90, 60, -30, -30, 90])
    tool = arm.fk(q0)[:3, 3]
    scene = Scene()
    scene.add_box("wall", (0.06, 0.01, 0.04), tool + [0.0, 0.05, -0.01])  # 2.5 cm beyond link5 along +y
    checker = CollisionChecker(arm, scene)
    assert checker.clearance(q0) > 0.02
    c = PanelController(bridge, checker=checker, heartbeat_timeout=5.0)
    try:
        c.start()
        c.estop()
        c.enable()
        c.move_joints(q0)
        settle(c)
        c.jog([0, 1, 0], mode="step", step=0.05)  # 5 cm along +y: into the wall
        settle(c)
        assert not checker.in_collision(c.q_cmd)
        assert checker.clearance(c.q_cmd) < 0.01, "the jog stopped far from the wall"
        assert any("obstacle" in e or "collision" in e for _, e in c.events[-5:]), c.events[-5:]
    finally:
        c.close()
