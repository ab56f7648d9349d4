"""The control panel in the real browser (Debian's chromium, headless, driven by Playwright)
against the real firmware on the emulated board (simavr).

Pulses are read from the emulator's pin trace (timed by the simulated clock) and from the
board's STATUS; the page is driven as a person would (clicks, slider input, keys). Every wait is
on a state (the board's STATUS and clock, the controller's motion, the page's own state), never
a wall-clock sleep: the emulated board runs at 0.1-0.7x real time depending on the machine's
load, and the tests hold on a busy machine (two CPU hogs on two cores). Wall-clock timeouts are
only a safety net against a hang.
"""

from __future__ import annotations

import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from arm5_pin.hardware.bridge import ServoBridge, board_status
from arm5_pin.hardware.protocol import State
from arm5_pin.kinematics.model import Arm
from arm5_pin.panel import PanelController, PanelServer

pytestmark = [pytest.mark.browser, pytest.mark.firmware, pytest.mark.slow]

ARTEFACTS = Path(__file__).resolve().parents[2] / "out" / "test-artifacts"


@pytest.fixture(scope="module")
def rig():
    bridge = ServoBridge("sim", timeout=5.0)  # a reply from a board slowed by a busy machine
    controller = PanelController(bridge, heartbeat_timeout=2.0, page_timeout=6.0)
    server = PanelServer(controller)
    server.start()
    try:
        yield server
    finally:
        server.stop()
        bridge.close()


@pytest.fixture(scope="module")
def browser(chromium):
    return chromium(1100, 720)


#: Safety net of every wait (s of wall clock): far beyond what a loaded machine needs.
PATIENCE = 180.0


def wait_for(cond, timeout=PATIENCE, what="condition"):
    """Poll ``cond`` (a state) until it is true; the timeout only ends a hang."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}: last {value!r}")


def status(server):
    c = server.controller
    return board_status(c._poll_status())


def board_wait(server, seconds):
    """Wait until the board's own clock has run ``seconds``; returns its last STATUS."""
    t0 = status(server).uptime
    return wait_for(lambda: (st := status(server)).uptime >= t0 + seconds and st, what=f"{seconds} s of board time")


def settled(server, board_s=0.1):
    """Wait for the motion to end and the board's pulses to hold for ``board_s`` of its clock."""
    c = server.controller
    wait_for(lambda: c._motion is None, what="the motion to end")
    prev = status(server)
    while True:
        st = board_wait(server, board_s)
        if st.pulse_us == prev.pulse_us:
            return st
        prev = st


def open_page(browser, server):
    page = browser.new_page()
    page.set_default_timeout(PATIENCE * 1000)  # waits on the page's state, not on a clock
    page.goto(server.url)
    page.wait_for_function("window.panel && window.panel.connected && window.panel.state !== null")
    return page


@pytest.fixture
def page(browser, rig):
    """A controlling page on a freshly reset, enabled board."""
    c = rig.controller
    c.estop()
    c.enable()
    p = open_page(browser, rig)
    p.wait_for_function("window.panel.role === 'control'")
    yield p
    p.close()
    wait_for(lambda: rig.controlling is None, what="the page to leave")


def slide(page, joint, value_deg):
    """Move a joint's slider as a person does (the input event of a range input)."""
    page.evaluate(
        "([j, v]) => { const s = document.getElementById('joint' + j); s.value = String(v);"
        " s.dispatchEvent(new Event('input')); }",
        [joint, value_deg],
    )


def pin_widths_after(server, joint, t_after):
    pin = server.controller.params.joints[joint].servo.pin
    rise, width = server.controller.bridge.board.pulses().on(pin)
    return width[rise > t_after]


