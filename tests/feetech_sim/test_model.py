"""The servos' behaviour through the Python API, on a manual clock (exact board time)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.exceptions import InputError
from arm5_pin.hardware.feetech_sim import BusError, ErrorBit, FeetechBus
from arm5_pin.hardware.feetech_sim.packets import Instruction, PacketParser, instruction_packet


def _write(bus: FeetechBus, servo_id: int, address: int, *data: int) -> bytes:
    return bus.feed(instruction_packet(servo_id, Instruction.WRITE, bytes([address, *data])))


def _goal(bus: FeetechBus, servo_id: int, steps: int) -> None:
    _write(bus, servo_id, 42, steps & 0xFF, steps >> 8)


def _status(answer: bytes) -> list:
    return [(p.id, p.instruction, p.params) for p in PacketParser().feed(answer)]


def test_goal_speed_sets_the_travel_time() -> None:
    bus = FeetechBus(1, rate=None)
    _write(bus, 1, 46, 500 & 0xFF, 500 >> 8)  # 500 steps/s
    _write(bus, 1, 40, 1)
    _goal(bus, 1, 3048)  # 1000 steps away
    bus.advance(1.0)
    assert bus.servos[0].present_position() == pytest.approx(2548, abs=2)
    assert bus.servos[0].get("present_speed") == 500
    assert bus.wait_until(lambda: not bus.servos[0].moving(), timeout=3.0)
    assert 2.0 < bus.board_time() < 2.3  # the last steps: the first-order lag
    assert bus.servos[0].present_position() == 3048


def test_the_highest_speed_is_the_no_load_speed_at_the_supply_voltage() -> None:
    bus = FeetechBus(1, rate=None)
    _write(bus, 1, 40, 1)
    _goal(bus, 1, 4000)
    bus.advance(0.1)
    rated = (math.pi / 3 / 0.222) * 4096 / (2 * math.pi)  # 0.222 s per 60 deg at 7.4 V
    assert bus.servos[0].get("present_speed") == pytest.approx(rated, rel=0.01)
    bus.set_voltage(3.7)
    bus.advance(0.1)
    assert bus.servos[0].get("present_speed") == pytest.approx(rated / 2, rel=0.01)


def test_acceleration_ramps_the_speed() -> None:
    bus = FeetechBus(1, rate=None)
    _write(bus, 1, 41, 10)  # 1000 steps/s^2
    _write(bus, 1, 40, 1)
    _goal(bus, 1, 4000)
    bus.advance(0.5)
    assert bus.servos[0].velocity == pytest.approx(500.0, rel=0.02)
    assert bus.servos[0].present_position() == pytest.approx(2048 + 125, abs=3)


def test_goal_time_sets_the_speed_when_the_goal_speed_is_0() -> None:
    bus = FeetechBus(1, rate=None)
    _write(bus, 1, 40, 1)
    _write(bus, 1, 44, 0xE8, 0x03)  # 1000 ms
    _goal(bus, 1, 2448)
    bus.advance(0.5)
    assert bus.servos[0].present_position() == pytest.approx(2248, abs=3)


def test_enabling_the_torque_drives_to_the_goal_register() -> None:
    bus = FeetechBus(1, rate=None)
    _goal(bus, 1, 1000)  # a stale goal, torque off
    bus.advance(0.5)
    assert bus.servos[0].present_position() == 2048
    _write(bus, 1, 40, 1)
    bus.advance(1.0)
    assert bus.servos[0].present_position() == 1000


def test_the_power_up_goal_is_the_present_position() -> None:
    bus = FeetechBus(2, rate=None, initial=[0.3, -0.2])
    for s in bus.servos:
        assert s.get("goal_position") == s.present_position()
        _write(bus, s.id, 40, 1)
    bus.advance(1.0)
    assert [s.present_position() for s in bus.servos] == [
        round(2048 + 0.3 * 4096 / (2 * math.pi)),
        round(2048 - 0.2 * 4096 / (2 * math.pi)),
    ]


def test_gravity_load_of_the_arm() -> None:
    arm = Arm.default()
    q = np.array([0.0, 0.6, 0.0, 0.0, 0.0])
    bus = FeetechBus(arm, rate=None, initial=q)
    g = arm.gravity_torque(q)
    assert abs(g[1]) > 0.05  # the shoulder holds the arm
    for k, s in enumerate(bus.servos):
        assert s.load_torque == pytest.approx(g[k])
    assert bus.servos[1].get("present_load") == 0  # torque off: no load reported
    _write(bus, 2, 40, 1)
    load = bus.servos[1].get("present_load")
    assert load == round(1000 * g[1] / bus.servos[1].spec.stall_torque)
    assert np.sign(load) == np.sign(g[1])
    assert bus.servos[1].get("present_current") > bus.servos[0].get("present_current")


def test_gravity_follows_the_mounting_direction() -> None:
    arm = Arm.default()
    q = np.array([0.0, 0.6, 0.0, 0.0, 0.0])
    bus = FeetechBus(arm, rate=None, initial=q, mounting=[(2048, 1), (1000, -1), (2048, 1), (2048, 1), (2048, 1)])
    assert bus.servos[1].position == pytest.approx(1000 - 0.6 * 4096 / (2 * math.pi))
    np.testing.assert_allclose(bus.joint_positions(), q, atol=1e-12)
    assert bus.servos[1].load_torque == pytest.approx(-arm.gravity_torque(q)[1])


def test_a_load_above_the_torque_limit_trips_the_overload_protection() -> None:
    arm = Arm.default()
    q = np.array([0.0, 1.2, 0.0, 0.0, 0.0])
    bus = FeetechBus(arm, rate=None, initial=q)
    needed = abs(arm.gravity_torque(q)[1]) / bus.servos[1].spec.stall_torque
    limit = int(needed * 1000 * 0.5)  # half of what the pose needs
    _write(bus, 2, 48, limit & 0xFF, limit >> 8)
    _write(bus, 2, 40, 1)
    bus.advance(1.9)  # the protection time is 200 * 10 ms
    assert bus.servos[1].torque_on
    bus.advance(0.2)
    assert not bus.servos[1].torque_on  # overload is an unloading condition
    answer = bus.feed(instruction_packet(2, Instruction.PING))
    assert answer[4] == ErrorBit.OVERLOAD
    _write(bus, 2, 40, 1)  # enabling again clears the latched overload
    assert bus.servos[1].status_bits() == 0


def test_the_hand_moves_only_torque_off_servos() -> None:
    bus = FeetechBus(2, rate=None)
    _write(bus, 2, 40, 1)
    bus.move_by_hand(1, [1000, 3000], speed=2000.0)
    bus.move_by_hand(2, [1000], speed=2000.0)
    bus.advance(0.5)
    assert bus.servos[0].present_position() == 1048
    assert bus.servos[0].get("present_speed") == -2000
    assert bus.servos[1].present_position() == 2048  # torque on: the servo holds
    assert bus.wait_until(lambda: bus.hand.idle(0), timeout=3.0)
    assert bus.board_time() == pytest.approx(0.524 + 1.0, abs=0.01)
    assert bus.servos[0].present_position() == 3000
    assert not bus.hand.idle(1)
    _write(bus, 2, 40, 0)
    assert bus.wait_until(lambda: bus.hand.idle(1), timeout=3.0)
    assert bus.servos[1].present_position() == 1000


def test_the_hand_moves_a_joint_through_angles() -> None:
    bus = FeetechBus(Arm.default(), rate=None)
    bus.move_joint_by_hand(2, [0.5, -0.5], speed=2.0, hold=0.1)
    assert bus.wait_until(lambda: bus.hand.idle(), timeout=3.0)
    assert bus.joint_positions()[2] == pytest.approx(-0.5)
    assert bus.board_time() == pytest.approx(0.25 + 0.5 + 0.2, abs=0.01)


def test_the_eeprom_file_keeps_ids_and_offsets(tmp_path) -> None:
    path = tmp_path / "servos.json"
    bus = FeetechBus(3, rate=None, eeprom=path)
    _write(bus, 3, 55, 0)
    _write(bus, 3, 31, 100, 0)  # homing offset 100, unlocked: stored
    _write(bus, 3, 5, 7)  # ID 3 -> 7
    assert path.exists()  # written as soon as a servo stores a value
    _write(bus, 2, 31, 50, 0)  # locked: effective, not stored
    assert bus.servos[1].get("homing_offset") == 50
    bus.close()
    again = FeetechBus(3, rate=None, eeprom=path)
    assert [s.id for s in again.servos] == [1, 2, 7]
    assert [s.get("homing_offset") for s in again.servos] == [0, 0, 100]
    assert again.servos[2].present_position() == 1948
    assert again.servos[2].get("lock") == 1


def test_reset_restores_the_factory_table_and_keeps_the_id() -> None:
    bus = FeetechBus(1, rate=None, ids=[4])
    _write(bus, 4, 55, 0)
    _write(bus, 4, 11, 0xB8, 0x0B)  # max limit 3000
    assert _status(bus.feed(instruction_packet(4, Instruction.RESET))) == [(4, 0, b"")]
    assert bus.servos[0].get("max_position_limit") == 4095
    assert bus.servos[0].id == 4


def test_broadcast_ping_is_answered_by_every_servo_in_id_order() -> None:
    bus = FeetechBus(3, rate=None, ids=[5, 1, 3])
    answer = bus.feed(instruction_packet(0xFE, Instruction.PING))
    assert _status(answer) == [(1, 0, b""), (3, 0, b""), (5, 0, b"")]


def test_sync_read_answers_in_the_order_asked() -> None:
    bus = FeetechBus(3, rate=None, initial=[0.0, 0.1, 0.2])
    answer = bus.feed(instruction_packet(0xFE, Instruction.SYNC_READ, bytes([56, 2, 3, 1, 9, 2])))
    got = [(i, int.from_bytes(data, "little")) for i, _, data in _status(answer)]
    assert got == [(3, bus.servos[2].present_position()), (1, 2048), (2, bus.servos[1].present_position())]


def test_a_write_answer_follows_the_response_status_level() -> None:
    bus = FeetechBus(1, rate=None)
    assert _status(_write(bus, 1, 41, 5)) == [(1, 0, b"")]
    _write(bus, 1, 8, 0)  # answer PING and READ only
    assert _write(bus, 1, 41, 6) == b""
    assert _status(bus.feed(instruction_packet(1, Instruction.READ, bytes([41, 1])))) == [(1, 0, b"\x06")]


def test_an_absent_servo_neither_executes_nor_answers() -> None:
    bus = FeetechBus(2, rate=None)
    bus.fault(2).absent = True
    assert _write(bus, 2, 41, 9) == b""
    assert bus.servos[1].get("acceleration") == 0


def test_bad_input() -> None:
    with pytest.raises(InputError, match="ids"):
        FeetechBus(2, ids=[1])
    with pytest.raises(InputError, match="ids"):
        FeetechBus(1, ids=[254])
    with pytest.raises(InputError, match="mounting"):
        FeetechBus(1, mounting=[(2048, 2)])
    with pytest.raises(InputError, match="initial"):
        FeetechBus(2, initial=[0.0, math.nan])
    with pytest.raises(InputError, match="rate"):
        FeetechBus(1, rate=0.0)
    with pytest.raises(InputError, match="rate"):
        FeetechBus(1).advance(1.0)
    with pytest.raises(BusError, match="ID 9"):
        FeetechBus(2).servo(9)
    with pytest.raises(InputError, match="speed"):
        FeetechBus(1).move_by_hand(1, [100], speed=0.0)
    with pytest.raises(ValueError, match="lock_policy"):
        FeetechBus(1, lock_policy="sometimes")
