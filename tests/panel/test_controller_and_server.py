"""The panel's controller and server against the real firmware on the emulated board, without
a browser: the server's checks (token, Host, Origin, websocket), the controller's checks (joint
ranges, the collision callable, refused programs), the IK move, the command line.

Waits are on states (the controller's motion, its control periods, the board's STATUS and its
own clock), never wall-clock sleeps, so that the tests hold on a busy machine; wall-clock
timeouts are only a safety net against a hang."""

from __future__ import annotations

import json
import logging
import math
import os
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from arm5_pin.hardware.bridge import ServoBridge, board_status
from arm5_pin.hardware.protocol import State
from arm5_pin.hardware.servo import ServoRangeError
from arm5_pin.kinematics.model import Arm
from arm5_pin.panel import PanelController, PanelError, PanelInputError, PanelServer
from arm5_pin.panel.server import EStopListener
from arm5_pin.planning.program import Program, Waypoint

pytestmark = [pytest.mark.firmware]

LIMIT = math.radians(150.0)  # the collision callable below: joint1 beyond 150 deg "collides"


def is_free(q: np.ndarray) -> bool:
    return bool(q[0] <= LIMIT)


@pytest.fixture(scope="module")
def bridge():
    b = ServoBridge("sim", timeout=5.0)  # a reply from a board slowed by a busy machine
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


#: Safety net of every wait (s of wall clock): far beyond what a loaded machine needs.
PATIENCE = 180.0


def wait_for(cond, what: str, c: PanelController | None = None):
    """Poll ``cond`` (a state) until it is true, beating ``c``'s heartbeat meanwhile."""
    end = time.monotonic() + PATIENCE
    while time.monotonic() < end:
        if c is not None:
            c.heartbeat()
        value = cond()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def board(c: PanelController):
    """The board's raw STATUS, read through the controller (which updates its state and twin)."""
    return board_status(c._poll_status())


def board_wait(c: PanelController, seconds: float):
    """Wait until the board's own clock has run ``seconds``; returns its last STATUS."""
    t0 = board(c).uptime
    return wait_for(lambda: (st := board(c)).uptime >= t0 + seconds and st, f"{seconds} s of board time", c)


def settle(c: PanelController):
    """Wait for the motion to end and the board's pulses to hold for 0.1 s of its clock."""
    wait_for(lambda: c._motion is None, "the motion to end", c)
    prev = board(c)
    while True:
        st = board_wait(c, 0.1)
        if st.pulse_us == prev.pulse_us:
            return st
        prev = st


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
    wait_for(lambda: (c.snapshot()["motion"] or {}).get("progress", 0) > 0.2, "a fifth of the program", c)
    c.pause()
    q1 = c.bridge.servo.angle(board_wait(c, 0.1).pulse_us)
    np.testing.assert_allclose(c.bridge.servo.angle(board_wait(c, 0.2).pulse_us), q1, atol=1e-9)  # paused: holds
    c.resume()
    wait_for(lambda: (c.snapshot()["motion"] or {}).get("loops", 0) >= 1, "the second pass", c)
    c.halt("test")
    settle(c)


def test_estop_needs_an_explicit_enable(controller) -> None:
    c = controller
    c.move_joints(np.radians([100, 90, 0, 0, 90]))
    wait_for(lambda: c._streaming, "the stream to start", c)
    c.estop()  # written while the control thread streams: the frame takes the bridge's next seq
    st = board(c)
    assert st.state == State.ESTOP and not st.outputs_on and c._motion is None
    with pytest.raises(PanelError, match="enable"):
        c.set_joint(0, 1.0)
    c.enable()  # protocol 2 refuses a frame behind the newest: nothing here may be stale
    assert board_status(c.status).state == State.ARMED