def test_page_needs_token_host_and_origin(rig, browser) -> None:
    base = f"http://127.0.0.1:{rig.port}/"

    def code(url, headers=None):
        req = urllib.request.Request(url, headers=headers or {})
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                return r.status
        except urllib.error.HTTPError as e:
            return e.code

    assert code(rig.url) == 200
    assert code(base) == 403
    assert code(base + "?token=wrong") == 403
    assert code(base + "static/meshcat.js") == 403
    assert code(rig.url, {"Origin": "http://evil.example"}) == 403
    assert code(rig.url, {"Host": f"evil.example:{rig.port}"}) == 403
    # in the browser: the page without the token is refused, with it it loads the 3-D scene
    page = browser.new_page()
    resp = page.goto(base)
    assert resp.status == 403
    page.goto(rig.url)
    page.wait_for_function("window.panel && window.panel.connected")
    page.wait_for_function("window.viewer.scene.getObjectByName('board') !== undefined")
    # a websocket from a foreign origin is refused (the browser sends the page's Origin)
    foreign = browser.new_page()
    foreign.goto("about:blank")
    result = foreign.evaluate(
        """(url) => new Promise(res => { const ws = new WebSocket(url);
            ws.onopen = () => res('open'); ws.onerror = () => res('refused'); })""",
        rig.url.replace("http://", "ws://").replace("/?", "/ws?"),
    )
    assert result == "refused"
    foreign.close()
    page.close()


def test_slider_moves_the_pulse_to_the_calibrated_value(rig, page) -> None:
    c = rig.controller
    target = np.radians(60.0)
    slide(page, 0, 60)
    expected = c.bridge.servo.pulse_us(np.r_[target, c.q_cmd[1:]])[0]  # the calibration: 60 deg -> us
    wait_for(lambda: abs(status(rig).pulse_us[0] - expected) < 0.6, what=f"the joint1 pulse {expected} us")
    t = status(rig).uptime
    widths = wait_for(lambda: (w := pin_widths_after(rig, 0, t)).size >= 3 and list(w), what="pulses on the pin")
    assert np.allclose(widths[-3:], expected, atol=1.0)
    page.wait_for_function("Math.abs(parseFloat(document.getElementById('joint0-board').textContent) - 60) < 0.6")


def test_jog_pad_moves_the_tool_the_way_it_says(rig, page) -> None:
    c = rig.controller
    arm = Arm(c.params)
    # start from a pose away from singularities
    c.move_joints(np.radians([90, 60, -30, -30, 90]))
    settled(rig)
    p0 = arm.fk(c.board_q())[:3, 3]
    pc0 = arm.fk(c.q_cmd)[:3, 3]
    page.check("input[name=jogmode][value=step]")
    page.fill("#step", "10")
    t_click = time.perf_counter()
    page.click("button.jog[data-dir='0,0,1']")  # +Z, 10 mm
    wait_for(lambda: c.last_motion_start.get("created", 0.0) > t_click, what="the jog step to start")
    settled(rig)
    p1 = arm.fk(c.board_q())[:3, 3]
    d = p1 - p0
    dc = arm.fk(c.q_cmd)[:3, 3] - pc0
    assert d[2] == pytest.approx(0.010, abs=0.0015), (d, dc, c.events[-5:], page.evaluate("window.panel.sent"))
    assert abs(d[0]) < 0.002 and abs(d[1]) < 0.002
    # hold to move along -X for a while, then release: it stops
    page.check("input[name=jogmode][value=hold]")
    btn = page.locator("button.jog[data-dir='-1,0,0']")
    box = btn.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    # held until the commanded tool has gone 5 mm (however long the machine takes for that)
    wait_for(lambda: arm.fk(c.q_cmd)[0, 3] < p1[0] - 0.005, what="the held jog to go 5 mm")
    page.mouse.up()
    settled(rig)
    p2 = arm.fk(c.board_q())[:3, 3]
    d = p2 - p1
    assert d[0] < -0.004, d
    assert abs(d[1]) < 0.2 * abs(d[0]) and abs(d[2]) < 0.2 * abs(d[0]), d
    board_wait(rig, 0.2)
    p3 = arm.fk(c.board_q())[:3, 3]
    assert np.linalg.norm(p3 - p2) < 1e-4, "the tool moved after the button was released"


