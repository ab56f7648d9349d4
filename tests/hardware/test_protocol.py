"""The wire format: shared vectors, round trips (hypothesis), resynchronisation."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm5_pin.hardware.protocol import (
    MAX_DATA,
    Command,
    Frame,
    FrameReader,
    ProtocolError,
    cobs_decode,
    cobs_encode,
    crc16,
    decode_frame,
    encode_frame,
    move_data,
    parse_nak,
)

ROOT = Path(__file__).resolve().parents[2]
VECTORS = ROOT / "firmware/protocol/vectors.txt"


def vectors(kind: str) -> list[list[str]]:
    out = []
    for line in VECTORS.read_text().splitlines():
        parts = line.split()
        if parts and parts[0] == kind:
            out.append(parts[1:])
    return out


def unhex(s: str) -> bytes:
    return b"" if s == "-" else bytes.fromhex(s)


def test_crc_check_value() -> None:
    assert crc16(b"123456789") == 0x29B1  # the catalogued check value of CRC-16/CCITT-FALSE


@pytest.mark.parametrize("data, crc", vectors("crc"))
def test_crc_vectors(data: str, crc: str) -> None:
    assert crc16(unhex(data)) == int(crc, 16)


@pytest.mark.parametrize("raw, enc", vectors("cobs"))
def test_cobs_vectors(raw: str, enc: str) -> None:
    assert cobs_encode(unhex(raw)) == unhex(enc)
    assert cobs_decode(unhex(enc)) == unhex(raw)


@pytest.mark.parametrize("seq, cmd, data, wire", vectors("frame"))
def test_frame_vectors(seq: str, cmd: str, data: str, wire: str) -> None:
    assert encode_frame(int(seq), int(cmd, 16), unhex(data)) == unhex(wire)
    assert decode_frame(unhex(wire)[:-1]) == Frame(int(seq), int(cmd, 16), unhex(data))


@pytest.mark.parametrize("block", [v[0] for v in vectors("bad")])
def test_bad_blocks_are_refused(block: str) -> None:
    with pytest.raises(ProtocolError):
        decode_frame(unhex(block))


def test_vectors_file_is_up_to_date(tmp_path) -> None:
    script = ROOT / "firmware/protocol/make_vectors.py"
    copy = tmp_path / "make_vectors.py"
    copy.write_text(script.read_text())
    env = {"PYTHONPATH": str(ROOT / "src")}
    subprocess.run([sys.executable, str(copy)], check=True, env=env)
    assert (tmp_path / "vectors.txt").read_text() == VECTORS.read_text(), (
        "run: PYTHONPATH=src python firmware/protocol/make_vectors.py"
    )


@settings(max_examples=200)
@given(st.binary(max_size=600))
def test_cobs_round_trip(data: bytes) -> None:
    enc = cobs_encode(data)
    assert 0 not in enc
    assert len(enc) <= len(data) + len(data) // 254 + 1
    assert cobs_decode(enc) == data


@settings(max_examples=200)
@given(st.integers(0, 255), st.integers(0, 255), st.binary(max_size=MAX_DATA))
def test_frame_round_trip(seq: int, cmd: int, data: bytes) -> None:
    wire = encode_frame(seq, cmd, data)
    assert wire.count(0) == 1 and wire[-1] == 0
    assert list(FrameReader().feed(wire)) == [Frame(seq, cmd, data)]


@settings(max_examples=200)
@given(st.binary(max_size=300), st.integers(0, 255), st.binary(max_size=20))
def test_reader_resynchronises_after_garbage(garbage: bytes, seq: int, data: bytes) -> None:
    wire = encode_frame(seq, 0x42, data)
    items = list(FrameReader().feed(garbage + b"\x00" + wire))
    assert items[-1] == Frame(seq, 0x42, data)
    assert all(isinstance(i, (Frame, ProtocolError)) for i in items)


@settings(max_examples=200)
@given(st.integers(0, 255), st.binary(min_size=0, max_size=20), st.integers(0, 200), st.integers(0, 7))
def test_single_bit_errors_are_detected(seq: int, data: bytes, pos: int, bit: int) -> None:
    wire = bytearray(encode_frame(seq, 0x05, data)[:-1])
    wire[pos % len(wire)] ^= 1 << bit
    items = list(FrameReader().feed(bytes(wire) + b"\x00"))
    assert all(isinstance(i, ProtocolError) for i in items)


def test_limits_of_the_encoder() -> None:
    with pytest.raises(ProtocolError, match="data"):
        encode_frame(1, 1, bytes(MAX_DATA + 1))
    with pytest.raises(ProtocolError, match="seq"):
        encode_frame(256, 1)
    with pytest.raises(ProtocolError, match="ticks"):
        move_data([1000, 70000, 0, 0, 0], 0)
    with pytest.raises(ProtocolError, match="duration_ms"):
        move_data([1000] * 5, -1)
    assert parse_nak(bytes([Command.MOVE, 5, 2])).detail == 2


def test_docstring_examples() -> None:
    import doctest

    from arm5_pin.hardware import firmware_config, protocol, servo

    for mod in (protocol, servo, firmware_config):
        result = doctest.testmod(mod)
        assert result.attempted > 0 and result.failed == 0, mod.__name__


def test_hello_from_a_board_of_another_version_reports_only_the_version() -> None:
    from arm5_pin.hardware.protocol import PROTOCOL_VERSION, hello_length, parse_hello

    info = parse_hello(bytes([PROTOCOL_VERSION + 1, 5]))  # what a board of another version sends
    assert info.protocol_version == PROTOCOL_VERSION + 1 and info.n_joints == 5 and info.joints == ()
    with pytest.raises(ProtocolError, match="HELLO reply of 2 bytes"):
        parse_hello(bytes([PROTOCOL_VERSION, 5]))
    assert hello_length(5) == 43
