"""The Feetech STS/SCS serial bus protocol and the STS3215 control table.

Every packet is ``0xFF 0xFF ID LENGTH X PARAMS... CHECKSUM``: ``LENGTH`` counts the bytes after
it (``X``, the parameters and the checksum: ``len(params) + 2``), and the checksum is the low byte
of ``~(ID + LENGTH + X + sum(params))``. From the host ``X`` is an :class:`Instruction`; from a
servo it is the error byte of a status packet (:class:`ErrorBit`). Multi-byte values are
little-endian (the STS series; the older SCS series is big-endian). A servo answers an
instruction addressed to its ID with one status packet; a packet to the broadcast ID
(:data:`BROADCAST_ID`) gets no answer, except SYNC_READ, which each listed servo answers with a
status packet of its own, in the order of the list.

The control table (:data:`STS3215`) names each register's address, size, memory (EEPROM,
kept over power cycles and written only with the lock register open, or RAM) and encoding:
some registers are sign-magnitude with the sign in bit 11 (homing offset) or 15 (speeds) or 10
(load), where two's complement would be wrong.

Example:
    >>> ping(1).hex(" ")
    'ff ff 01 02 01 fb'
    >>> read(1, STS3215["present_position"]).hex(" ")
    'ff ff 01 04 02 38 02 be'
    >>> p = decode_packet(bytes.fromhex("ff ff 01 04 00 00 08 f2"))
    >>> p.id, p.error, p.params
    (1, 0, b'\\x00\\x08')
    >>> encode_value(STS3215["homing_offset"], -5).hex(" ")
    '05 08'
    >>> encode_value(STS3215["homing_offset"], 2114)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    arm5_pin.hardware.feetech.protocol.RegisterValueError: homing_offset: 2114 does not fit: ...
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass

from ...exceptions import InputError

#: The two bytes that start every packet.
HEADER = b"\xff\xff"
#: The ID every servo listens to (no status packet comes back, except to SYNC_READ).
BROADCAST_ID = 0xFE
#: Highest ID a servo can have.
MAX_ID = 0xFD
#: Longest packet the servos (and the vendor's SDK) accept, header and checksum included (bytes).
MAX_PACKET = 250
#: Bytes of a packet around its parameters: header (2), ID, LENGTH, X, checksum.
OVERHEAD = 6
#: Position ticks per turn: 12-bit positions 0..4095.
TICKS_PER_TURN = 4096


class Instruction(enum.IntEnum):
    """Instructions from the host."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04  #: write, applied on ACTION
    ACTION = 0x05
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83


class ErrorBit(enum.IntFlag):
    """The error byte of a status packet (also the status register, address 65)."""

    VOLTAGE = 1 << 0  #: supply outside the min/max voltage registers
    ANGLE = 1 << 1  #: the magnetic angle sensor failed
    OVERHEAT = 1 << 2  #: above the max temperature register
    OVERCURRENT = 1 << 3  #: above the protection current
    OVERLOAD = 1 << 5  #: load above the overload torque for the protection time: torque off


#: What each error bit means, the kind of :class:`~arm5_pin.hardware.driver.JointFault` it becomes.
ERROR_KINDS: dict[ErrorBit, str] = {
    ErrorBit.VOLTAGE: "voltage",
    ErrorBit.ANGLE: "angle_sensor",
    ErrorBit.OVERHEAT: "overheat",
    ErrorBit.OVERCURRENT: "overcurrent",
    ErrorBit.OVERLOAD: "overload",
}


class ProtocolError(InputError):
    """Bytes that are not a valid packet, or a packet that is not the answer expected.

    Attributes:
        field: What is wrong: ``header``, ``length``, ``checksum``, ``id``, ``params``, ...
    """


class ChecksumError(ProtocolError):
    """A packet whose checksum does not match its bytes (damaged on the line)."""


class PacketLengthError(ProtocolError):
    """A LENGTH byte that is too small, too large, or does not match the bytes."""


class PacketIdError(ProtocolError):
    """An ID outside 0..253 (254 is the broadcast ID), or an answer from another servo."""


class RegisterValueError(InputError):
    """A value that does not fit its register (its size or its sign-magnitude range).

    Attributes:
        field: The register's name.
    """