def test_program_runs_and_shows_progress(rig, page) -> None:
    c = rig.controller
    c.move_joints(np.radians([90, 60, -30, -30, 90]))  # away from the stretched-arm singularity
    settled(rig)
    page.fill("#program-name", "pick")
    page.click("#teach")
    page.select_option("#teach-move", "line")
    c.move_joints(np.radians([60, 70, -20, -40, 90]))
    settled(rig)
    page.click("#teach")
    page.wait_for_selector("button.run-program[data-name=pick]")
    page.click("button.run-program[data-name=pick]")
    page.wait_for_function("document.getElementById('progress').value > 0.05 || window.panel.errors.length > 0")
    assert not page.evaluate("window.panel.errors"), page.evaluate("window.panel.errors")
    page.wait_for_function("document.getElementById('motion').textContent.includes('program pick')")
    page.wait_for_function("document.getElementById('motion').textContent.includes('line to wp2')")
    settled(rig)
    assert not any("heartbeat" in e for _, e in c.events[-3:]), c.events[-3:]
    np.testing.assert_allclose(c.board_q(), np.radians([60, 70, -20, -40, 90]), atol=np.radians(0.2))


@pytest.mark.parametrize("start", ["DISABLED", "ARMED", "ACTIVE", "ESTOP", "MOVING"])
def test_estop_from_every_state_cuts_the_pulses(rig, page, start) -> None:
    c = rig.controller
    if start == "DISABLED":
        c.disable()
    elif start == "ESTOP":
        c.estop()
    elif start in ("ACTIVE", "MOVING"):
        q = c.q_cmd.copy()
        q[4] += -0.1 if q[4] > 1.0 else 0.1  # a pose other than the commanded one: pulses start
        c.move_joints(q)
        wait_for(lambda: status(rig).state == State.ACTIVE, what="ACTIVE")
        if start == "MOVING":
            slide(page, 0, 10)
            wait_for(lambda: c._motion is not None, what="the motion")
    page.wait_for_function(f"window.panel.state.board.state === '{'ACTIVE' if start == 'MOVING' else start}'")
    key = {"DISABLED": "Escape", "ARMED": " ", "ACTIVE": "click", "ESTOP": "Escape", "MOVING": "click"}[start]
    t_press = time.perf_counter()
    if key == "click":
        page.click("#estop")
    else:
        page.keyboard.press("Space" if key == " " else key)
    st = wait_for(lambda: (s := status(rig)).state == State.ESTOP and s, what="ESTOP")
    assert not st.outputs_on
    wait_for(
        lambda: {e["channel"] for e in rig.estops if e["received"] > t_press} == {"/estop", "/ws"},
        what="the E-STOP on both sockets",
    )
    board_wait(rig, 0.1)  # five PWM periods of the board's clock
    for j in range(len(rig.controller.params.joints)):
        assert len(pin_widths_after(rig, j, st.uptime + 0.001)) == 0, f"joint{j + 1} pulsed after the E-STOP"
    page.wait_for_function("window.panel.state.board.state === 'ESTOP'")
    page.wait_for_function("!document.getElementById('stop-banner').hidden")
    assert page.inner_text("#stop-reason").startswith("E-STOP")
    # it needs an explicit re-enable
    page.evaluate("() => document.getElementById('joint1').dispatchEvent(new Event('input'))")
    page.wait_for_function("window.panel.errors.some(e => e.includes('enable'))")
    assert status(rig).state == State.ESTOP
    page.click("#enable")
    wait_for(lambda: status(rig).state == State.ARMED, what="ARMED after enable")


def test_second_page_is_view_only_until_it_takes_control(rig, browser, page) -> None:
    c = rig.controller
    other = open_page(browser, rig)
    other.wait_for_function("window.panel.role === 'view'")
    other.evaluate("() => window.panel.send({type: 'joint', index: 0, value: 0.5})")
    other.wait_for_function("window.panel.errors.some(e => e.includes('view-only'))")
    assert c._motion is None
    other.click("#take")
    other.wait_for_function("window.panel.role === 'control'")
    page.wait_for_function("window.panel.role === 'view'")
    # a view-only page's E-STOP still works
    page.click("#estop")
    wait_for(lambda: status(rig).state == State.ESTOP, what="ESTOP from the view-only page")
    other.close()


