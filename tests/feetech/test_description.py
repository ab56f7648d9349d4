"""Bus servos in the description: ``[servos.<joint>]`` with ``bus = "feetech"`` and ``[bus]``, for a
URDF arm (the SO-101) and a DH arm (the paper's), and every bad field named."""

from __future__ import annotations

import math

import pytest
from feetech_loopback import so101_toml

from arm5_pin.description import ArmParams
from arm5_pin.description.bus import with_bus_servos
from arm5_pin.exceptions import ParamsError


def test_the_so101_description_names_its_bus_servos() -> None:
    p = ArmParams.from_toml(so101_toml(extra='\n[controller]\nwatchdog_action = "release"\n'))
    assert p.has_bus_servos and p.bus_kind == "feetech" and not p.has_servos
    assert p.joint_names == ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll", "gripper"]
    assert [j.bus_servo.id for j in p.joints] == [1, 2, 3, 4, 5, 6]
    assert p.bus.baud == 1_000_000 and p.bus.timeout == pytest.approx(0.2)
    # the catalogue's STS3215 is the dynamics' servo model too
    assert p.joints[0].servo_model.name == "STS3215" and p.joints[0].servo_model.voltage == 7.4
    s = p.joints[5].bus_servo
    assert s.calibrated and s.angle(s.tick(0.3)) == pytest.approx(0.3)


def test_a_dh_arm_takes_bus_servos_too() -> None:
    p = with_bus_servos(ArmParams.default(), ids=[11, 12, 13, 14, 15], model="STS3215-12V")
    assert p.bus_kind == "feetech" and [j.bus_servo.id for j in p.joints] == [11, 12, 13, 14, 15]
    for j in p.joints:
        s = j.bus_servo
        assert 0 <= s.min_tick <= s.tick(j.limits.lower) <= s.tick(j.limits.upper) <= s.max_tick <= 4095
    assert p.joints[0].servo_model.voltage == 12.0


def _with(old: str, new: str) -> str:
    text = so101_toml()
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("old", "new", "field", "message"),
    [
        (
            'bus = "feetech"\nid = 1\n',
            'bus = "dynamixel"\nid = 1\n',
            "servos.shoulder_pan.bus",
            "must be one of feetech",
        ),
        ("id = 2\n", "id = 254\n", "servos.shoulder_lift.id", r"expected an integer 0\.\.253, got 254"),
        ("id = 2\n", "id = -1\n", "servos.shoulder_lift.id", "got -1"),
        ("id = 3\n", "id = 2\n", "servos.elbow_flex.id", "ID 2 is also the ID of shoulder_lift"),
        ('id = 4\nmodel = "STS3215"\n', 'id = 4\nmodel = "MG996R"\n', "servos.wrist_flex.model", "a bus servo"),
        ('id = 4\nmodel = "STS3215"\n', "id = 4\n", "servos.wrist_flex.model", "missing"),
        ("id = 5\n", "id = 5\ndirection = 2\n", "servos.wrist_roll.direction", "must be 1 or -1"),
        ("id = 5\n", "id = 5\npin = 3\n", "servos.wrist_roll.pin", "unknown key for a bus servo"),
        ("[bus]\n", "[bus]\nport = 5\n", "bus.port", "expected a device path"),
        ("baud = 1000000\n", "baud = 0\n", "bus.baud", "expected an integer"),
        ("timeout_ms = 200\n", "timeout_ms = -1\n", "bus.timeout_ms", "expected a time in ms"),
    ],
)
def test_bad_fields_are_named(old: str, new: str, field: str, message: str) -> None:
    with pytest.raises(ParamsError, match=message) as exc:
        ArmParams.from_toml(_with(old, new))
    assert exc.value.field == field


def _servo_lines(text: str, joint: str, drop: tuple[str, ...] = (), add: str = "") -> str:
    """``text`` with the lines starting with ``drop`` taken out of ``[servos.<joint>]`` and ``add`` put in."""
    head, rest = text.split(f"[servos.{joint}]\n")
    body, sep, tail = rest.partition("\n[")
    lines = [ln for ln in body.split("\n") if not ln.startswith(drop)]
    return head + f"[servos.{joint}]\n" + add + "\n".join(lines) + sep + tail


def test_calibrated_ranges_are_checked() -> None:
    text = so101_toml()
    with pytest.raises(ParamsError, match="missing: min_tick is given, give both or neither") as exc:
        ArmParams.from_toml(_servo_lines(text, "shoulder_pan", drop=("max_tick",)))
    assert exc.value.field == "servos.shoulder_pan.max_tick"
    wide = _servo_lines(text, "shoulder_pan", drop=("min_tick", "max_tick"), add="min_tick = -100\nmax_tick = 4096\n")
    with pytest.raises(ParamsError, match="more than one turn"):
        ArmParams.from_toml(wide)
    # the joint limits must map inside the calibrated range
    over = text + "\n[limits.gripper]\nupper_deg = 120\n"
    with pytest.raises(ParamsError, match=r"the joint's upper limit 120 deg maps to tick .* outside the calibrated"):
        ArmParams.from_toml(over)
    assert math.isfinite(ArmParams.from_toml(text).upper[5])


def test_bus_and_pwm_servos_do_not_mix() -> None:
    pwm = "pin = 2\nangle_deg = [-10, 100]\npulse_us = [600, 2400]\n"
    text = _servo_lines(
        so101_toml(), "gripper", drop=("bus", "id", "model", "zero_tick", "min_tick", "max_tick"), add=pwm
    )
    with pytest.raises(ParamsError, match="bus servos and PWM servos .pin. cannot be mixed"):
        ArmParams.from_toml(text)
    half = so101_toml().split("[servos.gripper]")[0]
    with pytest.raises(ParamsError, match="missing: give a bus servo for every joint or for none") as exc:
        ArmParams.from_toml(half)
    assert exc.value.field == "servos.gripper"
