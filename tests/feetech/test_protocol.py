"""The Feetech codec against the vendor's SDK (``scservo_sdk``): the bytes it sends for each
instruction, and its reading of the status packets arm5_pin builds."""

from __future__ import annotations

import os
import pty
import select
import tty

import pytest
import scservo_sdk as scs
from feetech_loopback import LoopbackBus, LoopServo, so101_servos
from hypothesis import given
from hypothesis import strategies as st

from arm5_pin.hardware.feetech import protocol as P
from arm5_pin.hardware.feetech.protocol import STS3215


class Wire:
    """A pseudo-terminal whose far end the SDK opens; :meth:`take` returns what it wrote."""

    def __init__(self) -> None:
        self.master, self.slave = pty.openpty()
        tty.setraw(self.slave)
        self.port = scs.PortHandler(os.ttyname(self.slave))
        assert self.port.setBaudRate(1_000_000)
        self.ph = scs.PacketHandler(0)

    def take(self) -> bytes:
        out = b""
        while select.select([self.master], [], [], 0.2)[0]:
            out += os.read(self.master, 1024)
        return out

    def close(self) -> None:
        self.port.closePort()
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture(autouse=True)
def patient_sdk(monkeypatch):
    """The SDK waits 34 ms for an answer (its USB latency timer of 16 ms, twice, and 2 ms); the
    loopback's thread may be late by more on a busy machine: give the SDK 0.5 s."""
    import scservo_sdk.port_handler

    monkeypatch.setattr(scservo_sdk.port_handler, "LATENCY_TIMER", 250)


@pytest.fixture
def wire():
    w = Wire()
    yield w
    w.close()


def test_write_read_and_reg_write_bytes_match_the_sdk(wire: Wire) -> None:
    goal = STS3215["goal_position"]
    wire.ph.write2ByteTxOnly(wire.port, 3, goal.address, 1234)
    assert wire.take() == P.write_register(3, goal, 1234)
    wire.ph.write1ByteTxOnly(wire.port, 7, STS3215["torque_enable"].address, 1)
    assert wire.take() == P.write_register(7, STS3215["torque_enable"], 1)
    wire.ph.readTx(wire.port, 5, STS3215["present_position"].address, 2)
    assert wire.take() == P.read(5, STS3215["present_position"])
    wire.port.is_using = False  # the SDK keeps the port busy for the answer it was not asked to read
    wire.ph.regWriteTxOnly(wire.port, 2, goal.address, 2, [0x10, 0x02])
    assert wire.take() == P.reg_write(2, goal.address, bytes([0x10, 0x02]))
    assert wire.ph.action(wire.port, scs.BROADCAST_ID) == scs.COMM_SUCCESS
    assert wire.take() == P.action()


def test_sync_write_and_sync_read_bytes_match_the_sdk(wire: Wire) -> None:
    goal = STS3215["goal_position"]
    gw = scs.GroupSyncWrite(wire.port, wire.ph, goal.address, 6)
    data = {i: bytes([i, 8, 0, 0, 100 + i, 0]) for i in range(1, 7)}
    for i, d in data.items():
        assert gw.addParam(i, list(d))
    gw.txPacket()
    assert wire.take() == P.sync_write(goal.address, 6, data)
    gr = scs.GroupSyncRead(wire.port, wire.ph, P.FEEDBACK_START, P.FEEDBACK_SIZE)
    for i in range(1, 7):
        gr.addParam(i)
    gr.txPacket()
    assert wire.take() == P.sync_read(P.FEEDBACK_START, P.FEEDBACK_SIZE, range(1, 7))


def test_the_sdk_reads_our_status_packets() -> None:
    servos = so101_servos(6)
    servos[2].raw = 3000.0
    servos[4].error = P.ErrorBit.OVERLOAD | P.ErrorBit.OVERHEAT
    with LoopbackBus(servos) as bus:
        port = scs.PortHandler(bus.port)
        assert port.setBaudRate(1_000_000)
        ph = scs.PacketHandler(0)
        try:
            model, result, error = ph.ping(port, 1)
            assert (model, result, error) == (P.STS3215_MODEL_NUMBER, scs.COMM_SUCCESS, 0)
            pos, result, _ = ph.read2ByteTxRx(port, 3, STS3215["present_position"].address)
            assert (pos, result) == (3000, scs.COMM_SUCCESS)
            _, result, error = ph.ping(port, 5)
            assert result == scs.COMM_SUCCESS and error == 0x24
            assert "Overheat" in ph.getRxPacketError(error) or "Overload" in ph.getRxPacketError(error)
            assert P.describe_error(error) == "overheat, overload"
            gr = scs.GroupSyncRead(port, ph, P.FEEDBACK_START, P.FEEDBACK_SIZE)
            for i in range(1, 7):
                gr.addParam(i)
            assert gr.txRxPacket() == scs.COMM_SUCCESS
            got = [gr.getData(i, STS3215["present_position"].address, 2) for i in range(1, 7)]
            assert got == [2048, 2048, 3000, 2048, 2048, 2048]
            assert gr.getData(1, STS3215["present_voltage"].address, 1) == 74
            # a damaged answer: the SDK calls it corrupt, as our reader calls it a checksum error
            servos[0].corrupt = 1
            _, result, _ = ph.read2ByteTxRx(port, 1, STS3215["present_position"].address)
            assert result == scs.COMM_RX_CORRUPT
            # a servo that is not there
            _, result, _ = ph.ping(port, 9)
            assert result == scs.COMM_RX_TIMEOUT
        finally:
            port.closePort()


