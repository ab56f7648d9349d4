"""The control panel in the real browser (Debian's chromium, headless, Playwright) on a bus arm:
the page shows each joint's load and temperature as the emulated STS3215 servos measure them,
and names the joint whose servo reports an error. Waits are on states, never wall-clock sleeps."""

from __future__ import annotations

import time

import pytest
from feetech_loopback import so101_toml

from arm5_pin import Arm
from arm5_pin.description import ArmParams
from arm5_pin.hardware.feetech.driver import FeetechDriver
from arm5_pin.hardware.feetech_sim import ErrorBit
from arm5_pin.panel import PanelController, PanelServer

pytestmark = [pytest.mark.browser, pytest.mark.slow]

PATIENCE = 120.0


def wait_for(cond, what: str):
    end = time.monotonic() + PATIENCE
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def test_the_page_shows_load_temperature_and_faults_per_joint(chromium) -> None:
    params = ArmParams.from_toml(so101_toml())
    driver = FeetechDriver("sim", params)
    server = PanelServer(PanelController(driver, Arm(params)))
    try:
        url = server.start()
        snap = server.controller.snapshot()["board"]["feedback"]
        assert len(snap["load"]) == len(snap["temperature"]) == 6
        page = chromium(1100, 720).new_page()
        page.goto(url)
        shown = wait_for(lambda: page.text_content("#joint1-feedback") or "", "the feedback on the page")
        celsius = driver.joint_state().temperature[1]
        assert shown.startswith("load ") and f"{celsius:.0f} °C" in shown  # what the servo measures
        # torque on: shoulder_lift holds the arm against gravity, and the page shows its load
        server.controller.enable()
        load = wait_for(lambda: abs(driver.joint_state().load[1]) > 0.02 and driver.joint_state().load[1], "a load")
        wait_for(lambda: f"load {load * 100:.0f} %" in (page.text_content("#joint1-feedback") or ""), "the load")
        driver.sim.set_temperature(58.0, 2)
        wait_for(lambda: "58 °C" in (page.text_content("#joint1-feedback") or ""), "the new temperature")
        driver.sim.inject_error(3, int(ErrorBit.OVERLOAD))
        wait_for(lambda: "overload" in (page.text_content("#joint2-feedback") or ""), "the fault on the page")
        assert "overload" not in (page.text_content("#joint1-feedback") or "")
    finally:
        server.stop()
        driver.close()
