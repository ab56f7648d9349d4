"""The servos' section of the panel in the real browser (Debian's chromium, headless, Playwright):
torque margins with their flags, the bus servos' feedback, a servo fault shown with its joint.

On the emulated Mega2560 board (the real firmware on simavr, hobby servos: margins, no feedback)
and on the emulated Feetech bus (an SO-101 with STS3215 bus servos: margins and feedback). Every
wait is on a state (the page's, the controller's, the bus's), never a wall-clock sleep.
"""

from __future__ import annotations

import time
import tomllib
from importlib import resources

import numpy as np
import pytest
from feetech_loopback import so101_toml

from arm5_pin import Arm, ArmParams
from arm5_pin.dynamics.check import check_pose
from arm5_pin.hardware.bridge import ServoBridge
from arm5_pin.hardware.feetech.driver import FeetechDriver
from arm5_pin.hardware.feetech_sim import FeetechBus as EmulatedBus
from arm5_pin.panel import PanelController, PanelServer

pytestmark = [pytest.mark.browser, pytest.mark.slow]

PATIENCE = 180.0  # s of wall clock: the safety net of every wait
OUT = np.radians([90.0, 0.0, 0.0, 0.0, 90.0])  # straight out: the shoulder's MG996R stalls with 50 g
HALF = np.radians([90.0, 45.0, 0.0, 0.0, 90.0])  # the shoulder holds it with 12 % to spare


def mega_params() -> ArmParams:
    """The paper's arm with MG996R servos at 4.8 V and 50 g at the tool."""
    d = tomllib.loads(resources.files("arm5_pin").joinpath("data/arm5.toml").read_text("utf-8"))
    d["servos"] = {f"joint{i}": {"model": "MG996R", "voltage_v": 4.8} for i in range(1, 6)}
    d["tool"] = {"payload_kg": 0.05}
    return ArmParams.from_dict(d)


def wait_for(cond, c: PanelController, what: str):
    end = time.monotonic() + PATIENCE
    while time.monotonic() < end:
        c.heartbeat()
        value = cond()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def browser(chromium):
    return chromium(1100, 720)


def open_page(browser, server):
    page = browser.new_page()
    page.set_default_timeout(PATIENCE * 1000)
    page.goto(server.url)
    page.wait_for_function("window.panel && window.panel.connected && window.panel.state !== null")
    page.wait_for_function("window.panel.role === 'control'")
    return page


def cell(page, ident: str) -> str:
    return page.eval_on_selector(f"#{ident}", "e => e.textContent")


def headers(page) -> list[str]:
    return page.eval_on_selector_all("#servos th", "es => es.map(e => e.textContent)")


@pytest.mark.firmware
def test_mega_board_shows_margins_and_no_feedback(browser) -> None:
    params = mega_params()
    bridge = ServoBridge("sim", params, timeout=5.0)
    c = PanelController(bridge, heartbeat_timeout=5.0, page_timeout=6.0, margin_interval=0.0)
    server = PanelServer(c)
    server.start()
    page = None
    try:
        c.estop()
        c.enable()
        page = open_page(browser, server)
        page.wait_for_function("!document.getElementById('servo-section').hidden")
        assert headers(page) == ["joint", "margin"]  # hobby servos report nothing
        arm = Arm(params)
        for q, flag in ((HALF, "low"), (OUT, "stall")):
            c.move_joints(q)
            wait_for(lambda: c._motion is None, c, "the move to end")
            page.wait_for_function("f => document.getElementById('margin1').dataset.flag === f", arg=flag)
            expect = check_pose(arm, c.q_cmd).margins[0]
            assert cell(page, "margin1") == f"{100 * expect[1]:.0f} %"
            assert cell(page, "margin0") == "100 %"
            colour = page.eval_on_selector("#margin1", "e => getComputedStyle(e).backgroundColor")
            assert colour == {"low": "rgb(255, 221, 68)", "stall": "rgb(221, 0, 0)"}[flag]
        assert "0.05 kg payload" in cell(page, "servo-note")
        assert page.eval_on_selector("#faults", "e => e.hidden")
    finally:
        if page is not None:
            page.close()
        server.stop()
        bridge.close()


@pytest.fixture
def bus_server():
    params = ArmParams.from_toml(so101_toml(extra="\n[tool]\npayload_kg = 0.5\n"))
    bus = EmulatedBus(params)
    bus.start()
    driver = FeetechDriver(bus.port, params)
    driver.open()
    c = PanelController(driver, heartbeat_timeout=5.0, page_timeout=6.0, margin_interval=0.0)
    server = PanelServer(c)
    server.start()
    try:
        c.enable()
        yield bus, server
    finally:
        server.stop()
        driver.close()
        bus.close()


def test_bus_shows_feedback_and_a_fault_with_its_joint(browser, bus_server) -> None:
    bus, server = bus_server
    c = server.controller
    bus.set_temperature(47.0, servo_id=4)
    page = open_page(browser, server)
    try:
        page.wait_for_function("document.getElementById('temperature3').textContent === '47'")
        assert headers(page) == [
            "joint",
            "margin",
            "measured (deg)",
            "load (%)",
            "temp. (C)",
            "supply (V)",
            "current (A)",
        ]
        assert cell(page, "voltage0") == "7.4"
        # the shoulder's load: the arm's gravity torque (with the payload) over the stall torque
        load = Arm(c.params).gravity_torque(bus.joint_positions())[1] / 1.912
        page.wait_for_function(
            "v => Math.abs(parseFloat(document.getElementById('load1').textContent) - v) <= 1", arg=100 * load
        )
        assert page.eval_on_selector("#margin1", "e => e.dataset.flag") == "low"  # 8 % left
        # upper arm forward: beyond the shoulder's torque; the servo overloads and the motion stops
        c.move_joints(np.array([0.0, 1.2, -1.2, 0.0, 0.0, 0.5]))
        page.wait_for_function("!document.getElementById('stop-banner').hidden")
        reason = cell(page, "stop-reason")
        assert reason.startswith("Motion stopped: servo fault: shoulder_lift: overload")
        page.wait_for_function("!document.getElementById('faults').hidden")
        assert cell(page, "faults").startswith("Servo fault: shoulder_lift: overload")
        assert page.eval_on_selector("#servo1", "e => e.className") == "fault"
        assert page.eval_on_selector("#servo0", "e => e.className") == ""
        measured = bus.joint_positions()
        page.wait_for_function(
            "v => Math.abs(parseFloat(document.getElementById('measured1').textContent) - v) <= 0.2",
            arg=float(np.degrees(measured[1])),
        )
    finally:
        page.close()
