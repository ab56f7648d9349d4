"""The arm description: defaults, SI conversion, and errors that name the bad field."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import Arm, ArmParams, ParamsError
from arm5_pin.description.params import PULSE_RANGE_US

DEFAULT_TOML = (Path(__file__).parents[2] / "src/arm5_pin/data/arm5.toml").read_text()


def test_default_is_table_1_in_si() -> None:
    p = ArmParams.default()
    # Table 1: a (mm), alpha (deg), d (mm)
    table = [(0, 90, 105), (105, 0, 0), (100, 0, 0), (0, 90, 0), (0, 0, 150)]
    for row, (a, alpha, d) in zip(p.dh_table, table, strict=True):
        assert row[0] == pytest.approx(a / 1000, abs=1e-15)
        assert row[1] == pytest.approx(math.radians(alpha), abs=1e-15)
        assert row[2] == pytest.approx(d / 1000, abs=1e-15)
        assert row[3] == 0.0
    np.testing.assert_allclose(np.degrees(p.lower), [0, 0, -90, -90, 0])
    np.testing.assert_allclose(np.degrees(p.upper), [180, 180, 90, 90, 180])
    np.testing.assert_allclose(p.velocity_limit, 6.0)
    assert p.joint_names == [f"joint{i}" for i in range(1, 6)]
    assert p.controller.baud == 115200 and p.controller.watchdog_action == "hold"
    assert p.reach == pytest.approx(0.46)


def test_servo_calibration_maps_limits_to_pulses() -> None:
    p = ArmParams.default()
    for j in p.joints:
        lo, hi = j.servo.pulse_at(j.limits.lower), j.servo.pulse_at(j.limits.upper)
        assert lo == pytest.approx(500.0) and hi == pytest.approx(2500.0)
        assert j.servo.angle_at(1500.0) == pytest.approx(0.5 * (j.limits.lower + j.limits.upper))
    assert sorted(j.servo.pin for j in p.joints) == [2, 3, 5, 6, 7]


def _edit(old: str, new: str, count: int = 1) -> str:
    assert old in DEFAULT_TOML, old
    return DEFAULT_TOML.replace(old, new, count)


BAD_FILES = [
    # (description, edited TOML, field named in the error, words in the message)
    ("missing field", _edit("d_m = 0.105\n", ""), "joints[0].d_m", "missing"),
    ("wrong type", _edit("a_m = 0.105", 'a_m = "0.105"'), "joints[1].a_m", "expected a number"),
    ("NaN", _edit("alpha_deg = 0.0", "alpha_deg = nan"), "joints[1].alpha_deg", "finite"),
    ("infinite", _edit("upper_deg = 90.0", "upper_deg = inf"), "joints[2].upper_deg", "finite"),
    (
        "lower above upper",
        _edit("lower_deg = -90.0\nupper_deg = 90.0", "lower_deg = 95.0\nupper_deg = 90.0"),
        "joints[2].lower_deg",
        "above",
    ),
    ("unknown key", _edit("effort_nm = 1.5", "effort_nm = 1.5\nmass_kg = 2.0"), "joints[0].mass_kg", "unknown key"),
    ("unknown top-level key", "colour = 'red'\n" + DEFAULT_TOML, "colour", "unknown key"),
    ("zero velocity limit", _edit("velocity_rad_s = 6.0", "velocity_rad_s = 0.0"), "joints[0].velocity_rad_s", "> 0"),
    ("bool for a number", _edit("d_m = 0.105", "d_m = true"), "joints[0].d_m", "expected a number"),
    ("pin without PWM", _edit("pin = 2 ", "pin = 4 "), "joints[0].servo.pin", "timer PWM pins"),
    ("pin used twice", _edit("pin = 3 ", "pin = 2 "), "joints[1].servo.pin", "also used"),
    ("duplicate joint name", _edit('name = "joint2"', 'name = "joint1"'), "joints[1].name", "also the name"),
    (
        "pulse outside the servo range",
        _edit("pulse_us = [500.0, 2500.0] #", "pulse_us = [100.0, 2500.0] #"),
        "joints[0].servo.pulse_us[0]",
        "outside the servo range",
    ),
    (
        "calibration list of one",
        _edit("angle_deg = [0.0, 180.0] #", "angle_deg = [0.0] #"),
        "joints[0].servo.angle_deg",
        "two or more numbers",
    ),
    (
        "bad watchdog action",
        _edit('watchdog_action = "hold"', 'watchdog_action = "explode"'),
        "controller.watchdog_action",
        "hold, release",
    ),
    ("negative baud", _edit("baud = 115200", "baud = -1"), "controller.baud", "positive integer"),
    ("no joints", "joints = []\n" + DEFAULT_TOML.split("[[joints]]")[0], "joints", "at least one"),
    ("missing arm table", DEFAULT_TOML.replace('[arm]\nname = "arm5"\n', ""), "arm", "missing"),
    ("not TOML", DEFAULT_TOML + "\n[[joints]\n", "<file>", "not valid TOML"),
]


@pytest.mark.parametrize(("what", "text", "field", "words"), BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_description_names_the_field(what: str, text: str, field: str, words: str) -> None:
    with pytest.raises(ParamsError) as info:
        ArmParams.from_toml(text, source="my_arm.toml")
    assert info.value.field == field
    message = str(info.value)
    assert message.startswith(f"my_arm.toml: {field}: "), message
    assert words in message
    assert isinstance(info.value, ValueError)


def test_calibration_that_maps_a_limit_outside_the_servo_range() -> None:
    text = _edit("angle_deg = [0.0, 180.0] # two", "angle_deg = [0.0, 90.0] # two")
    with pytest.raises(ParamsError, match=re.escape("joints[0].servo.pulse_us: the joint limit upper_deg")) as info:
        ArmParams.from_toml(text)
    assert f"{PULSE_RANGE_US[1]:g}" in str(info.value)


def test_load_missing_file_names_it(tmp_path: Path) -> None:
    with pytest.raises(ParamsError, match="nope.toml: <file>: cannot read"):
        ArmParams.load(tmp_path / "nope.toml")


def test_user_file_with_another_chain(tmp_path: Path) -> None:
    """Any serial chain of revolute DH joints: here a 3-joint arm with a theta offset."""
    text = "\n".join(
        [
            '[arm]\nname = "planar3"',
            *(
                f"""
