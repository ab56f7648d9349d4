"""A minimal bus of STS3215-like servos on a pseudo-terminal, for the protocol and driver tests.

Each servo has a control table (bytes by address), answers PING, READ, WRITE, REG_WRITE/ACTION,
SYNC_WRITE and SYNC_READ addressed to its ID, and moves its position toward the goal at the
goal speed while its torque is on (by the host's clock). Several servos may share an ID (their
answers are written one after the other, as a collision garbles them on a real line); a servo
can be made to stay quiet, report error bits, or damage its next answers' checksum.

The packets are cut and built with arm5_pin's own codec, so the vendor SDK (an independent
client) talking to this bus checks that codec.
"""

from __future__ import annotations

import math
import os
import pty
import select
import sysconfig
import threading
import time
import tty
from pathlib import Path

from arm5_pin.hardware.feetech.protocol import (
    STS3215,
    Instruction,
    Packet,
    PacketReader,
    decode_value,
    encode_value,
    status,
)

R = STS3215


class LoopServo:
    """One servo's memory and motion."""

    def __init__(self, servo_id: int, *, model: int = 777, raw: float = 2048.0, voltage_v: float = 7.4) -> None:
        self.mem = bytearray(128)
        self.raw = float(raw)  # the shaft's position, before the homing offset (ticks)
        self.error = 0
        self.quiet = False
        self.corrupt = 0  # damage the checksum of this many answers
        self.answers = 0
        self._t = time.monotonic()
        self.set("model_number", model)
        self.set("id", servo_id)
        self.set("min_angle_limit", 0)
        self.set("max_angle_limit", 4095)
        self.set("present_voltage", round(voltage_v * 10))
        self.set("present_temperature", 31)
        self.set("lock", 1)
        self.set("goal_position", int(raw) % 4096)

    @property
    def id(self) -> int:
        return self.mem[R["id"].address]

    def get(self, name: str) -> int:
        reg = R[name]
        return decode_value(reg, bytes(self.mem[reg.address : reg.address + reg.size]))

    def set(self, name: str, value: int) -> None:
        reg = R[name]
        self.mem[reg.address : reg.address + reg.size] = encode_value(reg, int(value))

    def present(self) -> int:
        return int(round(self.raw - self.get("homing_offset"))) % 4096

    def step(self) -> None:
        now = time.monotonic()
        dt, self._t = now - self._t, now
        if not self.get("torque_enable"):
            self.set("moving", 0)
            self.set("present_speed", 0)
        else:
            goal = self.get("goal_position") + self.get("homing_offset")
            speed = self.get("goal_speed") or 3400
            d = goal - self.raw
            move = max(-speed * dt, min(speed * dt, d))
            self.raw += move
            self.set("moving", int(abs(goal - self.raw) > 1))
            self.set("present_speed", int(round(move / dt)) if dt > 0 else 0)
        self.set("present_position", self.present())
        self.set("status", self.error)

    def write(self, address: int, data: bytes) -> None:
        self.mem[address : address + len(data)] = data
        if address <= R["torque_enable"].address < address + len(data) and self.get("torque_enable"):
            self._t = time.monotonic()

    def answer(self, params: bytes = b"") -> bytes:
        self.answers += 1
        pkt = bytearray(status(self.id, self.error, params))
        if self.corrupt:
            self.corrupt -= 1
            pkt[-1] ^= 0x5A
        return bytes(pkt)


