"""``arm5 bus calibrate`` on the emulated STS3215 bus (its own, independent model of the servos),
with its scripted hand moving the joints: the joint angles the driver then commands are the ones
the emulated shafts take, through mountings and homing offsets the calibration did not know."""

from __future__ import annotations

import math
import sys
import tomllib

import numpy as np
import pytest
from feetech_loopback import Presses, so101_toml

from arm5_pin.cli import main
from arm5_pin.description import ArmParams
from arm5_pin.hardware.feetech import driver as D
from arm5_pin.hardware.feetech.bus import NoAnswerError
from arm5_pin.hardware.feetech.driver import FeetechDriver
from arm5_pin.hardware.feetech.protocol import STS3215
from arm5_pin.hardware.feetech_sim import FeetechBus as EmulatedBus

TPR = 4096 / (2 * math.pi)

#: Where each joint's zero sits on its shaft (encoder steps) and which way it turns: far from the
#: middle, one range through the encoder's 4095 -> 0 seam (wrist roll), one reversed (wrist flex).
MOUNTING = [(3400.0, 1), (1200.0, 1), (2600.0, 1), (2048.0, -1), (3900.0, 1), (700.0, 1)]
#: Homing offsets earlier calibrations left in the servos' EEPROM (ticks).
OLD_OFFSETS = [1500, -2000, 0, 900, -1000, 0]


@pytest.fixture
def bus():
    params = ArmParams.from_toml(so101_toml(calibrated=False))
    b = EmulatedBus(params, mounting=MOUNTING)
    for s, off in zip(b.servos, OLD_OFFSETS, strict=True):
        s.set("homing_offset", off, persist=True)
    b.start()
    yield b
    b.close()


def _sweep(bus: EmulatedBus, params: ArmParams):
    def go() -> None:
        for k, j in enumerate(params.joints):
            lo, hi = j.limits.lower, j.limits.upper
            bus.move_joint_by_hand(k, [lo, hi, 0.0], speed=3.0, hold=0.1)

    return go


def test_calibration_on_the_emulated_bus_maps_joint_angles_to_the_shafts(tmp_path, bus, monkeypatch, capsys) -> None:
    desc = tmp_path / "so101.toml"
    desc.write_text(so101_toml(calibrated=False))
    params = ArmParams.load(desc)
    monkeypatch.setattr(sys, "stdin", Presses(bus, _sweep(bus, params)))
    argv = ["bus", "calibrate", "--arm", str(desc), "--port", bus.port, "--reverse", "wrist_flex"]
    assert main(argv) == 0, capsys.readouterr()
    doc = tomllib.loads(desc.read_text())
    for k, name in enumerate(params.joint_names):
        s = doc["servos"][name]
        assert -2047 <= s["homing_offset"] <= 2047 and 0 <= s["min_tick"] < s["max_tick"] <= 4095
        assert bus.servos[k].get("homing_offset") == s["homing_offset"]
    # the EEPROM keeps it over a power cycle (written with the lock open)
    bus.power_cycle()
    capsys.readouterr()
    assert main(["bus", "verify", "--arm", str(desc), "--port", bus.port]) == 0, capsys.readouterr().out
    # found again: nothing redone
    monkeypatch.setattr(sys, "stdin", iter(()))
    assert main(["bus", "calibrate", "--arm", str(desc), "--port", bus.port]) == 0
    assert "nothing redone" in capsys.readouterr().out
    # the angles the driver commands are the shafts' joint angles, through the emulator's mountings
    calibrated = ArmParams.load(desc)
    with FeetechDriver(bus.port, calibrated) as arm:
        np.testing.assert_allclose(arm.last_pose(), bus.joint_positions(), atol=1.5 / TPR)
        arm.enable()
        q = 0.6 * calibrated.lower + 0.1 * calibrated.upper
        arm.move_to(q, 0.5)
        arm.wait_settled(timeout=30)
        assert bus.wait_until(lambda: np.abs(bus.joint_positions() - q).max() < 2 / TPR, timeout=10.0)
        np.testing.assert_allclose(bus.joint_positions(), q, atol=2 / TPR)
        # the servo's own limits refuse a goal past the range, whoever sends it
        s = calibrated.joints[1].bus_servo
        arm.bus.write(s.id, STS3215["goal_position"], 4095 if s.max_tick < 4095 else 0)
        bus.wait_for(1.0)
        assert calibrated.lower[1] - 0.05 <= bus.joint_positions()[1] <= calibrated.upper[1] + 0.05
    # port "sim": an emulated bus as the calibration describes it (IDs, offsets, zeros)
    with FeetechDriver("sim", calibrated) as arm:
        assert [s.get("homing_offset") for s in arm.sim.servos] == [
            j.bus_servo.homing_offset for j in calibrated.joints
        ]
        np.testing.assert_allclose(arm.last_pose(), arm.sim.joint_positions(), atol=1.5 / TPR)
        np.testing.assert_allclose(arm.last_pose(), 0.0, atol=1.5 / TPR)
    # a servo recalibrated elsewhere (or swapped) is named
    bus.servo(3).set("homing_offset", 512, persist=True)
    with pytest.raises(D.CalibrationMismatchError, match=r"elbow_flex \(ID 3\): the servo's homing offset is 512"):
        FeetechDriver(bus.port, calibrated)