# ------------------------------------------------------------------------------------------
# The control table
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Register:
    """One entry of a servo's control table.

    Attributes:
        name: Its name (snake case).
        address: First byte's address.
        size: Bytes (1 or 2).
        eeprom: Kept over power cycles (written only with the lock register at 0).
        sign_bit: The sign bit of a sign-magnitude value (``None``: unsigned).
        read_only: Written by the servo only.
        unit: What one count is, for a person.
        maximum: The largest value the servo accepts, where it is below what the bytes hold.
    """

    name: str
    address: int
    size: int
    eeprom: bool = False
    sign_bit: int | None = None
    read_only: bool = False
    unit: str = ""
    maximum: int | None = None

    @property
    def lowest(self) -> int:
        """Smallest value the register holds."""
        return -((1 << self.sign_bit) - 1) if self.sign_bit is not None else 0

    @property
    def highest(self) -> int:
        """Largest value the register holds."""
        if self.maximum is not None:
            return self.maximum
        return (1 << self.sign_bit) - 1 if self.sign_bit is not None else (1 << (8 * self.size)) - 1


def _table(*regs: Register) -> dict[str, Register]:
    return {r.name: r for r in regs}


#: The STS3215's control table (its memory map, as the vendor documents it).
STS3215: dict[str, Register] = _table(
    Register("firmware_major", 0, 1, eeprom=True, read_only=True),
    Register("firmware_minor", 1, 1, eeprom=True, read_only=True),
    Register("model_number", 3, 2, eeprom=True, read_only=True),
    Register("id", 5, 1, eeprom=True, maximum=MAX_ID),
    Register("baud_rate", 6, 1, eeprom=True, unit="index into BAUD_RATES", maximum=7),
    Register("return_delay", 7, 1, eeprom=True, unit="2 us"),
    Register("response_level", 8, 1, eeprom=True),
    Register("min_angle_limit", 9, 2, eeprom=True, unit="tick", maximum=4095),
    Register("max_angle_limit", 11, 2, eeprom=True, unit="tick", maximum=4095),
    Register("max_temperature", 13, 1, eeprom=True, unit="deg C"),
    Register("max_voltage", 14, 1, eeprom=True, unit="0.1 V"),
    Register("min_voltage", 15, 1, eeprom=True, unit="0.1 V"),
    Register("max_torque", 16, 2, eeprom=True, unit="0.1 %"),
    Register("unloading_condition", 19, 1, eeprom=True),
    Register("led_alarm_condition", 20, 1, eeprom=True),
    Register("p_gain", 21, 1, eeprom=True),
    Register("d_gain", 22, 1, eeprom=True),
    Register("i_gain", 23, 1, eeprom=True),
    Register("protection_current", 28, 2, eeprom=True, unit="6.5 mA"),
    Register("homing_offset", 31, 2, eeprom=True, sign_bit=11, unit="tick"),
    Register("operating_mode", 33, 1, eeprom=True),
    Register("overload_torque", 36, 1, eeprom=True, unit="%"),
    Register("torque_enable", 40, 1),
    Register("acceleration", 41, 1, unit="100 tick/s^2"),
    Register("goal_position", 42, 2, unit="tick", maximum=4095),
    Register("goal_time", 44, 2, unit="ms"),
    Register("goal_speed", 46, 2, sign_bit=15, unit="tick/s"),
    Register("torque_limit", 48, 2, unit="0.1 %"),
    Register("lock", 55, 1),
    Register("present_position", 56, 2, read_only=True, unit="tick"),
    Register("present_speed", 58, 2, sign_bit=15, read_only=True, unit="tick/s"),
    Register("present_load", 60, 2, sign_bit=10, read_only=True, unit="0.1 %"),
    Register("present_voltage", 62, 1, read_only=True, unit="0.1 V"),
    Register("present_temperature", 63, 1, read_only=True, unit="deg C"),
    Register("status", 65, 1, read_only=True, unit="ErrorBit"),
    Register("moving", 66, 1, read_only=True),
    Register("present_current", 69, 2, read_only=True, unit="6.5 mA"),
)