def test_closing_the_controlling_page_stops_motion(rig, page) -> None:
    c = rig.controller
    c.move_joints(np.radians([150, 90, 0, 0, 90]))
    settled(rig)
    c.set_speed(0.05)
    try:
        q_start = c.q_cmd[0]
        slide(page, 0, 20)
        wait_for(lambda: c._motion is not None, what="the motion")
        wait_for(lambda: c.q_cmd[0] < q_start - np.radians(2), what="the joint to move")
        page.close()
        wait_for(lambda: c._motion is None, what="the motion to stop")
        p1 = settled(rig).pulse_us[0]
        p2 = board_wait(rig, 0.3).pulse_us[0]
        assert p1 == p2, "the pulse kept changing after the controlling page closed"
        assert any("the controlling page closed" in e for _, e in c.events[-5:]), c.events[-5:]
        q = c.bridge.servo.angle(status(rig).pulse_us)[0]
        assert np.degrees(q) > 30, "the joint went on to the slider's target"
        assert status(rig).state == State.ACTIVE, "the board holds its pose"
    finally:
        c.set_speed(0.3)


def test_missing_heartbeat_stops_motion(rig, page) -> None:
    c = rig.controller
    c.move_joints(np.radians([10, 90, 0, 0, 90]))
    settled(rig)
    c.set_speed(0.05)  # 160 deg at 5 % of the speed limit: longer than the wait below
    try:
        slide(page, 0, 170)
        wait_for(lambda: c._motion is not None, what="the motion")
        # the page freezes: its timers (heartbeat included) stop, the websocket stays open
        cdp = page.context.new_cdp_session(page)
        cdp.send("Debugger.enable")
        cdp.send("Debugger.pause")
        # the page's worker stops beating when the page has been silent for page_timeout, and
        # the server stops the motion heartbeat_timeout later
        t_paused = time.monotonic()
        wait_for(lambda: c._motion is None, what="the motion to stop")
        late = time.monotonic() - t_paused - (c.page_timeout + c.heartbeat_timeout)
        assert late < 3.0, f"{late:.1f} s later than page_timeout + heartbeat_timeout"
        assert c.stop is not None and "no heartbeat" in c.stop["reason"], (c.stop, c.events[-5:])
        cdp.send("Debugger.resume")
        # the reason is on the page, in the banner over the view, not only in the event list
        page.wait_for_function("!document.getElementById('stop-banner').hidden")
        assert "no heartbeat" in page.inner_text("#stop-reason")
        assert page.locator("#stop-banner").is_visible()
    finally:
        c.set_speed(0.3)


def test_heartbeat_goes_on_while_the_page_is_busy(rig, page) -> None:
    """The page's main thread blocked longer than the heartbeat timeout (a long frame of
    software rendering): the worker's heartbeats go on and the motion with them."""
    c = rig.controller
    c.move_joints(np.radians([150, 90, 0, 0, 90]))
    settled(rig)
    c.set_speed(0.05)
    try:
        slide(page, 0, 20)
        wait_for(lambda: c._motion is not None, what="the motion")
        busy_s = c.heartbeat_timeout + 1.5  # < page_timeout: a slow page, not a hung one
        assert busy_s < c.page_timeout - 1.0
        page.evaluate("(ms) => { const t = performance.now(); while (performance.now() - t < ms) {} }", busy_s * 1000)
        assert c._motion is not None, f"the motion stopped while the page was busy: {c.events[-3:]}"
        assert c.stop is None, c.stop  # no stop of any kind since the motion started
        assert page.evaluate("window.panel.beats") > 0
    finally:
        c.halt("end of the test")
        c.set_speed(0.3)
        settled(rig)


def test_slider_drag_is_throttled_and_ends_on_its_last_value(rig, page) -> None:
    c = rig.controller
    c.move_joints(np.radians([90, 90, 0, 0, 90]))
    settled(rig)
    sent, elapsed = page.evaluate(
        """() => { const s = document.getElementById('joint0'); const n0 = window.panel.sent;
            const t0 = performance.now();
            for (let k = 0; k <= 200; k++) { s.value = String(90 - k * 0.25); s.dispatchEvent(new Event('input')); }
            return [window.panel.sent - n0, performance.now() - t0]; }"""
    )
    assert sent <= 1 + elapsed / 50 + 1, (sent, elapsed)  # 200 input events, at most one message per 50 ms
    # the last value (40 deg) follows within one period: the arm goes there
    wait_for(
        lambda: (
            c._motion is not None
            and abs(np.degrees(c._motion.target[0]) - 40) < 1e-6
            or (c._motion is None and abs(np.degrees(c.q_cmd[0]) - 40) < 1e-6)
        ),
        what="the slider's last value as target",
    )
    st = settled(rig)
    assert abs(np.degrees(c.bridge.servo.angle(st.pulse_us)[0]) - 40) < 0.3


