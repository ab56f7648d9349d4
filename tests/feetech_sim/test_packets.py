"""The emulated servos' packet code and control table, byte by byte."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import scservo_sdk as scs

import arm5_pin.hardware.feetech_sim as feetech_sim
from arm5_pin.exceptions import InputError
from arm5_pin.hardware.feetech_sim.control_table import (
    REGISTERS,
    decode_sign_magnitude,
    encode_sign_magnitude,
    factory_table,
)
from arm5_pin.hardware.feetech_sim.packets import (
    Instruction,
    PacketParser,
    checksum,
    instruction_packet,
    status_packet,
)


def test_checksum_and_status_packet() -> None:
    assert checksum(bytes([1, 4, 2, 56, 2])) == (~(1 + 4 + 2 + 56 + 2)) & 0xFF
    assert status_packet(3, 0x20, b"\x00\x08") == bytes(
        [0xFF, 0xFF, 3, 4, 0x20, 0x00, 0x08, ~(3 + 4 + 0x20 + 8) & 0xFF]
    )


def test_instruction_codes_are_the_vendor_sdks() -> None:
    sdk = {
        "PING": scs.INST_PING,
        "READ": scs.INST_READ,
        "WRITE": scs.INST_WRITE,
        "REG_WRITE": scs.INST_REG_WRITE,
        "ACTION": scs.INST_ACTION,
        "SYNC_READ": scs.INST_SYNC_READ,
        "SYNC_WRITE": scs.INST_SYNC_WRITE,
    }
    assert {name: Instruction[name].value for name in sdk} == sdk
    assert feetech_sim.BROADCAST_ID == scs.BROADCAST_ID


def test_the_parser_finds_packets_in_noise_and_drops_bad_checksums() -> None:
    parser = PacketParser()
    good = instruction_packet(2, Instruction.READ, bytes([56, 2]))
    bad = bytearray(instruction_packet(3, Instruction.PING))
    bad[-1] ^= 0x01
    stream = b"\x00\x13\xff" + good + bytes(bad) + b"\xff\xff\xff" + instruction_packet(1, Instruction.PING)
    got = parser.feed(stream)
    assert [(p.id, p.instruction, p.params) for p in got] == [(2, 2, bytes([56, 2])), (1, 1, b"")]
    assert parser.bad_checksums == 1


def test_the_parser_waits_for_the_rest_of_a_packet() -> None:
    parser = PacketParser()
    pkt = instruction_packet(1, Instruction.WRITE, bytes([42, 0, 8]))
    assert parser.feed(pkt[:5]) == []
    assert parser.pending == 5
    assert [p.params for p in parser.feed(pkt[5:])] == [bytes([42, 0, 8])]
    assert parser.feed(pkt[:3]) == []
    parser.reset()
    assert parser.pending == 0
    assert len(parser.feed(pkt)) == 1


def test_an_impossible_length_restarts_the_search() -> None:
    parser = PacketParser()
    assert parser.feed(bytes([0xFF, 0xFF, 1, 1]) + instruction_packet(4, Instruction.PING))[0].id == 4


def test_the_control_table_addresses() -> None:
    """The addresses and sizes the SO-100/SO-101 software uses (LeRobot's STS_SMS_SERIES_CONTROL_TABLE)."""
    expected = {
        "model_number": (3, 2),
        "id": (5, 1),
        "baud_rate": (6, 1),
        "return_delay_time": (7, 1),
        "min_position_limit": (9, 2),
        "max_position_limit": (11, 2),
        "max_temperature_limit": (13, 1),
        "max_voltage_limit": (14, 1),
        "min_voltage_limit": (15, 1),
        "max_torque_limit": (16, 2),
        "homing_offset": (31, 2),
        "torque_enable": (40, 1),
        "acceleration": (41, 1),
        "goal_position": (42, 2),
        "goal_time": (44, 2),
        "goal_speed": (46, 2),
        "lock": (55, 1),
        "present_position": (56, 2),
        "present_speed": (58, 2),
        "present_load": (60, 2),
        "present_voltage": (62, 1),
        "present_temperature": (63, 1),
        "status": (65, 1),
        "moving": (66, 1),
        "present_current": (69, 2),
    }
    assert {name: (REGISTERS[name].address, REGISTERS[name].size) for name in expected} == expected
    spans = sorted((r.address, r.address + r.size) for r in REGISTERS.values())
    assert all(a_end <= b_start for (_, a_end), (b_start, _) in zip(spans, spans[1:], strict=False))
    table = factory_table()
    assert int.from_bytes(table[3:5], "little") == 777
    assert int.from_bytes(table[11:13], "little") == 4095


def test_sign_magnitude() -> None:
    assert encode_sign_magnitude(-2047, 11) == 0xFFF
    assert decode_sign_magnitude(0x800, 11) == 0  # "minus zero"
    assert decode_sign_magnitude(scs.SCS_TOSCS(-300, 15), 15) == -300
    assert encode_sign_magnitude(300, 10) == scs.SCS_TOSCS(300, 10)
    with pytest.raises(InputError, match="2114 exceeds 2047"):
        encode_sign_magnitude(2114, 11)


def test_the_emulator_does_not_use_the_host_driver() -> None:
    """The bus and the host driver implement the protocol each on its own, so they check each other."""
    root = Path(feetech_sim.__file__).parent
    imported = set()
    for f in root.glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                imported.add("." * node.level + (node.module or ""))
            elif isinstance(node, ast.Import):
                imported.update(a.name for a in node.names)
    assert imported, "no imports found: the walk is broken"
    assert not [m for m in imported if m in ("..feetech", "...hardware.feetech") or "scservo" in m]
    assert not [m for m in imported if m.startswith("..") and not m.startswith("...") and m != ".."]
