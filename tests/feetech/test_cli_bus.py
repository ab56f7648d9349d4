"""``arm5 bus scan / set-id / calibrate / verify`` on a loopback bus, and the driver on what
calibration wrote."""

from __future__ import annotations

import math
import threading
import time
import tomllib

import numpy as np
import pytest
from feetech_loopback import LoopbackBus, LoopServo, so101_servos, so101_toml

from arm5_pin.cli import main
from arm5_pin.description import ArmParams
from arm5_pin.hardware.feetech.driver import FeetechDriver
from arm5_pin.hardware.feetech.protocol import STS3215, Instruction

TPR = 4096 / (2 * math.pi)  # ticks per rad


def test_scan_lists_servos_and_names_missing_and_duplicated_ids(tmp_path, capsys) -> None:
    servos = so101_servos(5) + [LoopServo(3)]
    desc = tmp_path / "so101.toml"
    desc.write_text(so101_toml(calibrated=False))
    with LoopbackBus(servos) as bus:
        code = main(["bus", "scan", "--port", bus.port, "--ids", "0-8", "--arm", str(desc)])
    out = capsys.readouterr().out
    assert code == 1
    assert "5 servo(s)" in out
    assert "   3  more than one servo answers this ID" in out
    assert "   1    777" in out and "shoulder_pan" in out
    assert "missing: gripper (ID 6) does not answer" in out


def test_set_id_refuses_two_servos_and_sets_one(capsys) -> None:
    with LoopbackBus([LoopServo(1), LoopServo(2)]) as bus:
        assert main(["bus", "set-id", "7", "--port", bus.port, "--ids", "0-10"]) == 2
        assert "more than one servo answers (ID 1, ID 2)" in capsys.readouterr().err
        assert [s.id for s in bus.servos] == [1, 2]
    with LoopbackBus([LoopServo(1)]) as bus:
        assert main(["bus", "set-id", "254", "--port", bus.port]) == 2
        assert "NEW_ID: a servo ID is 0..253, got 254" in capsys.readouterr().err
        assert main(["bus", "set-id", "7", "--port", bus.port, "--ids", "0-10"]) == 0
        assert "ID 1 -> 7 (model number 777: STS3215" in capsys.readouterr().out
        assert bus.servos[0].id == 7 and bus.servos[0].get("lock") == 1


def _sweep(bus: LoopbackBus, ranges: dict[int, tuple[float, float, float]], seconds: float) -> threading.Thread:
    """Move the servos by hand once the zero pose is recorded: each from its zero down to its low
    end, up to its high end and back, holding each end a moment (raw ticks)."""

    def run() -> None:
        reg = STS3215["present_position"].address
        while not any(p.instruction == Instruction.SYNC_READ and p.params[0] == reg for p in bus.received):
            time.sleep(0.005)
        t0 = time.monotonic()
        while (t := time.monotonic() - t0) < seconds:
            s = min(1.0, t / (0.8 * seconds))
            for k, (zero, lo, hi) in ranges.items():
                # zero -> lo (held a moment) -> hi (held) -> zero, piecewise linear in s
                pts = [(0.0, zero), (0.2, lo), (0.35, lo), (0.65, hi), (0.8, hi), (1.0, zero)]
                for (a, x), (b, y) in zip(pts, pts[1:], strict=False):
                    if a <= s <= b:
                        bus.servos[k].raw = x + (y - x) * (s - a) / (b - a)
            time.sleep(0.005)

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


