"""The servo side of the Feetech SCS/STS packet protocol: instruction packets in, status packets out.

Every packet is ``0xFF 0xFF ID LENGTH BODY... CHECKSUM``, where ``LENGTH`` counts the body
and the checksum (so a packet is ``LENGTH + 4`` bytes) and ``CHECKSUM = ~(ID + LENGTH + sum(BODY)) & 0xFF``.
An instruction packet's body is the instruction and its parameters; a status packet's body is
the servo's error byte (its status bits) and the data read. ID 0xFE is the broadcast address.

This is the emulated servos' own implementation of the protocol, written from Feetech's
protocol description (the SCS/STS "communication protocol" manual,
http://doc.feetech.cn/#/prodinfodownload?srcType=FT-SCS-Protocol-41ad23fe8a244712ba160b93) and
checked against the vendor's Python SDK (``feetech-servo-sdk``, ``scservo_sdk/scservo_def.py``:
the instruction codes, ``protocol_packet_handler.py``: the checksum and the error bits). It
shares no code with the host driver, so the two check each other.

Example:
    >>> pkt = status_packet(1, 0, b"")
    >>> pkt.hex(" ")
    'ff ff 01 02 00 fc'
    >>> parser = PacketParser()
    >>> [(p.id, p.instruction, p.params) for p in parser.feed(bytes.fromhex("ffff010201fb"))]
    [(1, 1, b'')]
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

#: The broadcast ID: every servo executes the instruction; only PING is answered.
BROADCAST_ID = 0xFE
#: The highest ID a servo may have (0xFD and above are not servo IDs).
MAX_ID = 0xFD
#: The longest packet the vendor SDK builds or accepts (bytes, ``TXPACKET_MAX_LEN``).
MAX_PACKET = 250


class Instruction(IntEnum):
    """Instruction codes (Feetech SCS/STS protocol; ``scservo_def.py`` of the vendor SDK)."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    RESET = 0x06
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83


class ErrorBit(IntEnum):
    """Bits of a status packet's error byte and of the status register (address 65).

    The values of the vendor SDK (``ERRBIT_*`` in ``protocol_packet_handler.py``).
    """

    VOLTAGE = 0x01
    ANGLE_SENSOR = 0x02
    OVERHEAT = 0x04
    OVERCURRENT = 0x08
    OVERLOAD = 0x20


def checksum(body: bytes | bytearray) -> int:
    """``~(sum of ID, LENGTH and the body) & 0xFF``: the last byte of every packet.

    >>> checksum(bytes([1, 2, 1]))
    251
    """
    return ~sum(body) & 0xFF


def status_packet(servo_id: int, error: int, data: bytes | bytearray = b"") -> bytes:
    """A status packet from ``servo_id`` with the error byte ``error`` and the data read."""
    head = bytes([servo_id & 0xFF, len(data) + 2, error & 0xFF]) + bytes(data)
    return b"\xff\xff" + head + bytes([checksum(head)])


def instruction_packet(servo_id: int, instruction: int, params: bytes | bytearray = b"") -> bytes:
    """An instruction packet (the emulator's tests and benchmarks build host traffic with it)."""
    head = bytes([servo_id & 0xFF, len(params) + 2, instruction & 0xFF]) + bytes(params)
    return b"\xff\xff" + head + bytes([checksum(head)])


@dataclass(frozen=True)
class Packet:
    """One instruction packet as received.

    Attributes:
        id: The addressed ID (``BROADCAST_ID`` for all).
        instruction: The instruction code (an :class:`Instruction` value, or an unknown one).
        params: The parameters.
    """

    id: int
    instruction: int
    params: bytes


class PacketParser:
    """Splits a byte stream into instruction packets, as a servo's receiver does.

    Bytes before a ``0xFF 0xFF`` header are skipped; a packet whose checksum does not match
    is dropped (a servo does not answer it) and counted in :attr:`bad_checksums`; an
    impossible length drops the header and the search starts again at the next byte.
    A partial packet waits for more bytes; :meth:`reset` drops it (the bus calls it after a
    pause in the traffic, as a servo's receiver times out).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.bad_checksums = 0
        self.skipped = 0

    @property
    def pending(self) -> int:
        """Bytes received that are not yet a complete packet."""
        return len(self._buf)

    def reset(self) -> None:
        """Drop a partial packet."""
        self.skipped += len(self._buf)
        self._buf.clear()

    def feed(self, data: bytes | bytearray) -> list[Packet]:
        """Add received bytes; return the complete, valid packets among them (in order)."""
        buf = self._buf
        buf += data
        out: list[Packet] = []
        while True:
            start = buf.find(b"\xff\xff")
            if start < 0:
                keep = 1 if buf[-1:] == b"\xff" else 0
                self.skipped += len(buf) - keep
                del buf[: len(buf) - keep]
                return out
            if start:
                self.skipped += start
                del buf[:start]
            if len(buf) < 4:
                return out
            if buf[2] == 0xFF:  # a third 0xFF: the header starts one byte later
                self.skipped += 1
                del buf[:1]
                continue
            length = buf[3]
            if length < 2 or length + 4 > MAX_PACKET:
                self.skipped += 2
                del buf[:2]
                continue
            total = length + 4
            if len(buf) < total:
                return out
            body = bytes(buf[2 : total - 1])
            if checksum(body) == buf[total - 1]:
                out.append(Packet(body[0], body[2], body[3:]))
            else:
                self.bad_checksums += 1
            del buf[:total]