#: The values of the baud-rate register (index -> bit/s).
BAUD_RATES: tuple[int, ...] = (1_000_000, 500_000, 250_000, 128_000, 115_200, 76_800, 57_600, 38_400)
#: The model number the STS3215 reports (both the 7.4 V and the 12 V versions).
STS3215_MODEL_NUMBER = 777
#: Amperes per count of the present-current register.
CURRENT_A_PER_COUNT = 0.0065
#: Volts per count of the voltage registers.
VOLT_PER_COUNT = 0.1
#: Fraction of the rated torque per count of the load and torque registers.
LOAD_PER_COUNT = 0.001

#: The feedback block one SYNC_READ brings back: present position (56) to present current (69..70).
FEEDBACK_START = STS3215["present_position"].address
FEEDBACK_SIZE = STS3215["present_current"].address + 2 - FEEDBACK_START


def encode_value(reg: Register, value: int) -> bytes:
    """``value`` as the register's bytes (little-endian; sign-magnitude where the register is).

    Raises:
        RegisterValueError: Not an integer, or outside :attr:`Register.lowest` ..
            :attr:`Register.highest` (names the register).
    """
    if isinstance(value, bool) or not isinstance(value, int):
        try:
            import numpy as np

            if isinstance(value, np.integer):
                value = int(value)
            else:
                raise TypeError
        except TypeError:
            raise RegisterValueError(reg.name, f"expected an integer, got {value!r}") from None
    if not reg.lowest <= value <= reg.highest:
        how = f"sign-magnitude, bit {reg.sign_bit} is the sign" if reg.sign_bit is not None else "unsigned"
        raise RegisterValueError(
            reg.name, f"{value} does not fit: the register holds {reg.lowest}..{reg.highest} ({how}, {reg.size} bytes)"
        )
    raw = abs(value) | (1 << reg.sign_bit) if reg.sign_bit is not None and value < 0 else value
    return raw.to_bytes(reg.size, "little")


def decode_value(reg: Register, data: bytes) -> int:
    """The register's value from its bytes (little-endian; sign-magnitude where the register is).

    Raises:
        ProtocolError: Not :attr:`Register.size` bytes.
    """
    if len(data) != reg.size:
        raise ProtocolError("params", f"{reg.name}: expected {reg.size} bytes, got {len(data)}")
    raw = int.from_bytes(data, "little")
    if reg.sign_bit is None:
        return raw
    sign = 1 << reg.sign_bit
    return -(raw & (sign - 1)) if raw & sign else raw & (sign - 1)


# ------------------------------------------------------------------------------------------
# Packets
# ------------------------------------------------------------------------------------------


def checksum(body: bytes) -> int:
    """The checksum of a packet's bytes after the header (ID .. last parameter): ``~sum & 0xFF``."""
    return ~sum(body) & 0xFF


def check_id(servo_id: object, field: str = "id", *, broadcast: bool = False) -> int:
    """``servo_id`` as an int in 0..253 (and 254, the broadcast ID, where ``broadcast``).

    Raises:
        PacketIdError: Not an integer, or out of range (named ``field``).
    """
    top = BROADCAST_ID if broadcast else MAX_ID
    if isinstance(servo_id, bool) or not isinstance(servo_id, int) or not 0 <= servo_id <= top:
        raise PacketIdError(field, f"a servo ID is an integer 0..{MAX_ID}, got {servo_id!r}")
    return servo_id


def encode_packet(servo_id: int, x: int, params: bytes = b"") -> bytes:
    """A packet: header, ID, LENGTH, ``x`` (instruction or error byte), ``params``, checksum.

    Raises:
        PacketIdError: An ID outside 0..254.
        PacketLengthError: Longer than :data:`MAX_PACKET` bytes.
    """
    check_id(servo_id, broadcast=True)
    if len(params) + OVERHEAD > MAX_PACKET:
        raise PacketLengthError(
            "length", f"{len(params)} parameter bytes make a packet over the {MAX_PACKET}-byte limit"
        )
    body = bytes((servo_id, len(params) + 2, x & 0xFF)) + bytes(params)
    return HEADER + body + bytes((checksum(body),))