def test_the_sdk_writes_reach_the_servo() -> None:
    with LoopbackBus([LoopServo(1)]) as bus:
        port = scs.PortHandler(bus.port)
        assert port.setBaudRate(1_000_000)
        ph = scs.PacketHandler(0)
        try:
            result, error = ph.write2ByteTxRx(port, 1, STS3215["homing_offset"].address, scs.SCS_TOSCS(-300, 11))
            assert (result, error) == (scs.COMM_SUCCESS, 0)
            assert bus.servos[0].get("homing_offset") == -300
        finally:
            port.closePort()


@pytest.mark.parametrize("name", ["homing_offset", "goal_speed", "present_speed", "present_load"])
def test_sign_magnitude_matches_the_sdk(name: str) -> None:
    reg = STS3215[name]
    for v in range(reg.lowest, reg.highest + 1, 7):
        raw = int.from_bytes(P.encode_value(reg, v), "little")
        assert raw == scs.SCS_TOSCS(v, reg.sign_bit)
        assert P.decode_value(reg, raw.to_bytes(2, "little")) == scs.SCS_TOHOST(raw, reg.sign_bit) == v


def test_values_that_do_not_fit_their_register_are_refused() -> None:
    with pytest.raises(P.RegisterValueError, match=r"homing_offset: 2114 does not fit.*-2047\.\.2047.*bit 11"):
        P.encode_value(STS3215["homing_offset"], 2114)
    with pytest.raises(P.RegisterValueError, match="goal_position: 4096 does not fit"):
        P.encode_value(STS3215["goal_position"], 4096)
    with pytest.raises(P.RegisterValueError, match="torque_enable: expected an integer"):
        P.encode_value(STS3215["torque_enable"], 1.0)
    with pytest.raises(P.RegisterValueError, match="present_position: is read-only"):
        P.write_register(1, STS3215["present_position"], 10)


@pytest.mark.parametrize("bad", [-1, 254, 255, 1.0, True, "1", None])
def test_ids_out_of_range_are_refused(bad: object) -> None:
    with pytest.raises(P.PacketIdError, match=r"id: a servo ID is an integer 0\.\.253"):
        P.ping(bad)  # type: ignore[arg-type]
    with pytest.raises(P.PacketIdError):
        P.sync_write(42, 2, {bad: b"\x00\x00"})  # type: ignore[dict-item]


def test_decode_names_what_is_wrong() -> None:
    good = P.status(1, 0, b"\x00\x08")
    assert P.decode_packet(good) == P.Packet(1, 0, b"\x00\x08")
    with pytest.raises(P.ChecksumError, match="checksum"):
        P.decode_packet(good[:-1] + bytes([good[-1] ^ 1]))
    with pytest.raises(P.PacketLengthError, match="LENGTH 4 does not match the packet's 9 bytes"):
        P.decode_packet(good + b"\x00")
    with pytest.raises(P.ProtocolError, match="header"):
        P.decode_packet(b"\xfe" + good[1:])
    with pytest.raises(P.PacketIdError, match="ID 255"):
        P.decode_packet(b"\xff\xff\xff" + good[3:])
    with pytest.raises(P.PacketLengthError, match="over the 250-byte limit"):
        P.sync_write(42, 2, {i: b"\x00\x00" for i in range(90)})


packets = st.builds(
    P.Packet,
    st.integers(0, P.MAX_ID),
    st.integers(0, 255),
    st.binary(max_size=40),
)


@given(packets)
def test_packets_round_trip(p: P.Packet) -> None:
    assert P.decode_packet(p.encode()) == p
    reader = P.PacketReader()
    data = b"\x00\x13" + p.encode() + p.encode()
    assert [x for x in reader.feed(data[:5])] + [x for x in reader.feed(data[5:])] == [p, p]


@given(packets, st.data())
def test_a_damaged_byte_is_never_read_as_a_packet(p: P.Packet, data: st.DataObject) -> None:
    wire = bytearray(p.encode())
    k = data.draw(st.integers(4, len(wire) - 1), label="byte")  # X, params or checksum
    wire[k] ^= data.draw(st.integers(1, 255), label="flip")
    with pytest.raises(P.ChecksumError):
        P.decode_packet(bytes(wire))
    got = list(P.PacketReader().feed(bytes(wire)))
    assert p not in got and any(isinstance(x, P.ProtocolError) for x in got)
