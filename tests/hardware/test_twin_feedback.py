"""The live twin on servos with position feedback (the emulated Feetech bus, an SO-101): the actual
arm is the measured one, so the tracking error is the real lag of the servo behind a fast setpoint;
with servo models, the twin's status line names the worst joint's torque margin.

The bus runs on a manual clock: the servos move only when the test advances it, so the lag is
exact and nothing depends on the wall clock.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from feetech_loopback import so101_toml

from arm5_pin import Arm, ArmParams
from arm5_pin.dynamics.check import check_pose
from arm5_pin.hands_on.twin import LiveTwin, TwinError
from arm5_pin.hardware.feetech.driver import FeetechDriver
from arm5_pin.hardware.feetech_sim import FeetechBus as EmulatedBus

TICK = 2 * math.pi / 4096  # rad


@pytest.fixture
def rig():
    params = ArmParams.from_toml(so101_toml(extra="\n[tool]\npayload_kg = 0.2\n"))
    bus = EmulatedBus(params, rate=None)  # a manual clock: the servos move when the test says
    bus.start()
    driver = FeetechDriver(bus.port, params)
    driver.open()
    try:
        driver.enable()
        yield bus, driver, Arm(params)
    finally:
        driver.close()
        bus.close()


def test_the_tracking_error_is_the_servo_lagging_a_fast_setpoint(rig) -> None:
    bus, driver, arm = rig
    twin = LiveTwin(driver, arm=arm, margin_every=0.0)
    assert twin.source == "measured" and twin.trace is None
    target = driver.joint_state().q_measured.copy()
    target[0] += 1.0  # one radian of the pan joint in one 20 ms setpoint: far beyond the servo's speed
    driver.send_setpoint(target, 0.02)
    twin.command(target)
    bus.advance(0.05)  # 50 ms of the bus's clock
    s = twin.sample()
    measured = bus.joint_positions()
    np.testing.assert_allclose(s.servo, measured, atol=TICK)
    np.testing.assert_allclose(s.error, target - s.servo, atol=1e-12)  # commanded - measured
    assert 0.6 < s.error[0] < 1.0 - 1e-3  # the servo has covered a little of it: the real lag
    np.testing.assert_allclose(s.reported, target, atol=TICK)  # what was commanded, not where it is
    assert bus.wait_until(lambda: abs(bus.joint_positions()[0] - target[0]) < TICK, timeout=30.0)
    s2 = twin.sample()
    assert abs(s2.error[0]) <= 2 * TICK
    # the torque margin of the held (measured) pose, its worst joint on the status line
    expect = check_pose(arm, np.clip(s2.servo, arm.lower, arm.upper))
    assert s2.worst_joint == expect.worst_joint == "shoulder_lift"
    assert s2.worst_margin == pytest.approx(expect.margin)
    line = twin.status_line()
    assert line.startswith("tracking error ") and "(measured)" in line
    assert line.endswith(f"torque margin {100 * expect.margin:.0f} % ({expect.worst_joint})")
    assert "smallest torque margin" in twin.summary() and "(measured)" in twin.summary()


def test_a_stalling_pose_is_flagged_on_the_status_line(rig) -> None:
    bus, driver, arm = rig
    arm.set_payload(0.5)  # the twin's own copy follows the arm given to it
    twin = LiveTwin(driver, arm=arm, margin_every=0.0, max_samples=3)
    for _ in range(5):
        twin.sample()
    assert len(twin.samples) == 3
    s = twin.samples[-1]
    assert s.worst_margin == pytest.approx(check_pose(arm, np.clip(s.servo, arm.lower, arm.upper)).margin)
    assert s.worst_margin < 0.2 and " LOW (" in twin.status_line()


def test_without_an_arm_no_margin_and_bad_settings_are_named(rig) -> None:
    bus, driver, arm = rig
    twin = LiveTwin(driver)  # no arm: no margins
    s = twin.sample()
    assert twin.margins is None and s.worst_margin is None and "torque margin" not in twin.status_line()
    with pytest.raises(TwinError, match="arm"):
        LiveTwin(driver, arm=Arm(ArmParams.default()))  # another arm's joints
    with pytest.raises(TwinError, match="max_samples"):
        LiveTwin(driver, max_samples=0)
    with pytest.raises(TwinError, match="margin_every"):
        LiveTwin(driver, margin_every=-1.0)


@pytest.mark.slow
@pytest.mark.firmware
def test_cli_stream_with_the_twin_reports_the_smallest_torque_margin(tmp_path, capsys) -> None:
    import re
    import tomllib
    from importlib import resources

    import tomlkit

    from arm5_pin.cli import main

    d = tomllib.loads(resources.files("arm5_pin").joinpath("data/arm5.toml").read_text("utf-8"))
    d["servos"] = {f"joint{i}": {"model": "MG996R", "voltage_v": 4.8} for i in range(1, 6)}
    arm_file = tmp_path / "arm.toml"
    arm_file.write_text(tomlkit.dumps(d))
    t = np.arange(24) / 24.0
    q = np.radians([90.0, 60.0, -30.0, 45.0, 90.0]) + np.outer(0.2 * np.sin(np.pi * t), [0, 1, 0, 0, 0])
    csv = tmp_path / "wave.csv"
    csv.write_text(
        "t,joint1,joint2,joint3,joint4,joint5\n"
        + "".join(",".join(f"{v:.6f}" for v in (a, *b)) + "\n" for a, b in zip(t, q, strict=True))
    )
    assert main(["stream", "--arm", str(arm_file), "--port", "sim", str(csv), "--twin"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"largest tracking error [\d.]+ deg, smallest torque margin (-?\d+) % \((joint\d)\)", out)
    assert m, out
    arm = Arm(ArmParams.from_dict(d))
    lowest = min(check_pose(arm, qk).margin for qk in q)  # the shaft follows the commanded wave
    assert m.group(2) == "joint2" and abs(int(m.group(1)) - 100 * lowest) <= 5
