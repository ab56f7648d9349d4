"""The serial link to the Mega2560 firmware: frames with a sequence number, one answer per frame,
and a frame sent again after no answer or a damaged one (the firmware answers a retried frame
from its cache and never applies it twice).

:class:`FrameLink` is the bridge's (:class:`~arm5_pin.hardware.bridge.ServoBridge`) port: it
numbers the frames, lets one exchange (a frame and its answer) run at a time for any thread,
turns a NAK into :class:`~arm5_pin.hardware.bridge_errors.NakError`, and keeps the sequence
number where a process of its own can read it to write an emergency stop (:class:`EStopLine`).
"""

from __future__ import annotations

import errno
import logging
import mmap
import tempfile
import threading
import time
from dataclasses import dataclass

import serial

from .bridge_errors import NakError, NoAnswerError, PortClosedError, PortNotFoundError, command_name
from .protocol import NAK, REPLY, Command, ErrorCode, Frame, FrameReader, ProtocolError, encode_frame, parse_nak

log = logging.getLogger(__name__)

#: How far behind the bridge's newest ``seq`` (mod 256) an ESTOP frame written by another process
#: goes (:meth:`FrameLink.estop_line`): the board obeys an ESTOP whatever its seq, and a seq this
#: far behind is stale, so it never moves the board's sequence window, whichever frames of the
#: bridge are in flight (up to 63 either way).
ESTOP_LINE_BEHIND = 64


@dataclass(frozen=True)
class EStopLine:
    """What a process of its own needs to write an emergency stop on the bridge's port, without
    this process (its threads, its interpreter lock) taking any part.

    The process writes ``frames[seq[0]]`` to (a duplicate of) ``fd`` in one ``write``: the
    ESTOP frame with the seq the bridge keeps in the shared byte ``seq`` (:data:`ESTOP_LINE_BEHIND`
    behind its newest frame's), led by a 0x00 that ends whatever partial frame the board holds.

    Attributes:
        fd: The serial port's file descriptor (the bridge's own: pass a duplicate on).
        frames: The wire bytes of the ESTOP frame for every seq 0..255.
        seq_fd: A file descriptor of the shared byte (map it with ``mmap``, one byte).
        seq: The shared byte itself, mapped in this process.
    """

    fd: int
    frames: tuple[bytes, ...]
    seq_fd: int
    seq: mmap.mmap


