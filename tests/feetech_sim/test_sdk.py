"""The vendor SDK (``scservo_sdk``) as an independent client of the emulated bus."""

from __future__ import annotations

import scservo_sdk as scs

from arm5_pin.hardware.feetech_sim import ErrorBit, FeetechBus

OK = scs.COMM_SUCCESS
TORQUE, ACC, GOAL, GOAL_SPEED, LOCK, PRESENT, MOVING = 40, 41, 42, 46, 55, 56, 66
ID, MIN_LIMIT, MAX_LIMIT, OFFSET = 5, 9, 11, 31


def test_ping_answers_with_the_model_number(bus: FeetechBus, sdk) -> None:
    for servo_id in range(1, 7):
        model, result, error = sdk.packet.ping(sdk.port, servo_id)
        assert (model, result, error) == (777, OK, 0)


def test_a_missing_id_times_out(bus: FeetechBus, sdk) -> None:
    model, result, _ = sdk.packet.ping(sdk.port, 9)
    assert (model, result) == (0, scs.COMM_RX_TIMEOUT)
    # the bus still answers the next one
    assert sdk.packet.ping(sdk.port, 2)[1] == OK


def test_read_the_model_number_and_the_id(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.read2ByteTxRx(sdk.port, 4, 3) == (777, OK, 0)
    assert sdk.packet.read1ByteTxRx(sdk.port, 4, ID) == (4, OK, 0)


def test_goal_position_moves_the_servo(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.write2ByteTxRx(sdk.port, 3, GOAL, 2048) == (OK, 0)
    assert sdk.packet.write1ByteTxRx(sdk.port, 3, TORQUE, 1) == (OK, 0)
    assert sdk.packet.write2ByteTxRx(sdk.port, 3, GOAL, 3000) == (OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 3, GOAL) == (3000, OK, 0)
    assert sdk.packet.read1ByteTxRx(sdk.port, 3, MOVING) == (1, OK, 0)
    assert bus.wait_until(lambda: not bus.servos[2].moving(), timeout=5.0)
    assert sdk.packet.read1ByteTxRx(sdk.port, 3, MOVING) == (0, OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 3, PRESENT) == (3000, OK, 0)
    # the others did not move
    assert sdk.packet.read2ByteTxRx(sdk.port, 2, PRESENT) == (2048, OK, 0)


def test_torque_off_does_not_move(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.write2ByteTxRx(sdk.port, 1, GOAL, 1000) == (OK, 0)
    t0 = bus.board_time()
    bus.wait_for(0.3)
    assert bus.board_time() >= t0 + 0.3
    assert sdk.packet.read2ByteTxRx(sdk.port, 1, PRESENT) == (2048, OK, 0)
    assert sdk.packet.read1ByteTxRx(sdk.port, 1, TORQUE) == (0, OK, 0)


def test_sync_write_and_group_sync_read(bus: FeetechBus, sdk) -> None:
    goals = {i: 1000 + 300 * i for i in range(1, 7)}
    writer = scs.GroupSyncWrite(sdk.port, sdk.packet, TORQUE, 1)
    for i in goals:
        writer.addParam(i, [1])
    goal_writer = scs.GroupSyncWrite(sdk.port, sdk.packet, GOAL, 2)
    for i, g in goals.items():
        goal_writer.addParam(i, [scs.SCS_LOBYTE(g), scs.SCS_HIBYTE(g)])
    assert goal_writer.txPacket() == OK  # goals first: no jump when the torque comes on
    assert writer.txPacket() == OK
    assert bus.wait_until(lambda: bus.stats["SYNC_WRITE"] == 2, timeout=2.0)  # no answer: wait for the bus
    assert all(s.torque_on for s in bus.servos)
    assert bus.wait_until(lambda: not any(s.moving() for s in bus.servos), timeout=5.0)
    reader = scs.GroupSyncRead(sdk.port, sdk.packet, PRESENT, 2)
    for i in goals:
        assert reader.addParam(i)
    assert reader.txRxPacket() == OK
    assert {i: reader.getData(i, PRESENT, 2) for i in goals} == goals
    assert bus.stats["SYNC_READ"] == 1


def test_a_broadcast_write_gets_no_answer_and_reaches_all(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.write1ByteTxOnly(sdk.port, scs.BROADCAST_ID, ACC, 20) == OK
    assert sdk.port.ser.read(100) == b""  # nothing came back (the write is done once handled)
    assert [sdk.packet.read1ByteTxRx(sdk.port, i, ACC)[0] for i in range(1, 7)] == [20] * 6


def test_reg_write_waits_for_action(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.regWriteTxRx(sdk.port, 2, ACC, 1, [33]) == (OK, 0)
    assert sdk.packet.read1ByteTxRx(sdk.port, 2, ACC)[0] == 0
    assert sdk.packet.action(sdk.port, scs.BROADCAST_ID) == OK
    assert sdk.packet.read1ByteTxRx(sdk.port, 2, ACC)[0] == 33


def test_goal_beyond_the_angle_limits_stops_at_the_limit(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.write1ByteTxRx(sdk.port, 5, LOCK, 0) == (OK, 0)
    assert sdk.packet.write2ByteTxRx(sdk.port, 5, MIN_LIMIT, 1500) == (OK, 0)
    assert sdk.packet.write2ByteTxRx(sdk.port, 5, MAX_LIMIT, 2500) == (OK, 0)
    assert sdk.packet.write2ByteTxRx(sdk.port, 5, GOAL, 3500) == (OK, 0)
    assert sdk.packet.write1ByteTxRx(sdk.port, 5, TORQUE, 1) == (OK, 0)
    assert bus.wait_until(lambda: not bus.servos[4].moving(), timeout=5.0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 5, PRESENT) == (2500, OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 5, GOAL) == (3500, OK, 0)  # stored as written


def test_eeprom_writes_while_locked_are_lost_at_power_off(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.read1ByteTxRx(sdk.port, 1, LOCK) == (1, OK, 0)  # locked at power-up
    assert sdk.packet.write2ByteTxRx(sdk.port, 1, MAX_LIMIT, 3000) == (OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 1, MAX_LIMIT)[0] == 3000  # takes effect ...
    bus.power_cycle()
    assert sdk.packet.read2ByteTxRx(sdk.port, 1, MAX_LIMIT)[0] == 4095  # ... but is not kept
    assert sdk.packet.write1ByteTxRx(sdk.port, 1, LOCK, 0) == (OK, 0)
    assert sdk.packet.write2ByteTxRx(sdk.port, 1, MAX_LIMIT, 3000) == (OK, 0)
    assert sdk.packet.write1ByteTxRx(sdk.port, 1, LOCK, 1) == (OK, 0)
    bus.power_cycle()
    assert sdk.packet.read2ByteTxRx(sdk.port, 1, MAX_LIMIT)[0] == 3000  # written unlocked: kept
    assert sdk.packet.read1ByteTxRx(sdk.port, 1, LOCK)[0] == 1


def test_locked_eeprom_writes_are_refused_with_the_refuse_policy(open_bus) -> None:
    bus, sdk = open_bus(2, lock_policy="refuse")
    assert sdk.packet.write2ByteTxRx(sdk.port, 1, MAX_LIMIT, 3000) == (OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 1, MAX_LIMIT)[0] == 4095
    assert sdk.packet.write1ByteTxRx(sdk.port, 1, LOCK, 0) == (OK, 0)
    assert sdk.packet.write2ByteTxRx(sdk.port, 1, MAX_LIMIT, 3000) == (OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 1, MAX_LIMIT)[0] == 3000
    # RAM registers are written whatever the lock
    assert sdk.packet.write1ByteTxRx(sdk.port, 1, LOCK, 1) == (OK, 0)
    assert sdk.packet.write1ByteTxRx(sdk.port, 1, ACC, 50) == (OK, 0)
    assert sdk.packet.read1ByteTxRx(sdk.port, 1, ACC)[0] == 50


def test_read_only_registers_ignore_writes(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.write2ByteTxRx(sdk.port, 2, 3, 1234) == (OK, 0)
    assert sdk.packet.write2ByteTxRx(sdk.port, 2, PRESENT, 100) == (OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 2, 3)[0] == 777
    assert sdk.packet.read2ByteTxRx(sdk.port, 2, PRESENT)[0] == 2048


def test_homing_offset_is_sign_magnitude_with_bit_11(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.write1ByteTxRx(sdk.port, 1, LOCK, 0) == (OK, 0)
    # -100 is 100 with bit 11 set: present = encoder - offset = 2048 + 100
    assert sdk.packet.write2ByteTxRx(sdk.port, 1, OFFSET, scs.SCS_TOSCS(-100, 11)) == (OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 1, PRESENT)[0] == 2148
    assert sdk.packet.write2ByteTxRx(sdk.port, 1, OFFSET, 300) == (OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 1, PRESENT)[0] == 1748
    # 2114 does not fit in 11 bits: its bit 11 reads as the sign, the servo takes it as -66
    assert sdk.packet.write2ByteTxRx(sdk.port, 1, OFFSET, 2114) == (OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 1, PRESENT)[0] == 2048 + 66
    assert bus.servos[0].get("homing_offset") == -66


def test_homing_offset_wraps_the_present_position(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.write1ByteTxRx(sdk.port, 2, LOCK, 0) == (OK, 0)
    assert sdk.packet.write2ByteTxRx(sdk.port, 2, OFFSET, scs.SCS_TOSCS(-2047, 11)) == (OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 2, PRESENT)[0] == (2048 + 2047) % 4096
    assert sdk.packet.write2ByteTxRx(sdk.port, 3, OFFSET, 2047) == (OK, 0)  # locked: volatile, still effective
    assert sdk.packet.read2ByteTxRx(sdk.port, 3, PRESENT)[0] == 1


def test_torque_128_makes_the_present_position_the_middle(bus: FeetechBus, sdk) -> None:
    bus.move_by_hand(4, [2900], speed=4000.0)
    assert bus.wait_until(lambda: bus.hand.idle(), timeout=5.0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 4, PRESENT)[0] == 2900
    assert sdk.packet.write1ByteTxRx(sdk.port, 4, LOCK, 0) == (OK, 0)
    assert sdk.packet.write1ByteTxRx(sdk.port, 4, TORQUE, 128) == (OK, 0)
    assert sdk.packet.read2ByteTxRx(sdk.port, 4, PRESENT)[0] == 2048
    assert sdk.packet.read2ByteTxRx(sdk.port, 4, OFFSET)[0] == 852
    assert sdk.packet.read1ByteTxRx(sdk.port, 4, TORQUE)[0] == 0


def test_error_bits_in_the_status_packets(bus: FeetechBus, sdk) -> None:
    bus.inject_error(2, ErrorBit.OVERLOAD)
    _, result, error = sdk.packet.read2ByteTxRx(sdk.port, 2, PRESENT)
    assert result == OK and error == scs.ERRBIT_OVERLOAD == 32
    assert sdk.packet.read1ByteTxRx(sdk.port, 2, 65) == (32, OK, 32)  # the status register
    bus.clear_errors()
    bus.set_voltage(3.5, 3)  # below the min voltage limit (4.0 V)
    assert sdk.packet.ping(sdk.port, 3)[2] == scs.ERRBIT_VOLTAGE
    assert sdk.packet.read1ByteTxRx(sdk.port, 3, 62)[0] == 35
    bus.set_temperature(75.0, 4)  # above the max temperature (70 deg C)
    assert sdk.packet.ping(sdk.port, 4)[2] == scs.ERRBIT_OVERHEAT
    assert sdk.packet.read1ByteTxRx(sdk.port, 4, 63)[0] == 75
    assert sdk.packet.ping(sdk.port, 5)[2] == 0


def test_overheat_switches_the_torque_off(bus: FeetechBus, sdk) -> None:
    assert sdk.packet.write1ByteTxRx(sdk.port, 6, TORQUE, 1) == (OK, 0)
    bus.set_temperature(80.0, 6)
    assert bus.wait_until(lambda: not bus.servos[5].torque_on, timeout=2.0)
    assert sdk.packet.read1ByteTxRx(sdk.port, 6, TORQUE) == (0, OK, scs.ERRBIT_OVERHEAT)


def test_a_bad_checksum_answer_is_a_corrupt_packet(bus: FeetechBus, sdk) -> None:
    bus.fault(2).bad_checksum = True
    assert sdk.packet.read2ByteTxRx(sdk.port, 2, PRESENT)[1] == scs.COMM_RX_CORRUPT
    bus.fault(2).bad_checksum = False
    assert sdk.packet.read2ByteTxRx(sdk.port, 2, PRESENT) == (2048, OK, 0)


def test_an_instruction_with_a_bad_checksum_gets_no_answer(bus: FeetechBus, sdk) -> None:
    packet = bytes([0xFF, 0xFF, 1, 2, 1, 0x00])  # a PING whose checksum should be 0xFB
    sdk.port.ser.write(packet)
    assert bus.wait_until(lambda: bus.stats["bad_checksum"] == 1, timeout=2.0)
    assert sdk.port.ser.read(100) == b""
    assert sdk.packet.ping(sdk.port, 1)[1] == OK


def test_a_silent_servo_times_out(bus: FeetechBus, sdk) -> None:
    bus.fault(5).silent = True
    assert sdk.packet.ping(sdk.port, 5)[1] == scs.COMM_RX_TIMEOUT
    assert sdk.packet.write2ByteTxRx(sdk.port, 5, ACC, 7)[0] == scs.COMM_RX_TIMEOUT
    assert bus.servos[4].get("acceleration") == 7  # it executed the write


def test_a_wrong_model_number(bus: FeetechBus, sdk) -> None:
    bus.set_model_number(3, 1284)
    assert sdk.packet.ping(sdk.port, 3)[:2] == (1284, OK)


def test_a_duplicated_id_garbles_the_answers(open_bus) -> None:
    bus, sdk = open_bus(3, ids=[1, 2, 2], initial=[0.0, 0.5, -0.5])
    # both servos execute a write to ID 2
    assert sdk.packet.write1ByteTxRx(sdk.port, 2, ACC, 9)[0] == OK
    assert [s.get("acceleration") for s in bus.servos] == [0, 9, 9]
    # their different positions collide on the line
    _, result, _ = sdk.packet.read2ByteTxRx(sdk.port, 2, PRESENT)
    assert result != OK
    assert sdk.packet.read2ByteTxRx(sdk.port, 1, PRESENT)[1] == OK