def test_ik_target_is_previewed_before_it_runs(rig, page) -> None:
    c = rig.controller
    arm = Arm(c.params)
    c.move_joints(np.radians([90, 90, 0, 0, 90]))
    settled(rig)
    target = arm.fk(np.radians([60, 70, -20, -40, 90]))[:3, 3]
    for axis, v in zip("xyz", target * 1000, strict=True):
        page.fill(f"#t{axis}", f"{v:.1f}")
    page.click("#preview")
    page.wait_for_function("!document.getElementById('run-preview').disabled")
    page.wait_for_function("window.viewer.scene.getObjectByName('preview').visible === true")
    assert "s to q" in page.inner_text("#preview-info")
    q_before = c.q_cmd.copy()
    ticks = c.ticks
    wait_for(lambda: c.ticks > ticks + 10, what="ten control periods")
    np.testing.assert_array_equal(c.q_cmd, q_before)  # a preview moves nothing
    page.click("#run-preview")
    wait_for(lambda: c._motion is not None, what="the move to start")
    settled(rig)
    p = arm.fk(c.board_q())[:3, 3]
    np.testing.assert_allclose(p, np.round(target * 1000, 1) / 1000, atol=1e-3)
    page.wait_for_function("window.viewer.scene.getObjectByName('preview').visible === false")
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTEFACTS / "panel.png"))


@pytest.fixture(scope="module")
def scene_rig():
    """A panel with a scene: a box where the tool is with joint1 at 30 deg (pose below)."""
    from arm5_pin.collision import CollisionChecker, Scene

    bridge = ServoBridge("sim", timeout=5.0)
    arm = Arm(bridge.params)
    scene = Scene()
    scene.add_box("box", (0.06, 0.06, 0.06), arm.fk(np.radians([30, 60, -30, -30, 90]))[:3, 3])
    controller = PanelController(bridge, checker=CollisionChecker(arm, scene), heartbeat_timeout=2.0)
    server = PanelServer(controller, scene=scene)
    server.start()
    try:
        yield server
    finally:
        server.stop()
        bridge.close()


def test_slider_into_a_box_of_the_scene_is_refused(scene_rig, browser) -> None:
    rig = scene_rig
    c = rig.controller
    c.estop()
    c.enable()
    page = open_page(browser, rig)
    try:
        page.wait_for_function("window.panel.role === 'control'")
        page.wait_for_function("window.viewer.scene.getObjectByName('box') !== undefined")
        c.move_joints(np.radians([90, 60, -30, -30, 90]))
        st = settled(rig)
        before, t = st.pulse_us, st.uptime
        slide(page, 0, 30)  # joint1 to 30 deg: link5 into the box
        page.wait_for_function("window.panel.errors.some(e => e.includes('collision'))")
        page.wait_for_function("document.getElementById('collision').textContent.includes('link5 / box')")
        page.wait_for_function("window.viewer.scene.getObjectByName('collision').visible === true")
        assert c._motion is None
        after = board_wait(rig, 0.1).pulse_us  # five PWM periods of the board's clock
        assert after == before, "the board's pulses changed"
        widths = pin_widths_after(rig, 0, t)
        assert widths.size > 3 and np.allclose(widths, before[0], atol=0.6), "joint1 pulsed another width"
        # a move that stays clear of the box still runs
        slide(page, 0, 75)
        servo = c.bridge.servo
        wait_for(lambda: abs(np.degrees(servo.angle(status(rig).pulse_us)[0]) - 75) < 0.3, what="joint1 at 75 deg")
    finally:
        page.close()