@dataclass(frozen=True)
class Packet:
    """A decoded packet.

    Attributes:
        id: The servo's ID (or the broadcast ID).
        x: The instruction (from the host) or the error byte (from a servo).
        params: The parameters.
    """

    id: int
    x: int
    params: bytes = b""

    @property
    def error(self) -> int:
        """The error byte of a status packet (:class:`ErrorBit`)."""
        return self.x

    @property
    def instruction(self) -> int:
        """The instruction of an instruction packet."""
        return self.x

    def encode(self) -> bytes:
        """The packet's bytes."""
        return encode_packet(self.id, self.x, self.params)


def decode_packet(data: bytes) -> Packet:
    """Decode one whole packet.

    Raises:
        ProtocolError: No header (``header``), a LENGTH that does not match the bytes
            (:class:`PacketLengthError`), a bad checksum (:class:`ChecksumError`), an ID of 255
            (:class:`PacketIdError`).
    """
    if len(data) < OVERHEAD:
        raise PacketLengthError("length", f"a packet has at least {OVERHEAD} bytes, got {len(data)}")
    if data[:2] != HEADER:
        raise ProtocolError("header", f"a packet starts with ff ff, got {data[:2].hex(' ')}")
    if data[2] > BROADCAST_ID:
        raise PacketIdError("id", f"ID {data[2]} is outside 0..{BROADCAST_ID}")
    length = data[3]
    if length < 2 or length + 4 != len(data):
        raise PacketLengthError("length", f"LENGTH {length} does not match the packet's {len(data)} bytes")
    body = data[2:-1]
    if checksum(body) != data[-1]:
        raise ChecksumError("checksum", f"checksum 0x{data[-1]:02x}, the bytes give 0x{checksum(body):02x}")
    return Packet(data[2], data[4], bytes(data[5:-1]))


class PacketReader:
    """Splits a byte stream into packets: feed it what the port delivers.

    Bytes before a header are skipped; a packet with a bad LENGTH or checksum comes out as a
    :class:`ProtocolError` (and the reader looks for the next header after its first byte).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        #: Bytes skipped while looking for a header.
        self.skipped = 0

    def feed(self, data: bytes) -> Iterator[Packet | ProtocolError]:
        """Add bytes; yield every packet (or damaged one) they complete."""
        self._buf += data
        buf = self._buf
        while True:
            start = buf.find(HEADER)
            if start < 0:
                keep = 1 if buf[-1:] == b"\xff" else 0
                self.skipped += len(buf) - keep
                del buf[: len(buf) - keep]
                return
            if start:
                self.skipped += start
                del buf[:start]
            if len(buf) < 4:
                return
            if buf[2] == 0xFF:  # a third 0xFF: the header starts one byte later
                self.skipped += 1
                del buf[0]
                continue
            length = buf[3]
            if length < 2 or length + 4 > MAX_PACKET:
                del buf[0]
                self.skipped += 1
                yield PacketLengthError("length", f"LENGTH {length} is outside 2..{MAX_PACKET - 4}")
                continue
            end = length + 4
            if len(buf) < end:
                return
            raw = bytes(buf[:end])
            try:
                packet = decode_packet(raw)
            except ProtocolError as exc:
                del buf[0]
                self.skipped += 1
                yield exc
                continue
            del buf[:end]
            yield packet

    def pending(self) -> int:
        """Bytes held back: the start of a packet not complete yet."""
        return len(self._buf)

    def clear(self) -> None:
        """Forget held bytes."""
        self._buf.clear()


# ------------------------------------------------------------------------------------------
# Instructions
# ------------------------------------------------------------------------------------------


def _span(reg: Register | tuple[int, int]) -> tuple[int, int]:
    if isinstance(reg, Register):
        return reg.address, reg.size
    address, size = reg
    if not (0 <= address <= 0xFF and 1 <= size <= 0xFF):
        raise ProtocolError("address", f"address {address} and size {size} must be bytes (size >= 1)")
    return address, size


def ping(servo_id: int) -> bytes:
    """PING one servo (it answers with an empty status packet)."""
    return encode_packet(check_id(servo_id), Instruction.PING)


def read(servo_id: int, reg: Register | tuple[int, int]) -> bytes:
    """READ a register (or ``(address, size)`` bytes) of one servo."""
    address, size = _span(reg)
    return encode_packet(check_id(servo_id), Instruction.READ, bytes((address, size)))


def write(servo_id: int, address: int, data: bytes, *, instruction: int = Instruction.WRITE) -> bytes:
    """WRITE ``data`` from ``address`` on (``servo_id`` may be the broadcast ID)."""
    _span((address, max(1, len(data))))
    return encode_packet(check_id(servo_id, broadcast=True), instruction, bytes((address,)) + bytes(data))


def write_register(servo_id: int, reg: Register, value: int) -> bytes:
    """WRITE one register's value (encoded with :func:`encode_value`)."""
    if reg.read_only:
        raise RegisterValueError(reg.name, "is read-only")
    return write(servo_id, reg.address, encode_value(reg, value))


