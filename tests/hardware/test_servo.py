"""Joint angle <-> pulse width: calibration, sign, range checks, and the firmware header."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from arm5_pin.description.params import ArmParams
from arm5_pin.hardware.firmware_config import firmware_config_header, joint_configs
from arm5_pin.hardware.servo import ServoMap, ServoRangeError

ROOT = Path(__file__).resolve().parents[2]
TOML = (ROOT / "src/arm5_pin/data/arm5.toml").read_text()


def test_default_calibration_points() -> None:
    m = ServoMap.default()
    q = np.radians([0.0, 180.0, -90.0, 90.0, 45.0])
    assert m.pulse_us(q) == pytest.approx([500.0, 2500.0, 500.0, 2500.0, 1000.0])
    assert m.ticks(q).tolist() == [1000, 5000, 1000, 5000, 2000]


def test_batched_round_trip(arm, rng) -> None:
    m = ServoMap(arm.params)
    q = arm.random_configuration(50, rng)
    p = m.pulse_us(q)
    assert p.shape == (50, 5)
    assert m.angle(p) == pytest.approx(q, abs=1e-12)


def test_reversed_servo_and_offset() -> None:
    text = TOML.replace("pulse_us = [500.0, 2500.0] # ... give", "pulse_us = [2400.0, 600.0] # ... give")
    m = ServoMap(ArmParams.from_toml(text))
    assert m.slope[0] < 0
    assert m.pulse_us(np.radians([0.0, 90, 0, 0, 90]))[0] == pytest.approx(2400.0)
    assert m.pulse_us(np.radians([180.0, 90, 0, 0, 90]))[0] == pytest.approx(600.0)
    assert (m.min_us[0], m.max_us[0]) == (600.0, 2400.0)


@pytest.mark.parametrize(
    "bad, joint",
    [
        ([-0.01, 1, 0, 0, 1], "joint1"),
        ([1, 1, 0, 0, 3.2], "joint5"),
        ([1, 1, math.nan, 0, 1], "joint3"),
        ([1, 1, 0, math.inf, 1], "joint4"),
    ],
)
def test_refuses_outside_range(bad, joint) -> None:
    m = ServoMap.default()
    with pytest.raises(ServoRangeError, match=joint) as info:
        m.ticks(bad)
    assert info.value.joint == joint
    assert isinstance(info.value, ValueError)


def test_refuses_bad_shape_and_pulse() -> None:
    m = ServoMap.default()
    with pytest.raises(ServoRangeError, match="shape"):
        m.pulse_us([0.0, 1.0])
    with pytest.raises(ServoRangeError, match="pulse range"):
        m.angle([1500, 1500, 1500, 1500, 2600])


def test_pulse_range_is_rounded_inward() -> None:
    text = TOML.replace("upper_deg = 180.0", "upper_deg = 100.1", 1)  # joint1
    p = ArmParams.from_toml(text)
    cfg = joint_configs(p)[0]
    top = p.joints[0].servo.pulse_at(p.joints[0].limits.upper)  # 1612.2 us
    assert cfg.max_ticks / 2 <= top < cfg.max_ticks / 2 + 0.5
    assert ServoMap(p).pulse_us(p.upper)[0] <= top


def test_committed_header_is_up_to_date() -> None:
    header = ROOT / "firmware/arm5_servo/arm5_config.h"
    fresh = firmware_config_header(ArmParams.load(ROOT / "src/arm5_pin/data/arm5.toml"))
    assert header.read_text() == fresh, "run: arm5 firmware-config -o firmware/arm5_servo/arm5_config.h"


def test_header_follows_the_description() -> None:
    text = TOML.replace('watchdog_action = "hold"', 'watchdog_action = "release"')
    text = text.replace("baud = 115200", "baud = 57600")
    h = firmware_config_header(ArmParams.from_toml(text))
    assert "#define ARM5_WATCHDOG_RELEASE 1" in h and "#define ARM5_BAUD 57600UL" in h
    assert "{2, 3, 'B', 1000u, 5000u," in h


def _three_point_map(pulses: str = "[500.0, 1400.0, 2500.0]") -> ServoMap:
    text = TOML.replace(
        "angle_deg = [0.0, 180.0] # two calibration points: these joint angles ...\npulse_us = [500.0, 2500.0]",
        f"angle_deg = [0.0, 90.0, 180.0]\npulse_us = {pulses}",
        1,
    )
    return ServoMap(ArmParams.from_toml(text))


@pytest.mark.parametrize("pulses", ["[500.0, 1400.0, 2500.0]", "[2400.0, 1600.0, 600.0]"])
def test_piecewise_map_is_exact_at_and_between_the_points(pulses: str) -> None:
    m = _three_point_map(pulses)
    p_pts = [float(x) for x in pulses.strip("[]").split(",")]
    rest = np.radians([90.0, 0.0, 0.0, 90.0])
    for deg, want in zip((0.0, 90.0, 180.0), p_pts, strict=True):
        q = np.concatenate([[math.radians(deg)], rest])
        assert m.pulse_us(q)[0] == want  # exact at the points
        assert m.angle(m.pulse_us(q))[0] == math.radians(deg)
    # between the points: on the segment's line, and the inverse brings the angle back
    q = np.column_stack([np.radians(np.linspace(0.0, 180.0, 181)), np.tile(rest, (181, 1))])
    p = m.pulse_us(q)[:, 0]
    seg = np.where(q[:, 0] <= math.pi / 2, 0, 1)
    lo, hi = np.array(p_pts)[seg], np.array(p_pts)[seg + 1]
    t = (q[:, 0] - seg * math.pi / 2) / (math.pi / 2)
    assert p == pytest.approx(lo + t * (hi - lo), abs=1e-9)
    assert m.angle(m.pulse_us(q)) == pytest.approx(q, abs=1e-12)
    assert np.all(np.diff(p) > 0) if p_pts[0] < p_pts[-1] else np.all(np.diff(p) < 0)
    # the ranges are checked as before
    assert (m.min_us[0], m.max_us[0]) == (min(p_pts), max(p_pts))
    with pytest.raises(ServoRangeError, match="joint1"):
        m.pulse_us(np.concatenate([[math.radians(181.0)], rest]))
    with pytest.raises(ServoRangeError, match="outside the pulse range"):
        m.angle([max(p_pts) + 1.0, 1500.0, 1500.0, 1500.0, 1500.0])


@pytest.mark.parametrize("pulses", ["[500.0, 1400.0, 2500.0]", "[2400.0, 1600.0, 600.0]"])
def test_the_description_and_the_bridge_map_angles_to_pulses_alike(pulses: str) -> None:
    # one map: the description's scalar calibration and the bridge's batched map agree to the bit
    m = _three_point_map(pulses)
    cal = m.params.joints[0].servo
    rng = np.random.default_rng(5)
    q = np.column_stack([rng.uniform(m.lower[0], m.upper[0], 200), np.tile(np.radians([90.0, 0, 0, 90.0]), (200, 1))])
    p = m.pulse_us(q)[:, 0]
    assert [cal.pulse_at(float(x)) for x in q[:, 0]] == p.tolist()
    assert [cal.angle_at(float(x)) for x in p] == m.angle(m.pulse_us(q))[:, 0].tolist()


def test_header_of_a_piecewise_calibration() -> None:
    m = _three_point_map()
    text = firmware_config_header(m.params)
    cfg = joint_configs(m.params)[0]
    assert (cfg.min_ticks, cfg.max_ticks) == (1000, 5000)
    # the speed limit follows the steepest segment (1100 us over 90 deg), so no move within the
    # joint's velocity limit is slowed by the board
    assert cfg.max_speed == math.floor(6.0 * 1100.0 / (math.pi / 2) * 2)
    assert "piecewise calibration (mapped on the host): 0 deg 500 us, 90 deg 1400 us, 180 deg 2500 us" in text
    assert "piecewise" not in firmware_config_header(ArmParams.default())


@pytest.mark.firmware
@pytest.mark.xdist_group("firmware-tree")  # the tree's firmware/build/core: one process at a time
def test_firmware_builds_with_a_piecewise_calibration_header(tmp_path) -> None:
    import subprocess

    header = tmp_path / "arm5_config.h"
    header.write_text(firmware_config_header(_three_point_map().params))
    proc = subprocess.run(
        ["make", "-s", "-C", str(ROOT / "firmware"), "firmware", f"CONFIG={header}", f"BUILD={tmp_path / 'build'}"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (tmp_path / "build/arm5_servo.hex").read_text().startswith(":")
