"""The emulated Feetech bus: a pseudo-terminal that answers as one STS3215 per joint.

:class:`FeetechBus` opens a pseudo-terminal (raw mode, no echo) and serves it from a background
thread: the host's instruction packets (:mod:`.packets`) go to the emulated servos
(:mod:`.servo`), their status packets come back, as on a 1 Mbaud half-duplex bus behind a USB
adapter. A servo's position model runs on the bus's own clock (:mod:`.clock`, real time by default,
or a manual clock); with an arm whose dynamics exist, each servo holds the arm's gravity torque
(:func:`~arm5_pin.dynamics.gravity_torque`) at the measured pose, which its present load reports.

Addressing as on a real bus: a unicast instruction goes to every servo with that ID (two servos
sharing an ID both answer, and their packets collide: the bytes are ANDed as on an open-drain
line); broadcast (0xFE) goes to all and only PING is answered (by every servo, in ID order); a
SYNC_READ is answered by each listed ID in the order given; a packet with a bad checksum is not
answered. Faults on request: a servo that does not answer (:attr:`~.servo.ServoFaults.silent`),
answers with a bad checksum, is unplugged (``absent``), or reports another model number
(:meth:`FeetechBus.set_model_number`); status bits on request (:meth:`FeetechBus.inject_error`).

Joint angles and encoder steps: servo ``k`` (its slot) drives joint ``k`` of the arm; its
mounting ``(zero, direction)`` says which encoder step is the joint's zero and which way it turns
(``q = direction * (encoder - zero) * 2 pi / 4096``; default ``(2048, +1)``).

Example:
    >>> with FeetechBus(3, rate=None) as bus:
    ...     bus.servo(2).get("model_number"), bus.board_time()
    (777, 0.0)
"""

from __future__ import annotations

import json
import logging
import math
import os
import select
import threading
import time
import tty
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ...exceptions import Arm5Error, InputError
from .clock import BusClock
from .control_table import TABLE_SIZE, eeprom_bytes
from .hand import Hand
from .packets import BROADCAST_ID, MAX_ID, Instruction, Packet, PacketParser, status_packet
from .servo import SPECS, STEPS_PER_RAD, EmulatedServo, ServoFaults, ServoSpec

if TYPE_CHECKING:
    from ...description.params import ArmParams
    from ...kinematics.model import Arm

log = logging.getLogger(__name__)

#: Longest time step of the servos' motion (s of board time).
STEP = 0.002
#: A partial packet is dropped after this long without more bytes (s, the receiver's timeout).
RX_TIMEOUT = 0.05


class BusError(Arm5Error):
    """The emulated bus cannot start, or was asked for something it does not have."""


def _collide(replies: list[bytes]) -> bytes:
    """Status packets sent at the same time: an open-drain line ANDs their bytes (idle = 0xFF)."""
    if len(replies) == 1:
        return replies[0]
    out = bytearray(b"\xff" * max(len(r) for r in replies))
    for r in replies:
        for i, b in enumerate(r):
            out[i] &= b
    return bytes(out)