def reg_write(servo_id: int, address: int, data: bytes) -> bytes:
    """REG_WRITE: like WRITE, but the servo applies it on the next ACTION."""
    return write(servo_id, address, data, instruction=Instruction.REG_WRITE)


def action(servo_id: int = BROADCAST_ID) -> bytes:
    """ACTION: apply what REG_WRITE stored (every servo at once with the broadcast ID)."""
    return encode_packet(check_id(servo_id, broadcast=True), Instruction.ACTION)


def sync_write(address: int, size: int, data: Mapping[int, bytes]) -> bytes:
    """SYNC_WRITE: ``size`` bytes from ``address`` on, to each servo its own (one packet, no answer).

    Raises:
        PacketIdError: A bad ID; RegisterValueError: data of another size than ``size``.
    """
    _span((address, size))
    if not data:
        raise ProtocolError("params", "a SYNC_WRITE needs at least one servo")
    params = bytearray((address, size))
    for servo_id, chunk in data.items():
        check_id(servo_id)
        if len(chunk) != size:
            raise RegisterValueError(f"id {servo_id}", f"expected {size} data bytes, got {len(chunk)}")
        params.append(servo_id)
        params += chunk
    return encode_packet(BROADCAST_ID, Instruction.SYNC_WRITE, bytes(params))


def sync_read(address: int, size: int, ids: Iterable[int]) -> bytes:
    """SYNC_READ: ``size`` bytes from ``address`` on, from each servo (each answers in turn)."""
    _span((address, size))
    ids = [check_id(i) for i in ids]
    if not ids:
        raise ProtocolError("params", "a SYNC_READ needs at least one servo")
    if len(set(ids)) != len(ids):
        raise PacketIdError("ids", f"an ID is listed twice: {ids}")
    return encode_packet(BROADCAST_ID, Instruction.SYNC_READ, bytes((address, size, *ids)))


def status(servo_id: int, error: int = 0, params: bytes = b"") -> bytes:
    """A status packet (what a servo answers)."""
    return encode_packet(check_id(servo_id), error, params)


def errors_of(error: int) -> list[ErrorBit]:
    """The error bits set in an error byte, lowest first."""
    return [b for b in ErrorBit if error & b]


def describe_error(error: int) -> str:
    """The error byte in words, e.g. ``"overload, overheat"`` (``""`` for none)."""
    names = [ERROR_KINDS[b] for b in errors_of(error)]
    rest = error & ~sum(ErrorBit) & 0xFF
    if rest:
        names.append(f"bits 0x{rest:02x}")
    return ", ".join(names)


__all__ = [
    "BAUD_RATES",
    "BROADCAST_ID",
    "CURRENT_A_PER_COUNT",
    "ERROR_KINDS",
    "FEEDBACK_SIZE",
    "FEEDBACK_START",
    "HEADER",
    "LOAD_PER_COUNT",
    "MAX_ID",
    "MAX_PACKET",
    "STS3215",
    "STS3215_MODEL_NUMBER",
    "TICKS_PER_TURN",
    "VOLT_PER_COUNT",
    "ChecksumError",
    "ErrorBit",
    "Instruction",
    "Packet",
    "PacketIdError",
    "PacketLengthError",
    "PacketReader",
    "ProtocolError",
    "Register",
    "RegisterValueError",
    "action",
    "check_id",
    "checksum",
    "decode_packet",
    "decode_value",
    "describe_error",
    "encode_packet",
    "encode_value",
    "errors_of",
    "ping",
    "read",
    "reg_write",
    "status",
    "sync_read",
    "sync_write",
    "write",
    "write_register",
]