def test_calibrate_writes_offsets_that_fit_and_is_found_again(tmp_path, capsys) -> None:
    desc = tmp_path / "so101.toml"
    text = so101_toml(calibrated=False).replace("[servos.gripper]\n", "[servos.gripper]\n# the jaw: closed at zero\n")
    desc.write_text(
        text.replace(
            'model = "STS3215"\nzero_tick = 2048\n\n[servos.gripper]',
            'model = "STS3215"  # wrist roll\nzero_tick = 2048\n\n[servos.gripper]',
        )
    )
    servos = so101_servos(6)
    # where each joint's zero pose sits on its shaft (raw ticks), and how far it moves each way
    servos[0].set("homing_offset", 1500)  # an earlier calibration left an offset
    raw = {
        0: (3500.0, 3500 - 1200, 3500 + 1200),
        1: (2048.0, 2048 - 1100, 2048 + 1100),
        2: (1000.0, 1000 - 900, 1000 + 1050),
        3: (2048.0, 1000.0, 3000.0),
        4: (3900.0, 3900 - 1700, 3900 + 1750),  # wrist roll: its range runs through 4095 -> 0
        5: (500.0, 500 - 100, 500 + 1100),
    }  # the gripper: closed at zero, opens one way
    for k, (zero, _, _) in raw.items():
        servos[k].raw = zero
    keys = tmp_path / "keys.txt"
    keys.write_text("\n")
    with LoopbackBus(servos) as bus:
        mover = _sweep(bus, raw, 1.5)
        code = main(["bus", "calibrate", "--arm", str(desc), "--port", bus.port, "--keys", str(keys), "--seconds", "2"])
        mover.join()
        out = capsys.readouterr().out
        assert code == 0, out
        doc = tomllib.loads(desc.read_text())
        assert "# wrist roll" in desc.read_text() and "# the jaw: closed at zero" in desc.read_text()
        for k, name in enumerate(
            ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll", "gripper")
        ):
            s = doc["servos"][name]
            assert -2047 <= s["homing_offset"] <= 2047
            assert 0 <= s["min_tick"] < s["max_tick"] <= 4095  # position + offset inside 0..4095
            assert bus.servos[k].get("homing_offset") == s["homing_offset"]  # in the EEPROM
            assert bus.servos[k].get("min_angle_limit") == s["min_tick"]
            assert bus.servos[k].get("max_angle_limit") == s["max_tick"]
            assert bus.servos[k].get("lock") == 1
            zero, lo, hi = raw[k]
            # the zero pose reads as the joint's zero angle now
            assert s["zero_tick"] == pytest.approx((zero - s["homing_offset"]) % 4096, abs=1)
            assert s["max_tick"] - s["min_tick"] == pytest.approx(hi - lo - 2 * 2 * TPR * math.pi / 180, abs=8)
        lim = doc["limits"]["gripper"]
        assert lim["lower_deg"] == pytest.approx(-math.degrees(100 / TPR) + 2, abs=0.5)  # asymmetric
        assert lim["upper_deg"] == pytest.approx(math.degrees(1100 / TPR) - 2, abs=1.0)
        # found again on the next run, not redone
        n = len(bus.received)
        assert main(["bus", "calibrate", "--arm", str(desc), "--port", bus.port, "--keys", str(keys)]) == 0
        assert "calibrated already and the servos hold it: nothing redone" in capsys.readouterr().out
        assert not [p for p in bus.received[n:] if p.instruction in (Instruction.WRITE, Instruction.SYNC_WRITE)]
        # verify: at the zero pose every joint reads its zero angle
        assert main(["bus", "verify", "--arm", str(desc), "--port", bus.port]) == 0
        out = capsys.readouterr().out
        assert out.count("  0.0") + out.count(" -0.0") >= 6, out
        # the driver moves the calibrated arm
        with FeetechDriver(bus.port, ArmParams.load(desc)) as arm:
            np.testing.assert_allclose(arm.last_pose(), 0.0, atol=1.5 / TPR)
            arm.enable()
            q = np.array([0.5, -0.4, 0.3, 0.2, -2.0, 1.0])
            arm.move_to(q, 0.3)
            np.testing.assert_allclose(arm.wait_settled(timeout=20).q_measured, q, atol=2 / TPR)
            # wrist roll at -2 rad: its shaft is past the seam, at raw 3900 - 2 rad
            assert bus.servos[4].raw % 4096 == pytest.approx((3900 - 2.0 * TPR) % 4096, abs=2)


