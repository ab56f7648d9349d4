"""One Feetech bus on a serial port: instruction out, status packets back, retries, typed errors.

:class:`FeetechBus` owns the port (pyserial, 8N1, 1 Mbaud by default) and speaks
:mod:`.protocol`: it writes one instruction, reads the status packet the addressed servo
sends back (every servo of a SYNC_READ in turn), and sends it again after no answer or a
damaged one (reads and writes of absolute values are safe to repeat). A servo that stays quiet
is a :class:`NoAnswerError` naming its ID; a status packet from another ID than the one asked is
a :class:`~.protocol.PacketIdError`. One exchange runs at a time, from any thread.

Example::

    with FeetechBus("/dev/ttyUSB0") as bus:
        print(bus.read(1, STS3215["present_position"]))
"""

from __future__ import annotations

import errno
import logging
import threading
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import serial

from ..._validate import integer, positive
from ...exceptions import InputError
from ..driver import DriverError
from .protocol import (
    MAX_ID,
    STS3215,
    Packet,
    PacketIdError,
    PacketReader,
    ProtocolError,
    Register,
    RegisterValueError,
    check_id,
    decode_value,
    encode_value,
    ping,
    read,
    sync_read,
    sync_write,
    write,
)

log = logging.getLogger(__name__)

#: How long :meth:`FeetechBus.probe` listens after the first answer for a second one (s).
SETTLE = 0.01


class BusError(DriverError):
    """Base class of the errors of a Feetech bus (driver errors: the link and the servos)."""


class BusPortError(BusError, OSError):
    """The port does not exist, cannot be opened, or went away."""


class NoAnswerError(BusError, TimeoutError):
    """A servo did not answer after every retry, or answered with damaged packets only.

    Attributes:
        servo_id: The servo's ID.
        damaged: Damaged packets (bad checksum or length) came back instead of an answer.
    """

    def __init__(self, servo_id: int, message: str, damaged: bool = False) -> None:
        self.servo_id = servo_id
        self.damaged = damaged
        super().__init__(message)


class BusInputError(BusError, InputError):
    """A bad argument to the bus (a timeout, a baud rate); nothing was sent."""


@dataclass
class BusCounters:
    """What went wrong on the line so far.

    Attributes:
        packets: Status packets read.
        retries: Instructions sent again.
        timeouts: Answers that did not come in time.
        damaged: Damaged packets (checksum, length) read.
        bytes_out, bytes_in: Bytes written and read.
    """

    packets: int = 0
    retries: int = 0
    timeouts: int = 0
    damaged: int = 0
    bytes_out: int = 0
    bytes_in: int = 0