class FrameLink:
    """Frames to the firmware and their answers on one serial port.

    Args:
        port_name: The port's name in messages (the device, or ``"sim"``).
        timeout: How long to wait for each answer (s).
        retries: How often a frame is sent again after no (or a damaged) answer.
    """

    def __init__(self, port_name: str, timeout: float, retries: int) -> None:
        self.port_name = port_name
        self.timeout = timeout
        self.retries = retries
        #: Frames sent again so far.
        self.retry_count = 0
        #: The seq of the newest frame.
        self.seq = 0
        self.serial: serial.Serial | None = None
        self._reader = FrameReader()
        self._seq_file = None  # the shared byte of estop_line(), made when first asked for
        self._seq_shared: mmap.mmap | None = None
        self._write_lock = threading.Lock()  # a seq and its frame's bytes, one writer at a time
        self._io_lock = threading.RLock()  # one exchange (frame and reply) at a time, for any thread

    def open(self, device: str, baud: int) -> None:
        """Open ``device`` at ``baud`` and end whatever partial frame the board holds.

        Raises:
            PortNotFoundError: The port does not exist or cannot be opened.
        """
        try:
            self.serial = serial.Serial(device, baud, timeout=self.timeout, write_timeout=2.0)
        except serial.SerialException as exc:
            missing = isinstance(exc.errno, int) and exc.errno in (errno.ENOENT, errno.ENODEV, errno.ENXIO)
            what = "does not exist" if missing else "cannot be opened"
            raise PortNotFoundError(f"port {device!r} {what}: {exc}") from exc
        self.serial.reset_input_buffer()
        self.serial.write(b"\x00")

    def close(self) -> None:
        """Close the port and the shared seq of :meth:`estop_line`."""
        if self.serial is not None:
            try:
                self.serial.close()
            finally:
                self.serial = None
        if self._seq_file is not None:
            self._seq_shared.close()
            self._seq_file.close()
            self._seq_file = self._seq_shared = None

    def port(self) -> serial.Serial:
        """The open port.

        Raises:
            PortClosedError: The link is closed.
        """
        if self.serial is None:
            raise PortClosedError(f"the bridge to {self.port_name!r} is closed")
        return self.serial

    def next_seq(self) -> int:
        """The seq of a new frame (the write lock held); also kept for :meth:`estop_line`."""
        self.seq = (self.seq + 1) & 0xFF
        if self._seq_shared is not None:
            self._seq_shared[0] = (self.seq - ESTOP_LINE_BEHIND) & 0xFF
        return self.seq

    def send_now(self, cmd: int) -> None:
        """Write the frame of ``cmd`` (no data) with the next seq at once, without waiting for its
        answer; safe from any thread (a waiting exchange drops the answer as another seq's).

        Raises:
            PortClosedError: The link is closed, or the port failed.
        """
        s = self.port()
        with self._write_lock:
            try:
                s.write(encode_frame(self.next_seq(), cmd))
            except (serial.SerialException, OSError) as exc:
                raise PortClosedError(f"port {self.port_name!r} failed: {exc}") from exc

    def estop_line(self) -> EStopLine:
        """The port and the ESTOP frames for a process of its own (:class:`EStopLine`); the
        shared seq is kept up to date from now on, until :meth:`close`.

        Raises:
            PortClosedError: The link is closed.
        """
        fd = self.port().fileno()
        if self._seq_shared is None:
            self._seq_file = tempfile.TemporaryFile(prefix="arm5-seq-")
            self._seq_file.write(b"\x00")
            self._seq_file.flush()
            self._seq_shared = mmap.mmap(self._seq_file.fileno(), 1)
            self._seq_shared[0] = (self.seq - ESTOP_LINE_BEHIND) & 0xFF
        frames = tuple(b"\x00" + encode_frame(seq, Command.ESTOP) for seq in range(256))
        return EStopLine(fd=fd, frames=frames, seq_fd=self._seq_file.fileno(), seq=self._seq_shared)

    def send_raw(self, data: bytes) -> None:
        """Write raw bytes to the port (for tests of the firmware's error handling)."""
        self.port().write(data)

    def read_frames(self, wait: float) -> list[Frame | ProtocolError]:
        """Every frame (or undecodable block) that arrives within ``wait`` seconds."""
        s = self.port()
        out: list[Frame | ProtocolError] = []
        end = time.monotonic() + wait
        while time.monotonic() < end:
            s.timeout = max(0.0, min(0.05, end - time.monotonic()))
            chunk = s.read(max(1, s.in_waiting))
            out += list(self._reader.feed(chunk))
        s.timeout = self.timeout
        return out

    def transact(self, cmd: int, data: bytes = b"") -> Frame:
        """Send one command and return the board's reply frame, one exchange at a time.

        Raises:
            NakError: The board refused the command.
            NoAnswerError: No valid answer after every retry.
            PortClosedError: The link is closed, or the port failed.
            ProtocolError: The reply is to another command.
        """
        with self._io_lock:
            return self._exchange(cmd, data)

    def _exchange(self, cmd: int, data: bytes) -> Frame:
        s = self.port()
        with self._write_lock:
            seq = self.next_seq()
        wire = encode_frame(seq, int(cmd), data)
        for attempt in range(self.retries + 1):
            if attempt:
                self.retry_count += 1
                level = logging.INFO if cmd == Command.HELLO else logging.WARNING
                log.log(level, "no valid answer to %s (seq %d), retry %d", command_name(cmd), seq, attempt)
            try:
                with self._write_lock:
                    s.write(wire)
                reply = self._wait_reply(s, seq)
            except (serial.SerialException, OSError) as exc:
                raise PortClosedError(f"port {self.port_name!r} failed: {exc}") from exc
            if reply is None:
                continue
            if reply.cmd == NAK:
                nak = parse_nak(reply.data)
                if nak.cmd == 0 and nak.code in (
                    ErrorCode.BAD_CRC,
                    ErrorCode.BAD_FRAME,
                    ErrorCode.BAD_LENGTH,
                    ErrorCode.OVERSIZE,
                ):
                    continue  # the frame was damaged on the way: send it again
                raise NakError(nak.cmd, nak.code, nak.detail)
            if reply.cmd != (int(cmd) | REPLY):
                raise ProtocolError("cmd", f"reply 0x{reply.cmd:02X} to command 0x{int(cmd):02X}")
            return reply
        raise NoAnswerError(
            f"no answer from {self.port_name!r} to {command_name(cmd)} after {self.retries + 1} attempts of "
            f"{self.timeout:g} s"
        )

    def _wait_reply(self, s: serial.Serial, seq: int) -> Frame | None:
        end = time.monotonic() + self.timeout
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None
            s.timeout = left
            chunk = s.read(max(1, s.in_waiting))
            if not chunk:
                return None
            for item in self._reader.feed(chunk):
                if isinstance(item, ProtocolError):
                    log.debug("damaged reply: %s", item)
                    continue
                if item.seq == seq:
                    return item
                if item.cmd == NAK and item.data[:1] == b"\x00":
                    # a frame-level NAK: the board could not read our frame (seq unknown)
                    return item
                log.debug("ignoring a stale reply (seq %d, waiting for %d)", item.seq, seq)


__all__ = ["ESTOP_LINE_BEHIND", "EStopLine", "FrameLink"]