def test_estop_during_a_stream_leaves_nothing_stale(controller) -> None:
    c = controller
    for k in range(5):
        c.move_joints(np.radians([60 + 20 * (k % 2), 90, 0, 0, 90]))
        ticks = c.ticks
        wait_for(lambda k=k, t=ticks: c.ticks >= t + 1 + 2 * k, "control periods", c)  # at varying points
        c.estop()
        c.enable()
    st = board(c)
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
        msg = {}
        while msg.get("type") != "error":
            m = b.recv(timeout=PATIENCE)
            msg = json.loads(m) if isinstance(m, str) else {}
        assert "view-only" in msg["message"]
        assert server.controller._motion is None


def test_cli_prints_the_url_and_stops_by_itself_and_never_logs_the_token() -> None:
    env = dict(os.environ)
    proc = subprocess.Popen(
        [sys.executable, "-m", "arm5_pin", "-v", "panel", "--port", "sim", "--timeout", "10"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and "?token=" in url
        token = url.split("?token=")[1]
        assert _code(url) == 200
        assert _code(url.split("?")[0]) == 403
        assert _code(url + "x") == 403  # a wrong token is refused, and logged as such
        with connect(url.replace("http://", "ws://").replace("/?", "/ws?"), origin=url.split("/?")[0]) as ws:
            assert json.loads(ws.recv(timeout=PATIENCE))["type"] == "hello"
        assert proc.wait(timeout=PATIENCE) == 0
        err = proc.stderr.read()
        assert "INFO arm5_pin" in err and "refused http" in err, err  # -v logged, the refusal too
        assert token not in err, "the token is in the log"
    finally:
        if proc.poll() is None:
            proc.kill()


def test_the_web_stack_logs_no_token_even_at_debug(server, caplog) -> None:
    """uvicorn logs each websocket's path with its query (the token) at INFO: redacted."""
    web = logging.getLogger("uvicorn.error")
    level = web.level
    web.setLevel(logging.DEBUG)
    try:
        with caplog.at_level(logging.DEBUG):
            with _ws(server) as ws:
                ws.recv(timeout=PATIENCE)
            assert _code(server.url) == 200
            wait_for(lambda: "[accepted]" in caplog.text, "uvicorn's log of the websocket")
    finally:
        web.setLevel(level)
    served = [r.getMessage() for r in caplog.records if not r.name.startswith("websockets.client")]  # not ours
    assert any("[accepted]" in m for m in served)
    assert not [m for m in served if server.token in m], "the token is in the server's log"
    assert any("<token>" in m for m in served)


def _ws(server: PanelServer):
    url = server.url.replace("http://", "ws://").replace("/?", "/ws?")
    return connect(url, origin=f"http://127.0.0.1:{server.port}", open_timeout=PATIENCE, max_queue=None)


def _until(ws, pred) -> dict:
    """The next JSON message from the server for which ``pred`` holds."""
    while True:
        m = ws.recv(timeout=PATIENCE)
        if isinstance(m, str) and pred(msg := json.loads(m)):
            return msg


def _error(ws) -> dict:
    return _until(ws, lambda m: m["type"] == "error")


def test_estop_overtakes_2000_queued_messages(server) -> None:
    """2,000 slider messages sent at once, then an E-STOP: the ESTOP frame is written before
    the queue is worked off, and what was queued before it is dropped, not run afterwards."""
    c = server.controller
    c.estop()
    c.enable()
    c.move_joints(np.radians([90, 90, 0, 0, 90]))
    settle(c)
    n = 2000
    with _ws(server) as ws:
        _until(ws, lambda m: m["type"] == "state")
        base = dict(server.counts)
        for k in range(n):  # two sliders in turn: no message replaces the one before it
            value = math.radians(80 + 20 * ((k // 2) % 2))
            ws.send(json.dumps({"type": "joint", "index": k % 2, "value": value}))
        ws.send(json.dumps({"type": "estop"}))
        ws.send(json.dumps({"type": "speed", "value": 0.5}))  # after the E-STOP: run as usual
        wait_for(lambda: server.last_estop and "answered" in c.last_estop, "the E-STOP", c)
        at = server.last_estop
        done_at_estop = sum(at["counts"][k] - base[k] for k in ("run", "skipped", "refused"))
        assert done_at_estop < n, "the queue was worked off before the E-STOP"
        assert at["queued"] > 0
        assert at["received"] <= at["written"] <= c.last_estop["answered"]
        assert "E-STOP" in _error(ws)["message"]
        wait_for(lambda: c.speed == 0.5, "the message after the E-STOP", c)

        def done() -> dict:
            return {k: server.counts[k] - base[k] for k in server.counts}

        wait_for(lambda: sum(v for k, v in done().items() if k != "received") == n + 1, "every message", c)
        assert done()["dropped"] >= n - done_at_estop - 1  # one may have been running already
        c.enable()
        ws.send('{"type": "\\u0065stop"}')  # JSON spelt unlike the reader's quick look: still an E-STOP
        wait_for(lambda: board(c).state == State.ESTOP, "the escaped E-STOP", c)
    st = board(c)
    assert st.state == State.ESTOP and not st.outputs_on and c._motion is None
    c.set_speed(0.3)


def test_estop_socket_overtakes_the_page_socket(server) -> None:
    """The page's way: the E-STOP on /estop (nothing queued there) and then in order on its own
    socket; meanwhile nothing of the page's queue runs."""
    c = server.controller
    c.estop()
    c.enable()
    n = 2000
    estop_url = server.estop_url
    with _ws(server) as ws, connect(estop_url, origin=f"http://127.0.0.1:{server.port}") as stop:
        hello = _until(ws, lambda m: m["type"] == "hello")
        assert hello["estop_port"] == server.estop_port
        _until(ws, lambda m: m["type"] == "state")
        base = dict(server.counts)
        for k in range(n):
            ws.send(json.dumps({"type": "joint", "index": k % 2, "value": math.radians(80 + 20 * ((k // 2) % 2))}))
        stop.send(json.dumps({"type": "estop", "client": hello["client"]}))
        wait_for(lambda: server.estops and server.estops[-1]["channel"] == "/estop", "the E-STOP on /estop", c)
        first = server.estops[-1]
        assert first["writer"] == "estop process"  # the frame written by the E-STOP process itself
        assert first["thread"] == "arm5-panel-estop-socket"  # and acted on by the thread that hears it
        report = server.estop_socket.reports[-1]  # the process's own account of it
        assert report["received"] == first["received"] <= report["write"] <= report["written"] == first["written"]
        assert report["tries"] >= 1 and report["error"] is None
        ran = sum(first["counts"][k] - base[k] for k in ("run", "skipped", "refused"))
        assert ran < n and first["counts"]["received"] - base["received"] < n + 1, "not ahead of the queue"
        assert board(c).state == State.ESTOP
        held = sum(server.counts[k] for k in ("run", "skipped", "refused"))
        ws.send(json.dumps({"type": "estop"}))  # the same E-STOP, in order: drops what was before it
        ws.send(json.dumps({"type": "speed", "value": 0.45}))
        wait_for(lambda: c.speed == 0.45, "the message after the E-STOP", c)
        assert sum(server.counts[k] for k in ("run", "skipped", "refused")) - held <= 2  # (one was running)
        assert server.counts["dropped"] - base["dropped"] >= n - ran - 1
    assert c._motion is None and board(c).state == State.ESTOP
    c.set_speed(0.3)


def test_estop_socket_is_its_own_server_on_127_0_0_1_with_the_panel_checks(server) -> None:
    """The E-STOP socket: another port, bound to 127.0.0.1 only, the token, Host and Origin
    checked as on the page's socket, the panel's page the one Origin allowed."""
    assert server.estop_port != server.port
    with urllib.request.urlopen(server.url, timeout=PATIENCE) as r:  # the page learns the port here
        assert f'data-estop-port="{server.estop_port}"' in r.read().decode()
    assert server.estop_socket._sock.getsockname() == ("127.0.0.1", server.estop_port)
    with pytest.raises(ConnectionRefusedError):  # another loopback address: not listened on
        socket.create_connection(("127.0.0.2", server.estop_port), timeout=5).close()
    base = f"ws://127.0.0.1:{server.estop_port}"
    page = f"http://127.0.0.1:{server.port}"
    for url, origin, headers in (
        (f"{base}/estop", page, None),
        (f"{base}/estop?token=x", page, None),
        (f"{base}/estop?token={server.token}x", page, None),
        (server.estop_url, "http://attacker.example", None),
        (server.estop_url, "null", None),
        (server.estop_url, f"http://127.0.0.1:{server.estop_port}", None),  # its own port is no page
        (server.estop_url, page, {"Host": "attacker.example"}),  # a second Host
        (server.estop_url, page, {"Origin": "http://attacker.example"}),  # a second Origin
        (f"{base}/ws?token={server.token}", page, None),
    ):
        with pytest.raises(InvalidStatus) as info:
            connect(url, origin=origin, additional_headers=headers, open_timeout=5).close()
        assert info.value.response.status_code == 403, (url, origin, headers)
    rebound = f"ws://attacker.example:{server.estop_port}/estop?token={server.token}"  # DNS rebinding
    with pytest.raises(InvalidStatus) as info:
        connect(rebound, sock=socket.create_connection(("127.0.0.1", server.estop_port)), origin=page).close()
    assert info.value.response.status_code == 403
    wait_for(lambda: server.estop_socket.refused >= 10, "the refusals counted")  # told by the E-STOP process
    assert server.estop_socket.refused == 10
    c = server.controller
    c.estop()
    c.enable()
    assert board(c).state == State.ARMED
    n = len(server.estops)
    for origin in (page, f"http://localhost:{server.port}", None):  # the page, either name; no Origin
        with connect(server.estop_url, origin=origin, open_timeout=PATIENCE) as stop:
            stop.send('{"type": "joint", "index": 0, "value": 1.0}')  # anything else is ignored
            stop.send(json.dumps({"type": "estop"}))
            wait_for(lambda n=n: len(server.estops) > n, "the E-STOP on the E-STOP socket", c)
        assert server.estops[-1]["channel"] == "/estop"
        n = len(server.estops)
    wait_for(lambda: board(c).state == State.ESTOP, "the board in ESTOP", c)
    assert c._motion is None


def test_stopping_the_panel_leaves_no_thread(bridge) -> None:
    """start() then stop() with pages connected to both sockets: every thread the panel started
    has ended, the sockets are closed (the ports refuse), the pages' connections are closed."""
    before = set(threading.enumerate())
    s = PanelServer(PanelController(bridge))
    s.start()
    page = f"http://127.0.0.1:{s.port}"
    ws = connect(s.url.replace("http://", "ws://").replace("/?", "/ws?"), origin=page, open_timeout=PATIENCE)
    stop = connect(s.estop_url, origin=page, open_timeout=PATIENCE)
    ws.recv(timeout=PATIENCE)
    names = {t.name for t in threading.enumerate()}
    assert {"arm5-panel-server", "arm5-panel-estop-socket"} <= names
    pid = s.estop_socket.pid
    assert pid is not None and pid != os.getpid() and s.estop_socket.writes_frame
    assert os.getsid(pid) == pid != os.getsid(0)  # a session of its own (the scheduler's autogroup)
    s.stop()
    with pytest.raises(ChildProcessError):  # the E-STOP process has ended and was reaped
        os.waitpid(pid, os.WNOHANG)
    for conn in (stop, ws):  # the server closed them
        with pytest.raises(ConnectionClosed):
            while True:
                conn.recv(timeout=PATIENCE)
        conn.close()
    for t in set(threading.enumerate()) - before:  # the clients' own threads end with their connections
        if t.name.startswith("arm5"):
            continue
        t.join(timeout=PATIENCE)
    left = [t.name for t in set(threading.enumerate()) - before if t.is_alive()]
    assert left == [], f"threads left running after stop(): {left}"
    for port in (s.port, s.estop_port):
        with pytest.raises(ConnectionRefusedError):
            socket.create_connection(("127.0.0.1", port), timeout=5).close()


BUSY = 3 ** (2 * 10**6)  # squaring it holds this process's interpreter for about a second


def test_estop_process_writes_the_frame_while_the_panel_is_held(server) -> None:
    """The E-STOP process writes the frame by itself: with the panel's interpreter held (long
    big-integer products, which no other thread of the panel interrupts), an E-STOP sent by another
    process is on the port, and the board in ESTOP, while one of the products runs. Its seq moves
    nothing of the board's sequence window: no frame of the bridge is refused as stale afterwards.

    The page's process may send, and the E-STOP process write, before this process has begun its
    first product (both run on the other core): such a trial shows nothing and is repeated, up to
    five times; one trial must see the frame written inside a held span."""
    c = server.controller
    page = f"http://127.0.0.1:{server.port}"
    sender = (  # the page: another process, which sends an E-STOP each time it is told
        "import sys\nfrom websockets.sync.client import connect\n"
        f"ws = connect({server.estop_url!r}, origin={page!r}, open_timeout={PATIENCE})\n"
        "print('ready', flush=True)\n"
        "while sys.stdin.readline().strip() == 'go':\n"
        "    ws.send('{\"type\": \"estop\"}')\n    print('sent', flush=True)\n"
        "ws.close()\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", sender], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    trials = []
    try:
        assert proc.stdout.readline().strip() == "ready"
        for _ in range(5):
            c.estop()
            c.enable()
            q = c.q_cmd.copy()
            q[4] += -0.1 if q[4] > 1.0 else 0.1
            c.move_joints(q)
            wait_for(lambda: board(c).state == State.ACTIVE, "ACTIVE", c)
            stale0 = board(c).stale_frames
            n = len(server.estops)
            t_go = time.perf_counter()
            proc.stdin.write("go\n")
            proc.stdin.flush()
            held = []  # the spans in which this process's interpreter is held (nothing else of it runs)
            for _ in range(30):  # on a busy machine the two other processes may need several spans
                t0 = time.perf_counter()
                _ = BUSY * BUSY
                held.append((t0, time.perf_counter()))
                if len(server.estops) > n:  # the panel's threads ran between two spans and heard of it
                    break
            assert proc.stdout.readline().strip() == "sent"
            wait_for(lambda n=n: len(server.estops) > n, "the panel to hear of the E-STOP", c)
            e = server.estops[-1]
            assert e["channel"] == "/estop" and e["writer"] == "estop process"
            assert t_go < e["received"] <= e["written"], (t_go, e)
            wait_for(lambda: "answered" in c.last_estop, "the E-STOP's confirmation", c)
            st = board(c)
            assert st.state == State.ESTOP and not st.outputs_on and c._motion is None
            inside = any(a < e["written"] < b for a, b in held)
            trials.append((e["written"], held[0][0], inside))
            if inside:  # the frame went out while the panel's interpreter was held
                break
    finally:
        proc.stdin.close()
        proc.wait(timeout=PATIENCE)
    assert trials[-1][2], f"no trial saw the frame written inside a held span: {trials}"
    c.enable()  # a seq-checked frame: refused had the E-STOP moved the sequence window
    assert board(c).state == State.ARMED
    assert board(c).stale_frames == stale0


def test_no_queued_command_runs_before_the_panel_acts_on_the_estop_process(server, monkeypatch) -> None:
    """Between the E-STOP process's frame and the panel acting on it, the page's queue waits:
    a message that arrives meanwhile runs only after the panel's own E-STOP."""
    c = server.controller
    c.estop()
    c.enable()
    listener = server.estop_socket
    heard = threading.Event()
    release = threading.Event()
    act = listener.on_estop

    def slow(*args) -> None:  # the panel's side of the E-STOP held up (as by a busy interpreter)
        heard.set()
        release.wait(PATIENCE)
        act(*args)

    monkeypatch.setattr(listener, "on_estop", slow)
    with _ws(server) as ws, connect(server.estop_url, origin=f"http://127.0.0.1:{server.port}") as stop:
        _until(ws, lambda m: m["type"] == "state")
        try:
            stop.send(json.dumps({"type": "estop"}))
            wait_for(heard.is_set, "the E-STOP process to take the E-STOP", c)
            assert listener.pending()
            wait_for(lambda: board(c).state == State.ESTOP, "the board in ESTOP (the process's frame)", c)
            ws.send(json.dumps({"type": "speed", "value": 0.42}))
            board_wait(c, 0.2)  # ten PWM periods of the board's clock: the worker had time to run it
            assert c.speed != 0.42 and listener.pending()
        finally:
            release.set()
        wait_for(lambda: c.speed == 0.42, "the message after the E-STOP", c)
        assert not listener.pending() and server.estops[-1]["writer"] == "estop process"
        assert "answered" in c.last_estop
    c.set_speed(0.3)


def test_without_the_port_line_the_panel_writes_the_frame(bridge) -> None:
    """A bridge that gives no line to the port (here: closed, so ``estop_line`` raises): the E-STOP
    process still serves the socket, and the panel is told to write the frame itself."""
    closed = ServoBridge("sim", connect=False)
    heard: list[tuple] = []
    listener = EStopListener("t0ken", {"http://127.0.0.1:1"}, lambda *a: heard.append(a), estop_line=closed.estop_line)
    listener.start()
    try:
        assert not listener.writes_frame and listener.pid not in (None, os.getpid())
        url = f"ws://127.0.0.1:{listener.port}/estop?token=t0ken"
        with connect(url, origin="http://127.0.0.1:1", open_timeout=PATIENCE) as stop:
            stop.send(json.dumps({"type": "estop", "client": 7}))
            wait_for(lambda: heard, "the E-STOP to be heard")
        msg, received, written = heard[0]
        assert msg == {"type": "estop", "client": 7} and written is None and received > 0
    finally:
        listener.stop()


def test_the_estop_process_ends_when_the_panel_dies(tmp_path) -> None:
    """The E-STOP process stops by itself: killed, the panel's process leaves nothing listening."""
    script = (
        "import sys, time\n"
        "from arm5_pin.hardware.bridge import ServoBridge\n"
        "from arm5_pin.panel import PanelController, PanelServer\n"
        "s = PanelServer(PanelController(ServoBridge('sim', timeout=5.0)))\n"
        "s.start()\n"
        "print(s.estop_socket.pid, s.estop_port, flush=True)\n"
        "time.sleep(600)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        pid, port = map(int, proc.stdout.readline().split())
        socket.create_connection(("127.0.0.1", port), timeout=PATIENCE).close()  # it listens
    finally:
        proc.kill()
        proc.wait(timeout=PATIENCE)

    def gone() -> bool:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except FileNotFoundError:
            return True
        return stat.rsplit(")", 1)[1].split()[0] == "Z"  # ended, not reaped yet

    wait_for(gone, "the E-STOP process to end")
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=5).close()


def test_without_the_second_estop_the_held_queue_is_dropped(server) -> None:
    c = server.controller
    c.estop()
    c.enable()
    estop_url = server.estop_url
    with _ws(server) as ws, connect(estop_url, origin=f"http://127.0.0.1:{server.port}") as stop:
        hello = _until(ws, lambda m: m["type"] == "hello")
        _until(ws, lambda m: m["type"] == "state")
        stop.send(json.dumps({"type": "estop", "client": hello["client"]}))
        wait_for(lambda: server.estops and server.estops[-1]["channel"] == "/estop", "the E-STOP on /estop", c)
        dropped = server.counts["dropped"]
        for k in range(50):  # queued while the page's queue holds (the second E-STOP never comes)
            ws.send(json.dumps({"type": "joint", "index": k % 2, "value": 1.0}))
        assert "E-STOP" in _error(ws)["message"]  # dropped after ESTOP_HOLD_S, the page told so
        assert server.counts["dropped"] - dropped == 50
        ws.send(json.dumps({"type": "speed", "value": 0.35}))  # then the queue goes on
        wait_for(lambda: c.speed == 0.35, "the message after the hold", c)
    assert c._motion is None
    c.set_speed(0.3)


def test_angles_must_be_numbers_and_a_missing_field_is_named(server) -> None:
    c = server.controller
    c.estop()
    c.enable()
    q0 = c.q_cmd.copy()
    with pytest.raises(PanelInputError, match="^q: .*'0.5'"):
        c.move_joints(["0.5", "1.0", "0", "0", "1.0"])
    with pytest.raises(PanelInputError, match="^q: .*True"):
        c.move_joints([True, 1.0, 0.0, 0.0, 1.0])
    with _ws(server) as ws:
        for q in (["0.5", "1.0", "0", "0", "1.0"], [True, 1.0, 0.0, 0.0, 1.0], [1, 1, 1, 1, "x"]):
            ws.send(json.dumps({"type": "joints", "q": q}))
            err = _error(ws)
            assert err["field"] == "q" and err["message"].startswith("q: "), err
        ws.send(json.dumps({"type": "joint", "index": True, "value": 0.5}))
        assert _error(ws)["field"] == "index"
        ws.send(json.dumps({"type": "joint", "index": 0, "value": "0.5"}))
        assert _error(ws)["field"] == "value"
        ws.send(json.dumps({"type": "joint", "index": 0}))
        err = _error(ws)
        assert err["field"] == "value" and err["message"] == "value: missing from the 'joint' message", err
        ws.send(json.dumps({"type": "speed", "value": True}))
        assert _error(ws)["field"] == "speed"
        ws.send(json.dumps({"type": "run_program", "name": "none", "loop": "false"}))
        assert _error(ws)["field"] == "loop"
    assert c._motion is None and np.array_equal(c.q_cmd, q0), "a refused message moved the arm"


def test_bad_messages_get_an_error_and_the_socket_stays(server) -> None:
    c = server.controller
    with _ws(server) as ws:

        def deep(n: int) -> str:
            return '{"type": "joints", "q": ' + "[" * n + "]" * n + "}"

        for text, what in (
            (deep(20_000), "nested deeper"),  # beyond Python's recursion limit, within the size
            (deep(100_000), "longer than"),
            ('{"type": "joints", "q": [[[[[[[[[[0]]]]]]]]]]}', "nested deeper"),
            ('{"type": "speed", "value": 0.2, "pad": "' + "x" * 70_000 + '"}', "longer than"),
            ("[1, 2", "not JSON"),
            ("[1, 2]", "'type'"),
        ):
            ws.send(text)
            err = _error(ws)
            assert err["field"] == "message" and what in err["message"], err
        ws.send(b"\x00\x01")
        assert "binary" in _error(ws)["message"]
        ws.send(json.dumps({"type": "speed", "value": 0.4}))  # the same socket still works
        wait_for(lambda: c.speed == 0.4, "the speed message")
        ws.send("x" * (1 << 20) + "x")  # beyond what the websocket protocol takes at all: closed
        with pytest.raises(ConnectionClosed) as info:
            while True:
                ws.recv(timeout=PATIENCE)
        assert info.value.rcvd is not None and info.value.rcvd.code == 1009
    c.set_speed(0.3)


def test_a_slider_message_replaced_in_the_queue_is_skipped(server) -> None:
    c = server.controller
    c.estop()
    c.enable()
    c.move_joints(np.radians([90, 90, 0, 0, 90]))
    settle(c)
    with _ws(server) as ws:
        _until(ws, lambda m: m["type"] == "state")
        skipped = server.counts["skipped"]
        for k in range(200):
            ws.send(json.dumps({"type": "joint", "index": 0, "value": math.radians(90 - k * 0.1)}))
        st = settle(c)
        assert server.counts["skipped"] > skipped, "every message of the drag was run"
        assert abs(np.degrees(c.bridge.servo.angle(st.pulse_us)[0]) - (90 - 199 * 0.1)) < 0.3, "not the last value"


def test_one_rule_for_program_names(bridge, tmp_path) -> None:
    c = PanelController(bridge)
    s = PanelServer(c, programs_dir=tmp_path)
    s.start()
    try:
        with _ws(s) as ws:
            for name in ("../x", "my pick", "a" * 41, "", "pick.toml", " pick"):
                ws.send(json.dumps({"type": "teach", "program": name}))
                assert _error(ws)["field"] == "program", name
                ws.send(json.dumps({"type": "save_program", "name": name}))
                assert _error(ws)["field"] == "name", name
            ws.send(json.dumps({"type": "teach", "program": "pick-2_b"}))
            assert _until(ws, lambda m: m["type"] in ("taught", "error"))["type"] == "taught"
            ws.send(json.dumps({"type": "save_program", "name": "pick-2_b"}))
            assert _until(ws, lambda m: m["type"] in ("saved", "error"))["file"] == "pick-2_b.toml"
        assert list(c.programs) == ["pick-2_b"]
        (tmp_path / "odd.toml").write_text(
            '[program]\nname = "my pick"\n[[waypoints]]\nname = "a"\nq_deg = [90, 90, 0, 0, 90]\n'
            '[[steps]]\nmove = "joint"\nto = "a"\n'
        )
        with pytest.raises(PanelInputError, match="odd.toml"):
            c.load_program(tmp_path / "odd.toml")
    finally:
        s.stop()


def test_control_stays_free_when_the_controlling_page_closes(server) -> None:
    """docs/panel.md: the motion stops, no page controls until one takes control, and a page
    that connects while none controls gets control."""
    c = server.controller
    c.estop()
    c.enable()
    c.move_joints(np.radians([150, 90, 0, 0, 90]))
    settle(c)
    c.set_speed(0.05)
    try:
        a = _ws(server)  # the first page: it controls
        assert _until(a, lambda m: m["type"] == "state")["role"] == "control"
        with _ws(server) as b:
            assert _until(b, lambda m: m["type"] == "state")["role"] == "view"
            a.send(json.dumps({"type": "joint", "index": 0, "value": math.radians(20)}))
            wait_for(lambda: c._motion is not None, "the motion", c)
            a.close()
            wait_for(lambda: c._motion is None, "the motion to stop")
            assert c.stop["reason"] == "the controlling page closed"
            st = _until(b, lambda m: m["type"] == "state" and not m["controlled"] and m["stop"])
            assert st["role"] == "view" and st["stop"]["reason"] == "the controlling page closed"
            b.send(json.dumps({"type": "joint", "index": 0, "value": 1.0}))
            assert "view-only" in _error(b)["message"]
            b.send(json.dumps({"type": "take_control"}))
            assert _until(b, lambda m: m["type"] == "state" and m["role"] == "control")["controlled"]
            with _ws(server) as late:
                assert _until(late, lambda m: m["type"] == "state")["role"] == "view"
        with _ws(server) as first:  # nobody controls: a page that connects now does
            assert _until(first, lambda m: m["type"] == "state")["role"] == "control"
    finally:
        c.set_speed(0.3)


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
    end = time.monotonic() + PATIENCE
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