class FeetechBus:
    """A Feetech STS bus on a serial port.

    Args:
        port: The port's device (``/dev/ttyUSB0``, ``COM5``, a pseudo-terminal).
        baud: Bit rate (bit/s; the STS3215's default is 1,000,000).
        timeout: How long to wait for one status packet (s).
        retries: How often an instruction is sent again after no or a damaged answer.
        open: Open the port now (otherwise :meth:`open`).

    Raises:
        BusInputError: A bad ``baud``, ``timeout`` or ``retries``.
        BusPortError: The port cannot be opened.
    """

    def __init__(
        self, port: str, baud: int = 1_000_000, *, timeout: float = 0.05, retries: int = 2, open: bool = True
    ) -> None:
        if not isinstance(port, str) or not port:
            raise BusInputError("port", f"expected a device path, got {port!r}")
        self.port_name = port
        self.baud = integer(baud, "baud", error=BusInputError, minimum=1)
        self.timeout = positive(timeout, "timeout", error=BusInputError, unit="s", maximum=10.0)
        self.retries = integer(retries, "retries", error=BusInputError, minimum=0, maximum=20)
        self.counters = BusCounters()
        self._serial: serial.Serial | None = None
        self._reader = PacketReader()
        self._lock = threading.RLock()  # one exchange (instruction and answers) at a time
        self._write_lock = threading.Lock()  # one packet's bytes at a time
        if open:
            self.open()

    # -- the port ------------------------------------------------------------------------
    def open(self) -> None:
        """Open the port (idempotent)."""
        if self._serial is not None:
            return
        try:
            self._serial = serial.Serial(self.port_name, self.baud, timeout=self.timeout, write_timeout=1.0)
        except serial.SerialException as exc:
            missing = isinstance(exc.errno, int) and exc.errno in (errno.ENOENT, errno.ENODEV, errno.ENXIO)
            what = "does not exist" if missing else "cannot be opened"
            raise BusPortError(f"port {self.port_name!r} {what}: {exc}") from exc
        self._serial.reset_input_buffer()

    def close(self) -> None:
        """Close the port (the servos keep what they were told last)."""
        with self._lock:
            if self._serial is not None:
                try:
                    self._serial.close()
                finally:
                    self._serial = None

    @property
    def is_open(self) -> bool:
        """Whether the port is open."""
        return self._serial is not None

    def __enter__(self) -> FeetechBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _port(self) -> serial.Serial:
        if self._serial is None:
            raise BusPortError(f"the bus on {self.port_name!r} is closed")
        return self._serial

    # -- bytes ---------------------------------------------------------------------------
    def send(self, packet: bytes) -> None:
        """Write one packet (no answer is read); safe from any thread, also during another's exchange."""
        s = self._port()
        try:
            with self._write_lock:
                s.write(packet)
                s.flush()
        except (serial.SerialException, OSError) as exc:
            raise BusPortError(f"port {self.port_name!r} failed: {exc}") from exc
        self.counters.bytes_out += len(packet)

    def _read_packets(self, count: int, timeout: float, then: float | None = None) -> list[Packet | ProtocolError]:
        """Up to ``count`` packets (or damaged ones) that arrive before ``timeout`` s have passed
        without a complete packet (``then`` s after the first one, when given)."""
        s = self._port()
        out: list[Packet | ProtocolError] = []
        end = time.monotonic() + timeout
        while len(out) < count:
            left = end - time.monotonic()
            if left <= 0:
                break
            s.timeout = left
            try:
                chunk = s.read(max(1, s.in_waiting))
            except (serial.SerialException, OSError) as exc:
                raise BusPortError(f"port {self.port_name!r} failed: {exc}") from exc
            if not chunk:
                break
            self.counters.bytes_in += len(chunk)
            for item in self._reader.feed(chunk):
                out.append(item)
                if isinstance(item, Packet):
                    self.counters.packets += 1
                    # the next servo's answer gets its own time
                    end = time.monotonic() + (timeout if then is None else then)
                else:
                    self.counters.damaged += 1
        return out

    def drain(self, wait: float = 0.0) -> list[Packet | ProtocolError]:
        """Read and return whatever arrives within ``wait`` s (late answers, noise)."""
        with self._lock:
            items = self._read_packets(1 << 30, wait) if wait > 0 else []
            s = self._port()
            if s.in_waiting:
                items += list(self._reader.feed(s.read(s.in_waiting)))
            self._reader.clear()
            return items

    # -- exchanges -----------------------------------------------------------------------
    def exchange(self, packet: bytes, servo_id: int, what: str = "instruction") -> Packet:
        """Send ``packet`` to ``servo_id`` and return its status packet (sent again after no or a
        damaged answer).

        Raises:
            NoAnswerError: No valid answer after every retry (names the ID).
            PacketIdError: An answer from another servo.
        """
        with self._lock:
            damaged = 0
            for attempt in range(self.retries + 1):
                if attempt:
                    self.counters.retries += 1
                    log.debug("no valid answer from ID %d to %s, retry %d", servo_id, what, attempt)
                self._reader.clear()
                self._port().reset_input_buffer()
                self.send(packet)
                items = self._read_packets(1, self.timeout)
                got = [p for p in items if isinstance(p, Packet)]
                if not got:
                    self.counters.timeouts += not items
                    damaged += bool(items) or self._reader.pending() > 0
                    continue
                answer = got[0]
                if answer.id != servo_id:
                    raise PacketIdError(
                        "id", f"asked servo ID {servo_id} ({what}), the answer came from ID {answer.id}"
                    )
                return answer
            tries = self.retries + 1
            if damaged == tries:
                raise NoAnswerError(
                    servo_id,
                    f"servo ID {servo_id}'s answers to {what} on {self.port_name} were damaged on every try "
                    f"({tries} tries: bad checksum or length; a noisy line, a loose cable, or two servos with ID "
                    f"{servo_id})",
                    damaged=True,
                )
            raise NoAnswerError(
                servo_id,
                f"servo ID {servo_id} did not answer {what} on {self.port_name} "
                f"({tries} tries of {self.timeout * 1e3:.0f} ms)",
            )

    def ping(self, servo_id: int) -> Packet:
        """PING one servo; its (empty) status packet, whose error byte tells its state.

        Raises:
            NoAnswerError: Nothing answered.
        """
        check_id(servo_id)
        return self.exchange(ping(servo_id), servo_id, "PING")

    def probe(self, servo_id: int, wait: float | None = None, packet: bytes | None = None) -> tuple[int, bool]:
        """PING ``servo_id`` once: ``(answers, damaged)``, how many status packets came from that ID
        and whether damaged bytes came too (two servos with the same ID answer at once and garble
        each other). Waits ``wait`` s (default: the timeout) for the first answer, then
        :data:`SETTLE` s for more. ``packet``: another instruction to that ID than PING (a READ
        of a value that differs between two servos shows a duplicate that a PING may not)."""
        check_id(servo_id)
        with self._lock:
            self._reader.clear()
            self._port().reset_input_buffer()
            self.send(ping(servo_id) if packet is None else packet)
            items = self._read_packets(8, self.timeout if wait is None else wait, then=SETTLE)
            s = self._port()
            if s.in_waiting:  # bytes of a second, garbled answer
                items += list(self._reader.feed(s.read(s.in_waiting)))
            stray = self._reader.pending() > 0
            self._reader.clear()
        answers = sum(1 for p in items if isinstance(p, Packet) and p.id == servo_id)
        damaged = stray or any(isinstance(p, ProtocolError) for p in items)
        return answers, damaged

    def read_bytes(self, servo_id: int, address: int, size: int) -> Packet:
        """READ ``size`` bytes from ``address`` of one servo; the status packet (params: the bytes).

        Raises:
            NoAnswerError: Nothing answered; ProtocolError: an answer of the wrong size.
        """
        check_id(servo_id)
        for attempt in range(self.retries + 1):
            answer = self.exchange(read(servo_id, (address, size)), servo_id, f"READ {address}+{size}")
            if len(answer.params) == size:
                return answer
            self.counters.damaged += 1
            if attempt == self.retries:
                raise ProtocolError(
                    "params", f"servo ID {servo_id} answered READ {address}+{size} with {len(answer.params)} bytes"
                )
        raise AssertionError("unreachable")  # pragma: no cover

    def read(self, servo_id: int, reg: Register) -> int:
        """One register's value (decoded: sign-magnitude where the register is)."""
        return decode_value(reg, self.read_bytes(servo_id, reg.address, reg.size).params)

    def read_status(self, servo_id: int, reg: Register) -> tuple[int, int]:
        """``(value, error byte)`` of one register."""
        answer = self.read_bytes(servo_id, reg.address, reg.size)
        return decode_value(reg, answer.params), answer.error

    def write(self, servo_id: int, reg: Register, value: int) -> Packet:
        """WRITE one register and wait for the servo's status packet.

        Raises:
            RegisterValueError: ``value`` does not fit the register (nothing sent).
            NoAnswerError: Nothing answered.
        """
        data = encode_value(reg, value)
        if reg.read_only:
            raise RegisterValueError(reg.name, "is read-only")
        return self.write_bytes(servo_id, reg.address, data, what=f"WRITE {reg.name} = {value}")

    def write_bytes(self, servo_id: int, address: int, data: bytes, *, what: str = "WRITE") -> Packet:
        """WRITE raw bytes from ``address`` on and wait for the status packet."""
        check_id(servo_id)
        return self.exchange(write(servo_id, address, data), servo_id, what)

    def broadcast(self, packet: bytes) -> None:
        """Send a packet to the broadcast ID (no servo answers)."""
        with self._lock:
            self.send(packet)

    def sync_write(self, address: int, size: int, data: Mapping[int, bytes]) -> None:
        """SYNC_WRITE: every servo its own ``size`` bytes from ``address`` on, in one packet (no answer)."""
        packet = sync_write(address, size, data)
        with self._lock:
            self.send(packet)

    def sync_read(self, address: int, size: int, ids: Iterable[int]) -> dict[int, Packet]:
        """SYNC_READ ``size`` bytes from ``address`` on from every servo of ``ids``: their status
        packets by ID (the whole read sent again when one is missing or damaged).

        Raises:
            NoAnswerError: A servo did not answer after every retry (names the first missing ID).
        """
        ids = list(ids)
        packet = sync_read(address, size, ids)
        with self._lock:
            missing = ids
            damaged = False
            for attempt in range(self.retries + 1):
                if attempt:
                    self.counters.retries += 1
                self._reader.clear()
                self._port().reset_input_buffer()
                self.send(packet)
                items = self._read_packets(len(ids), self.timeout)
                got = {p.id: p for p in items if isinstance(p, Packet) and p.id in ids and len(p.params) == size}
                missing = [i for i in ids if i not in got]
                if not missing:
                    return got
                self.counters.timeouts += not items
                damaged = any(isinstance(p, ProtocolError) for p in items) or self._reader.pending() > 0
            noise = "; damaged packets came instead (bad checksum or length)" if damaged else ""
            raise NoAnswerError(
                missing[0],
                f"servo ID {missing[0]} did not answer SYNC_READ {address}+{size} on {self.port_name} "
                f"({self.retries + 1} tries; missing {missing}{noise})",
                damaged=damaged,
            )

    # -- values -------------------------------------------------------------------------
    def write_values(self, reg: Register, values: Mapping[int, int]) -> None:
        """SYNC_WRITE one register's value to several servos."""
        self.sync_write(reg.address, reg.size, {i: encode_value(reg, v) for i, v in values.items()})

    def scan(self, ids: Iterable[int] = range(MAX_ID + 1), wait: float | None = None) -> dict[int, tuple[int, bool]]:
        """PING each ID in ``ids`` (and READ the position of one that answers): ``{id: (answers,
        damaged)}`` of the IDs that answered (see :meth:`probe`)."""
        out = {}
        position = STS3215["present_position"]
        for i in ids:
            answers, damaged = self.probe(i, wait)
            if answers == 1 and not damaged:  # identical answers to a PING hide a duplicate; positions differ
                answers, damaged = self.probe(i, wait, packet=read(i, position))
                answers = max(answers, 1)
            if answers or damaged:
                out[i] = (answers, damaged)
        return out


__all__ = [
    "BusCounters",
    "BusError",
    "BusInputError",
    "BusPortError",
    "FeetechBus",
    "NoAnswerError",
]