class LoopbackBus:
    """Servos behind a pseudo-terminal; :attr:`port` is the device to open.

    Use as a context manager; :attr:`received` keeps every instruction packet read.
    """

    def __init__(self, servos: list[LoopServo]) -> None:
        self.servos = servos
        self.master, slave = pty.openpty()
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        self._slave = slave
        self.reader = PacketReader()
        self.received: list[Packet] = []
        self.damaged = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def by_id(self, servo_id: int) -> list[LoopServo]:
        return [s for s in self.servos if s.id == servo_id]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        os.close(self.master)
        os.close(self._slave)

    def __enter__(self) -> LoopbackBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            r, _, _ = select.select([self.master], [], [], 0.02)
            for s in self.servos:
                s.step()
            if not r:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            for item in self.reader.feed(data):
                if isinstance(item, Packet):
                    self.received.append(item)
                    out = self._handle(item)
                    if out:
                        os.write(self.master, out)
                else:
                    self.damaged += 1

    def _handle(self, p: Packet) -> bytes:
        for s in self.servos:
            s.step()
        out = b""
        if p.instruction == Instruction.SYNC_WRITE:
            address, size = p.params[0], p.params[1]
            body = p.params[2:]
            for k in range(0, len(body), size + 1):
                for s in self.by_id(body[k]):
                    s.write(address, body[k + 1 : k + 1 + size])
            return b""
        if p.instruction == Instruction.SYNC_READ:
            address, size = p.params[0], p.params[1]
            for sid in p.params[2:]:
                for s in self.by_id(sid):
                    if not s.quiet:
                        out += s.answer(bytes(s.mem[address : address + size]))
            return out
        if p.instruction == Instruction.ACTION:
            for s in self.servos if p.id == 0xFE else self.by_id(p.id):
                if getattr(s, "pending", None):
                    s.write(*s.pending)
                    s.pending = None
            return b""
        targets = self.servos if p.id == 0xFE else self.by_id(p.id)
        for s in targets:
            if p.instruction == Instruction.PING:
                reply = b""
            elif p.instruction == Instruction.READ:
                address, size = p.params[0], p.params[1]
                reply = bytes(s.mem[address : address + size])
            elif p.instruction == Instruction.WRITE:
                s.write(p.params[0], p.params[1:])
                reply = b""
            elif p.instruction == Instruction.REG_WRITE:
                s.pending = (p.params[0], p.params[1:])
                reply = b""
            else:
                continue
            if p.id != 0xFE and not s.quiet:
                out += s.answer(reply)
        return out


def so101_servos(n: int = 6, **kwargs) -> list[LoopServo]:
    """``n`` servos with IDs 1..n."""
    return [LoopServo(i + 1, **kwargs) for i in range(n)]


SO101_URDF = (
    Path(sysconfig.get_paths()["purelib"])
    / "cmeel.prefix/share/example-robot-data/robots"
    / "so_arm_description/urdf/so101.urdf"
)
#: The SO-101's joints (the URDF's names) and the range a calibration found, in ticks around 2048.
SO101_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll", "gripper")


def so101_toml(*, calibrated: bool = True, ids=(1, 2, 3, 4, 5, 6), model: str = "STS3215", extra: str = "") -> str:
    """An SO-101 description on the Feetech bus (the URDF of example-robot-data, six joints)."""
    from arm5_pin.description import ArmParams

    chain = ArmParams.from_urdf(SO101_URDF, tip="moving_jaw_so101_v1_link")
    out = [
        '[arm]\nname = "so101"\n',
        f'[urdf]\nfile = "{SO101_URDF}"\ntip = "moving_jaw_so101_v1_link"\n',
        "[bus]\nbaud = 1000000\ntimeout_ms = 200\n",
    ]
    for j, sid in zip(chain.joints, ids, strict=True):
        rng = ""
        if calibrated:
            lo = math.floor(2048 + j.limits.lower * 4096 / (2 * math.pi)) - 4
            hi = math.ceil(2048 + j.limits.upper * 4096 / (2 * math.pi)) + 4
            rng = f"min_tick = {lo}\nmax_tick = {hi}\n"
        out.append(f'[servos.{j.name}]\nbus = "feetech"\nid = {sid}\nmodel = "{model}"\nzero_tick = 2048\n{rng}')
    return "\n".join(out) + extra


class Presses:
    """stdin for the calibration: Enter at once (the arm is in its zero pose), then Enter when the
    hand has moved every joint through its range (by the bus's state, not the wall clock)."""

    def __init__(self, bus, sweep) -> None:
        self.bus, self.sweep, self.n = bus, sweep, 0

    def __iter__(self):
        return self

    def __next__(self) -> str:
        self.n += 1
        if self.n == 1:
            return "\n"
        if self.n == 2:
            self.sweep()
            assert self.bus.wait_until(lambda: self.bus.hand.idle(), timeout=60.0), "the hand did not finish"
            return "\n"
        raise StopIteration