def test_calibrate_refuses_a_joint_that_did_not_move(tmp_path, capsys) -> None:
    desc = tmp_path / "so101.toml"
    desc.write_text(so101_toml(calibrated=False))
    before = desc.read_text()
    keys = tmp_path / "keys.txt"
    keys.write_text("\n")
    with LoopbackBus(so101_servos(6)) as bus:
        code = main(
            ["bus", "calibrate", "--arm", str(desc), "--port", bus.port, "--keys", str(keys), "--seconds", "0.2"]
        )
        assert code == 2
        assert "shoulder_pan: moved only 0 ticks" in capsys.readouterr().err
        assert all(s.get("homing_offset") == 0 for s in bus.servos)
    assert desc.read_text() == before


def test_calibrate_host_only_keeps_the_eeprom(tmp_path, capsys) -> None:
    desc = tmp_path / "so101.toml"
    desc.write_text(so101_toml(calibrated=False))
    keys = tmp_path / "keys.txt"
    keys.write_text("\n")
    servos = so101_servos(6)
    for s in servos:
        s.set("homing_offset", -300)
    raw = {k: (2048.0, 900.0, 3200.0) for k in range(6)}
    raw[5] = (2048.0, 2000.0, 3000.0)
    with LoopbackBus(servos) as bus:
        mover = _sweep(bus, raw, 1.0)
        code = main(
            [
                "bus",
                "calibrate",
                "--arm",
                str(desc),
                "--port",
                bus.port,
                "--keys",
                str(keys),
                "--seconds",
                "1.4",
                "--host-only",
            ]
        )
        mover.join()
        assert code == 0, capsys.readouterr()
        assert all(s.get("homing_offset") == -300 for s in bus.servos)
        assert all(s.get("min_angle_limit") == 0 for s in bus.servos)
    doc = tomllib.loads(desc.read_text())
    assert doc["servos"]["elbow_flex"]["homing_offset"] == -300
    assert doc["servos"]["elbow_flex"]["zero_tick"] == pytest.approx(2348, abs=1)


def test_the_bus_commands_on_port_sim(tmp_path, capsys) -> None:
    desc = tmp_path / "so101.toml"
    desc.write_text(so101_toml(calibrated=False))
    assert main(["bus", "scan", "--arm", str(desc), "--port", "sim", "--ids", "0-8"]) == 0
    assert "6 servo(s)" in capsys.readouterr().out
    assert main(["bus", "set-id", "3", "--port", "sim", "--ids", "0-4"]) == 0
    assert "ID 1 -> 3" in capsys.readouterr().out
    assert main(["bus", "calibrate", "--arm", str(desc), "--port", "sim", "--zero-pose", *"0 0 0 0 0 10".split()]) == 2
    assert "--zero-pose: the emulated arm (--port sim) starts in the URDF's zero pose" in capsys.readouterr().err
    assert main(["bus", "calibrate", "--arm", str(desc), "--port", "sim"]) == 0
    out = capsys.readouterr().out
    assert "the emulated bus's hand moves every joint" in out and "wrote " in out
    params = ArmParams.load(desc)
    assert all(j.bus_servo.calibrated for j in params.joints)
    urdf = ArmParams.from_toml(so101_toml(calibrated=False))
    # the hand went to the URDF's limits: the calibrated limits are those less the 2 deg margin
    np.testing.assert_allclose(params.lower, urdf.lower + math.radians(2), atol=math.radians(0.5))
    np.testing.assert_allclose(params.upper, urdf.upper - math.radians(2), atol=math.radians(0.5))
    assert main(["bus", "verify", "--arm", str(desc), "--port", "sim"]) == 0
    assert main(["send", "--arm", str(desc), "--port", "sim", "--deg", "10", "0", "0", "0", "0", "0"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith("measured 10.0 0.0 0.0")