[[joints]]
name = "j{i}"
a_m = {0.2 - 0.05 * i}
alpha_deg = {90.0 if i == 0 else 0.0}
d_m = {0.1 if i == 0 else 0.0}
theta_offset_deg = {30.0 if i == 1 else 0.0}
lower_deg = -120.0
upper_deg = 120.0
velocity_rad_s = 3.0
[joints.servo]
pin = {(2, 3, 5)[i]}
angle_deg = [-120.0, 120.0]
pulse_us = [2500.0, 500.0]
"""
                for i in range(3)
            ),
        ]
    )
    path = tmp_path / "planar3.toml"
    path.write_text(text)
    p = ArmParams.load(path)
    assert p.n_joints == 3 and p.source == str(path)
    assert p.joints[0].servo.us_per_rad < 0  # reversed servo
    assert p.joints[1].dh.theta_offset == pytest.approx(math.radians(30))
    arm = Arm(p)
    assert arm.nq == 3
    assert arm.fk(np.zeros(3)).shape == (4, 4)


def test_the_readmes_urdf_description_example_parses() -> None:
    import sysconfig

    readme = (Path(__file__).parents[2] / "README.md").read_text()
    block = re.search(r"```toml\n(.*?)```", readme, flags=re.S)
    assert block is not None
    so100 = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
    so100 = so100 / "so_arm_description/urdf/so100.urdf"
    text = block.group(1).replace('file = "so100.urdf"', f'file = "{so100.name}"')
    p = ArmParams.from_toml(text, source=str(so100.with_name("my_so100.toml")))
    assert p.name == "my_so100" and p.tip_frame == "gripper" and p.tool_frame == "tcp"
    assert p.urdf is not None and p.urdf.locked == {"gripper": 0.0}
    assert p.joints[0].limits.velocity == 2.5 and math.degrees(p.joints[0].limits.upper) == pytest.approx(90.0)
    assert p.tool.approach_axis == (0.0, 0.0, 1.0) and not p.has_servos and not p.has_dh
    servos = "".join(
        f"[servos.{j.name}]\npin = {pin}\n"
        f"angle_deg = [{math.degrees(j.limits.lower)}, {math.degrees(j.limits.upper)}]\n"
        "pulse_us = [500.0, 2500.0]\n"
        for j, pin in zip(p.joints, (2, 3, 5, 6, 7), strict=True)
    )
    q = ArmParams.from_toml(text + servos, source=str(so100.with_name("my_so100.toml")))
    assert q.has_servos and q.joints[1].servo.pin == 3
    q.require_servos()


def test_dh_description_without_servos_is_pure_kinematics() -> None:
    text = re.sub(r"\[joints\.servo\]\npin = \d+[^\n]*\nangle_deg = [^\n]*\npulse_us = [^\n]*\n", "", DEFAULT_TOML)
    assert "[joints.servo]" not in text
    p = ArmParams.from_toml(text)
    assert not p.has_servos and p.has_dh
    arm = Arm(p)
    np.testing.assert_allclose(arm.fk(arm.neutral()), Arm.default().fk(arm.neutral()), atol=1e-15)
    with pytest.raises(ParamsError, match=r"joint1.servo: missing: the bridge and the firmware need"):
        p.require_servos()
    with pytest.raises(ParamsError, match=r"joint2.servo: missing"):
        _ = p.joints[1].servo.us_per_rad
    one = DEFAULT_TOML.replace("[joints.servo]\npin = 3 ", "[joints.nothing]\npin = 3 ", 1)
    with pytest.raises(ParamsError):
        ArmParams.from_toml(one)
    partial = re.sub(r"\[joints\.servo\]\npin = 7[^\n]*\nangle_deg = [^\n]*\npulse_us = [^\n]*\n", "", DEFAULT_TOML)
    with pytest.raises(
        ParamsError, match=r"joint5.servo: missing: give a servo calibration for every joint or for none"
    ):
        ArmParams.from_toml(partial)
    with pytest.raises(ParamsError, match=r"give either \[\[joints\]\] DH rows or a \[urdf\] section, not both"):
        ArmParams.from_toml(DEFAULT_TOML + '\n[urdf]\nfile = "x.urdf"\n')
    with pytest.raises(ParamsError, match=r"limits.joint9: no joint named 'joint9'"):
        ArmParams.from_toml(DEFAULT_TOML + "\n[limits.joint9]\nlower_deg = 0.0\n")
    with pytest.raises(ParamsError, match=r"tool.approach_axis: must be a nonzero vector"):
        ArmParams.from_toml(DEFAULT_TOML + "\n[tool]\napproach_axis = [0.0, 0.0, 0.0]\n")


THREE_POINTS = _edit(
    "angle_deg = [0.0, 180.0] # two calibration points: these joint angles ...\npulse_us = [500.0, 2500.0]",
    "angle_deg = [0.0, 90.0, 180.0] # calibration points: these joint angles ...\npulse_us = [500.0, 1400.0, 2500.0]",
)


def test_three_point_servo_calibration_is_piecewise_linear() -> None:
    s = ArmParams.from_toml(THREE_POINTS).joints[0].servo
    assert s.angle == pytest.approx(np.radians([0.0, 90.0, 180.0]), abs=0) and s.pulse_us == (500.0, 1400.0, 2500.0)
    assert s.pulse_at(math.radians(45)) == pytest.approx(950.0)
    assert s.pulse_at(math.radians(135)) == pytest.approx(1950.0)
    assert s.angle_at(1400.0) == math.radians(90) and s.angle_at(1950.0) == pytest.approx(math.radians(135))
    assert s.us_per_rad == pytest.approx(2000.0 / math.pi)  # the line through the outermost points
    assert s.max_us_per_rad == pytest.approx(1100.0 / (math.pi / 2))


def test_descending_calibration_angles_are_sorted() -> None:
    text = _edit("angle_deg = [0.0, 180.0] #", "angle_deg = [180.0, 0.0] #")
    s = ArmParams.from_toml(text).joints[0].servo
    assert s.angle == (0.0, math.pi) and s.pulse_us == (2500.0, 500.0) and s.us_per_rad < 0


@pytest.mark.parametrize(
    ("angles", "pulses", "field", "words"),
    [
        ("[0.0, 90.0, 180.0]", "[500.0, 1600.0, 1500.0]", "joints[0].servo.pulse_us", "not monotonic"),
        ("[0.0, 120.0, 90.0]", "[500.0, 1400.0, 2500.0]", "joints[0].servo.angle_deg", "strictly ascending"),
        ("[0.0, 90.0, 180.0]", "[500.0, 2500.0]", "joints[0].servo.pulse_us", "one pulse per angle"),
        ("[0.0, 90.0, 180.0]", "[500.0, 1400.0, 3000.0]", "joints[0].servo.pulse_us[2]", "outside the servo range"),
    ],
)
def test_bad_calibration_point_lists_name_the_field(angles: str, pulses: str, field: str, words: str) -> None:
    text = _edit(
        "angle_deg = [0.0, 180.0] # two calibration points: these joint angles ...\npulse_us = [500.0, 2500.0]",
        f"angle_deg = {angles}\npulse_us = {pulses}",
    )
    with pytest.raises(ParamsError) as info:
        ArmParams.from_toml(text, source="my_arm.toml")
    assert info.value.field == field and words in str(info.value)