def test_a_supply_of_the_other_version_keeps_torque_off(tmp_path) -> None:
    params = ArmParams.from_toml(so101_toml())
    b = EmulatedBus(params, voltage=12.0)
    b.start()
    try:
        with (
            FeetechDriver(b.port, params) as arm,
            pytest.raises(D.SupplyVoltageError, match="12.0 V, outside the STS3215's"),
        ):
            arm.enable()
        assert not any(s.get("torque_enable") for s in b.servos)
    finally:
        b.close()


def test_a_silent_servo_and_a_wrong_model_on_the_emulated_bus(tmp_path) -> None:
    params = ArmParams.from_toml(so101_toml())
    b = EmulatedBus(params)
    b.start()
    try:
        b.fault(4).silent = True
        with pytest.raises(D.ServoMissingError, match=r"wrist_flex \(ID 4\): no servo answers ID 4"):
            FeetechDriver(b.port, params)
        b.fault(4).silent = False
        b.set_model_number(2, 1284)
        with pytest.raises(D.WrongModelError, match=r"shoulder_lift \(ID 2\): the servo reports model number 1284"):
            FeetechDriver(b.port, params)
    finally:
        b.close()
    d = EmulatedBus(params, ids=[1, 2, 3, 3, 5, 6], initial=[0.0, 0.0, 0.3, -0.3, 0.0, 0.0])
    d.start()
    try:
        with pytest.raises(D.DuplicateIdError, match=r"elbow_flex \(ID 3\): more than one servo answers ID 3"):
            FeetechDriver(d.port, params)
    finally:
        d.close()


def test_a_servo_that_goes_quiet_or_garbles_mid_motion_is_named() -> None:
    params = ArmParams.from_toml(so101_toml())
    b = EmulatedBus(params)
    b.start()
    try:
        with FeetechDriver(b.port, params) as arm:
            arm.enable()
            arm.send_setpoint(np.zeros(6), 0.02)
            b.fault(5).bad_checksum = True
            with pytest.raises(D.ServoMissingError, match=r"wrist_roll \(ID 5\): damaged answers .*bad checksum") as e:
                arm.send_setpoint(np.full(6, 0.01), 0.02)
            assert e.value.field == "checksum"
            with pytest.raises(
                NoAnswerError, match=r"servo ID 5's answers to READ 56\+2 .* damaged on every try"
            ) as e2:
                arm.bus.read(5, STS3215["present_position"])
            assert e2.value.damaged and e2.value.servo_id == 5
            b.fault(5).bad_checksum = False
            b.fault(2).silent = True
            with pytest.raises(D.ServoMissingError, match=r"shoulder_lift \(ID 2\): no answer to the feedback read"):
                arm.joint_state()
    finally:
        b.close()