class FeetechBus:
    """STS3215 servos on a pseudo-terminal.

    Args:
        arm: An :class:`~arm5_pin.kinematics.model.Arm` or an
            :class:`~arm5_pin.description.params.ArmParams` (one servo per joint, the servo
            model from the description's ``[servos.<joint>] model`` when it is an STS3215 version,
            the gravity load when the arm's dynamics exist), or a number of servos.
        ids: The servos' IDs (default 1, 2, ...). Repeat an ID for a duplicated-ID test.
        mounting: Per servo ``(zero, direction)``: the encoder step of the joint's zero and
            +1 or -1 (default ``(2048, +1)``).
        initial: Joint angles at the start (rad; default 0, or the nearest limit).
        voltage: Supply voltage (V; default: the servo's rated voltage, 7.4 V or 12 V).
        rate: Board time per real time (1: real time), or ``None`` for a manual clock
            (:meth:`advance`; :meth:`wait_until` then steps it).
        lock_policy: What a locked EEPROM write does (``"volatile"`` or ``"refuse"``, see
            :mod:`.servo`).
        eeprom: Keep the servos' EEPROM in this file (JSON): read at the start when it exists
            (the IDs, offsets and limits stored there win over ``ids``), written when a servo
            stores a value and at :meth:`close`, so the next bus on the file remembers them.
        max_seconds: Stop serving after this much wall-clock time (default 1 hour).

    Attributes:
        port: The pseudo-terminal's path (open it at 1 000 000 baud, 8N1).
        servos: The servos, by slot.
        mounting: ``(zero, direction)`` per slot.
        hand: The scripted hand (:class:`~.hand.Hand`), by slot.
        clock: The bus clock.
        stats: Counts of packets by instruction name, plus ``bad_checksum`` (received) and
            ``bytes_in``/``bytes_out``.
    """

    def __init__(
        self,
        arm: Arm | ArmParams | int = 6,
        *,
        ids: Sequence[int] | None = None,
        mounting: Sequence[tuple[float, int]] | None = None,
        initial: Sequence[float] | None = None,
        voltage: float | None = None,
        rate: float | None = 1.0,
        lock_policy: str = "volatile",
        eeprom: str | Path | None = None,
        max_seconds: float = 3600.0,
    ) -> None:
        self._arm, self._dyn, specs, lower, upper = self._load_arm(arm)
        n = len(specs)
        if n < 1:
            raise InputError("arm", f"needs at least one servo, got {n}")
        ids = list(range(1, n + 1)) if ids is None else [int(i) for i in ids]
        if len(ids) != n:
            raise InputError("ids", f"needs {n} IDs (one per servo), got {len(ids)}")
        for i in ids:
            if not 0 <= i <= MAX_ID:
                raise InputError("ids", f"an ID is 0..{MAX_ID}, got {i}")
        mounting = [(2048.0, 1)] * n if mounting is None else [(float(z), int(d)) for z, d in mounting]
        if len(mounting) != n or any(d not in (1, -1) for _, d in mounting):
            raise InputError("mounting", f"needs {n} (zero step, +1 or -1) pairs, got {mounting!r}")
        if initial is None:
            q0 = np.clip(np.zeros(n), lower, upper)
        else:
            q0 = np.asarray(initial, dtype=float)
            if q0.shape != (n,) or not np.isfinite(q0).all():
                raise InputError("initial", f"needs {n} finite joint angles (rad), got {initial!r}")
        self.mounting = mounting
        self.clock = BusClock(rate)
        self.servos = [
            EmulatedServo(
                ids[k],
                specs[k],
                position=mounting[k][0] + mounting[k][1] * q0[k] * STEPS_PER_RAD,
                voltage=voltage,
                lock_policy=lock_policy,
            )
            for k in range(n)
        ]
        self.hand = Hand()
        self.eeprom = Path(eeprom) if eeprom else None
        if self.eeprom is not None and self.eeprom.exists():
            self._load_eeprom(self.eeprom)
        self.max_seconds = float(max_seconds)
        self.stats: Counter[str] = Counter()
        self.port: str | None = None
        self._parser = PacketParser()
        self._lock = threading.RLock()
        self._t = self.clock.now()
        self._persisted = self._persist_counts()
        self._master: int | None = None
        self._slave: int | None = None
        self._wake: tuple[int, int] | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._last_rx = time.monotonic()
        self._update_loads()

    # -- the arm -----------------------------------------------------------------------------
    @staticmethod
    def _load_arm(arm: object) -> tuple[object, object, list[ServoSpec], np.ndarray, np.ndarray]:
        if isinstance(arm, bool) or not isinstance(arm, int | np.integer):
            from ...description.params import ArmParams
            from ...kinematics.model import Arm

            if isinstance(arm, ArmParams):
                model = Arm(arm)
            elif isinstance(arm, Arm):
                model = Arm(arm.params)  # a model of its own: an Arm is not thread-safe
            else:
                raise InputError("arm", f"an Arm, an ArmParams or a number of servos, got {type(arm).__name__}")
            specs = []
            for servo_model in model.params.servo_models:
                name = getattr(servo_model, "name", None)
                specs.append(SPECS.get(name, SPECS["STS3215"]) if name else SPECS["STS3215"])
            dyn = None
            try:
                from ...dynamics import dynamics_of

                dyn = dynamics_of(model)
            except Arm5Error as exc:  # no usable inertials: no gravity load
                log.info("the emulated bus runs without gravity load: %s", exc)
            return model, dyn, specs, np.asarray(model.lower, float), np.asarray(model.upper, float)
        n = int(arm)
        return None, None, [SPECS["STS3215"]] * n, np.full(n, -np.inf), np.full(n, np.inf)

    def joint_positions(self) -> np.ndarray:
        """The joint angles of the servos' shafts (rad), by slot, through the mounting."""
        with self._lock:
            self._sync()
            return self._joint_angles()

    def _joint_angles(self) -> np.ndarray:
        pairs = zip(self.servos, self.mounting, strict=True)
        return np.array([d * (s.position - z) / STEPS_PER_RAD for s, (z, d) in pairs])

    def _update_loads(self) -> None:
        if self._dyn is None:
            return
        from ...dynamics import gravity_torque

        q = self._joint_angles()
        nq = self._arm.nq  # type: ignore[attr-defined]
        g = gravity_torque(self._arm, np.ascontiguousarray(q[:nq]))
        for k, s in enumerate(self.servos[:nq]):
            s.load_torque = self.mounting[k][1] * float(g[k])

    # -- the clock and the motion ------------------------------------------------------------
    def board_time(self) -> float:
        """The bus's own clock (s since the start): the clock the servos move by."""
        return self.clock.now()

    def advance(self, seconds: float) -> None:
        """Move a manual clock (``rate=None``) on by ``seconds`` and the servos with it.

        Raises:
            InputError: The clock is not manual, or ``seconds`` < 0.
        """
        with self._lock:
            self.clock.advance(seconds)
            self._sync()

    def _sync(self) -> None:
        """Run the servos' motion up to the clock's present time."""
        now = self.clock.now()
        span = now - self._t
        if span <= 0.0:
            return
        if self.hand.idle() and all(s.at_rest() for s in self.servos):
            self._t = now
            for s in self.servos:
                s.step(span)  # torque protection timers only (nothing moves)
            return
        n = min(5000, max(1, math.ceil(span / STEP)))
        dt = span / n
        for _ in range(n):
            self._update_loads()
            for k, s in enumerate(self.servos):
                target, speed = self.hand.push(k, s.position, s.torque_on, dt)
                s.step(dt, target, speed)
        self._update_loads()
        self._t = now

    def wait_until(self, predicate: Callable[[], bool], timeout: float = 5.0, poll: float = 0.002) -> bool:
        """Wait until ``predicate()`` is true or ``timeout`` seconds of board time have passed.

        The predicate runs with the servos up to date (under the bus's lock, so it may read
        them). With a manual clock this steps the clock by ``poll`` each round. Returns whether
        the predicate became true.
        """
        with self._lock:
            self._sync()
            deadline = self.clock.now() + timeout
        while True:
            with self._lock:
                self._sync()
                if predicate():
                    return True
                if self.clock.now() >= deadline:
                    return False
                if self.clock.manual:
                    self.clock.advance(poll)
                    continue
            time.sleep(poll)

    def wait_for(self, seconds: float) -> None:
        """Let ``seconds`` of board time pass (a manual clock is stepped)."""
        with self._lock:
            end = self.clock.now() + seconds
        self.wait_until(lambda: self.clock.now() >= end, timeout=seconds + 1.0)

    # -- servos and faults -------------------------------------------------------------------
    def servo(self, servo_id: int) -> EmulatedServo:
        """The (first) servo with this ID (its present values up to date).

        Raises:
            BusError: No servo has it.
        """
        with self._lock:
            self._sync()
            for s in self.servos:
                if s.id == servo_id:
                    s.read(0, 0)
                    return s
        raise BusError(f"no servo with ID {servo_id} on the bus (IDs: {[s.id for s in self.servos]})")

    def slot(self, servo_id: int) -> int:
        """The slot (joint index) of the (first) servo with this ID."""
        return self.servos.index(self.servo(servo_id))

    def fault(self, servo_id: int) -> ServoFaults:
        """The packet faults of the servo with this ID (set ``silent``, ``bad_checksum``, ``absent``)."""
        return self.servo(servo_id).faults

    def set_model_number(self, servo_id: int, model: int) -> None:
        """Make a servo report another model number (e.g. 1284, an SCS0009)."""
        with self._lock:
            self.servo(servo_id).set("model_number", model, persist=True)

    def set_voltage(self, volts: float, servo_id: int | None = None) -> None:
        """Set the supply voltage (V) of one servo or of all."""
        with self._lock:
            self._sync()
            for s in self._select(servo_id):
                s.voltage = float(volts)

    def set_temperature(self, celsius: float, servo_id: int | None = None) -> None:
        """Set the temperature (deg C) of one servo or of all."""
        with self._lock:
            self._sync()
            for s in self._select(servo_id):
                s.temperature = float(celsius)

    def inject_error(self, servo_id: int, bits: int) -> None:
        """Set status bits (:class:`~.packets.ErrorBit`) on a servo until :meth:`clear_errors`."""
        with self._lock:
            self._sync()
            self.servo(servo_id).injected |= int(bits)

    def clear_errors(self, servo_id: int | None = None) -> None:
        """Clear the status bits set on request."""
        with self._lock:
            for s in self._select(servo_id):
                s.injected = 0

    def _select(self, servo_id: int | None) -> list[EmulatedServo]:
        return list(self.servos) if servo_id is None else [self.servo(servo_id)]

    def power_cycle(self) -> None:
        """Switch the servos' supply off and on: EEPROM from flash, torque off, goal at the position."""
        with self._lock:
            self._sync()
            for s in self.servos:
                s.power_cycle()

    def move_by_hand(self, servo_id: int, positions: Sequence[float], speed: float = 1000.0, hold: float = 0.0) -> None:
        """Queue hand strokes for a torque-off servo through ``positions`` as its present position
        reads them now (steps), at ``speed`` (steps/s)."""
        with self._lock:
            s = self.servo(servo_id)
            here = s._present_float()
            targets = [s.position + (float(p) - here) for p in positions]
            self.hand.move(self.servos.index(s), targets, speed, hold)

    def move_joint_by_hand(self, slot: int, angles: Sequence[float], speed: float = 1.0, hold: float = 0.0) -> None:
        """Queue hand strokes for the joint in ``slot`` through joint ``angles`` (rad) at ``speed`` (rad/s)."""
        zero, direction = self.mounting[slot]
        with self._lock:
            self.hand.move(slot, [zero + direction * a * STEPS_PER_RAD for a in angles], speed * STEPS_PER_RAD, hold)

    # -- EEPROM file -------------------------------------------------------------------------
    def _persist_counts(self) -> list[int]:
        return [s.persist_count for s in self.servos]

    def _load_eeprom(self, path: Path) -> None:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            saved = [bytes.fromhex(h) for h in data["servos"]]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise BusError(f"{path}: not an EEPROM file of the emulated bus ({exc})") from exc
        mask = eeprom_bytes()
        for s, flash in zip(self.servos, saved, strict=False):
            if len(flash) != TABLE_SIZE:
                raise BusError(f"{path}: an EEPROM image is {len(flash)} bytes, expected {TABLE_SIZE}")
            for a in range(TABLE_SIZE):
                if mask[a]:
                    s.saved[a] = flash[a]
            s.power_cycle()

    def _save_eeprom(self) -> None:
        if self.eeprom is None:
            return
        text = json.dumps({"servos": [bytes(s.saved).hex() for s in self.servos]})
        tmp = self.eeprom.with_suffix(self.eeprom.suffix + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(self.eeprom)

    # -- packets -----------------------------------------------------------------------------
    def _reply(self, s: EmulatedServo, reply_id: int, data: bytes = b"") -> bytes | None:
        if s.faults.silent:
            return None
        pkt = status_packet(reply_id, s.status_bits(), data)
        if s.faults.bad_checksum:
            pkt = pkt[:-1] + bytes([pkt[-1] ^ 0xFF])
        return pkt

    def handle(self, pkt: Packet) -> bytes:
        """Carry out one instruction packet; return the bytes the servos send back."""
        ins = pkt.instruction
        try:
            self.stats[Instruction(ins).name] += 1
        except ValueError:
            self.stats["unknown"] += 1
            return b""
        live = [s for s in self.servos if not s.faults.absent]
        p = pkt.params
        if ins == Instruction.SYNC_WRITE:
            if len(p) >= 2 and p[1] > 0:
                address, size = p[0], p[1]
                for k in range(2, len(p) - size, size + 1):
                    for s in live:
                        if s.id == p[k]:
                            s.write(address, p[k + 1 : k + 1 + size])
            return b""
        if ins == Instruction.SYNC_READ:
            if len(p) < 2:
                return b""
            address, size = p[0], p[1]
            out = []
            for servo_id in p[2:]:
                replies = [self._reply(s, servo_id, s.read(address, size)) for s in live if s.id == servo_id]
                replies = [r for r in replies if r is not None]
                if replies:
                    out.append(_collide(replies))
            return b"".join(out)
        broadcast = pkt.id == BROADCAST_ID
        targets = live if broadcast else [s for s in live if s.id == pkt.id]
        if not targets:
            return b""
        answers: list[tuple[EmulatedServo, bytes]] = []
        if ins == Instruction.PING:
            answers = [(s, b"") for s in targets]
        elif ins == Instruction.READ:
            if len(p) < 2:
                return b""
            answers = [(s, s.read(p[0], p[1])) for s in targets]
        elif ins in (Instruction.WRITE, Instruction.REG_WRITE):
            if not p:
                return b""
            for s in targets:
                if ins == Instruction.WRITE:
                    s.write(p[0], p[1:])
                else:
                    s.reg_write(p[0], p[1:])
            answers = [(s, b"") for s in targets if s.get("response_status_level") >= 1]
        elif ins == Instruction.ACTION:
            for s in targets:
                s.action()
            answers = [(s, b"") for s in targets if s.get("response_status_level") >= 1]
        elif ins == Instruction.RESET:
            for s in targets:
                s.factory_reset()
            answers = [(s, b"") for s in targets if s.get("response_status_level") >= 1]
        if broadcast:
            if ins != Instruction.PING:
                return b""
            groups: dict[int, list[bytes]] = {}
            for s, data in answers:
                r = self._reply(s, s.id, data)
                if r is not None:
                    groups.setdefault(s.id, []).append(r)
            return b"".join(_collide(groups[i]) for i in sorted(groups))
        replies = [r for s, data in answers if (r := self._reply(s, pkt.id, data)) is not None]
        return _collide(replies) if replies else b""

    # -- serving -----------------------------------------------------------------------------
    def start(self) -> str:
        """Open the pseudo-terminal and start serving it; returns its path.

        Raises:
            BusError: The pseudo-terminal cannot be opened.
        """
        if self._thread is not None:
            assert self.port is not None
            return self.port
        try:
            master, slave = os.openpty()
        except OSError as exc:
            raise BusError(f"cannot open a pseudo-terminal: {exc}") from exc
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._wake = os.pipe()
        self.port = os.ttyname(slave)
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name=f"feetech-bus {self.port}", daemon=True)
        self._thread.start()
        log.info("emulated Feetech bus with %d servos on %s", len(self.servos), self.port)
        return self.port

    @property
    def running(self) -> bool:
        """Whether the bus is serving its port."""
        return self._thread is not None and self._thread.is_alive()

    def _serve(self) -> None:
        assert self._master is not None and self._wake is not None
        master, wake = self._master, self._wake[0]
        end = time.monotonic() + self.max_seconds
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= end:
                log.info("the emulated bus on %s stops after %g s", self.port, self.max_seconds)
                break
            try:
                ready, _, _ = select.select([master, wake], [], [], min(0.05, end - now))
            except (OSError, ValueError):
                break
            if wake in ready:
                break
            if master not in ready:
                with self._lock:
                    self._sync()
                continue
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                continue
            except OSError:
                break
            if not data:
                continue
            out = self.feed(data)
            if out:
                self._send(out)

    def feed(self, data: bytes) -> bytes:
        """Bytes from the host in, the servos' answers out (what the serving thread does per read)."""
        with self._lock:
            now = time.monotonic()
            if self._parser.pending and now - self._last_rx > RX_TIMEOUT:
                self._parser.reset()
            self._last_rx = now
            self._sync()
            self.stats["bytes_in"] += len(data)
            before = self._parser.bad_checksums
            out = b"".join(self.handle(p) for p in self._parser.feed(data))
            self.stats["bad_checksum"] += self._parser.bad_checksums - before
            self.stats["bytes_out"] += len(out)
            counts = self._persist_counts()
            if counts != self._persisted:
                self._persisted = counts
                self._save_eeprom()
            return out

    def _send(self, data: bytes) -> None:
        assert self._master is not None
        view = memoryview(data)
        while view:
            try:
                n = os.write(self._master, view)
            except BlockingIOError:
                select.select([], [self._master], [], 0.05)
                continue
            except OSError:
                return
            view = view[n:]

    def close(self) -> None:
        """Stop serving, close the pseudo-terminal and write the EEPROM file (idempotent)."""
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stop.set()
            if self._wake is not None:
                os.write(self._wake[1], b"x")
            thread.join(timeout=5.0)
        for fd in (self._master, self._slave, *(self._wake or ())):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = self._wake = None
        with self._lock:
            self._save_eeprom()

    def __enter__(self) -> FeetechBus:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
