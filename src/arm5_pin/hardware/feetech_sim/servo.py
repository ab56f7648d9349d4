"""One emulated STS3215: its control table, its EEPROM and lock, and its motion.

:class:`EmulatedServo` holds the control table (:mod:`.control_table`) as bytes and the copy
of the EEPROM area that survives a power cycle. What the host writes goes through
:meth:`EmulatedServo.write`, which behaves as the servo does:

* read-only registers (model number, firmware, present values) ignore writes;
* the lock register (55): Feetech's STS memory table says "0: write lock off, a value written
  to the EEPROM area is kept at power-off; 1: write lock on, it is not kept". With
  ``lock_policy="volatile"`` (the default, that description) a locked EEPROM write takes
  effect until the next :meth:`power_cycle`; with ``"refuse"`` a locked EEPROM write is
  ignored (what some owners report of their servos);
* the goal position is stored as written, the motion is clamped to the angle limits (9, 11);
* the homing offset (31, sign-magnitude, bit 11) shifts the reported position:
  ``present = (encoder - offset) mod 4096`` (LeRobot's ``_get_half_turn_homings`` states the
  same relation); writing 128 to torque enable makes the present position the middle, 2048
  (``CalibrationOfs`` in the vendor's ``SMS_STS.cpp``);
* torque enable 1 drives to the goal register as it stands (so a host must write the goal
  before it enables the torque, or the arm jumps to a stale goal).

The motion (:meth:`EmulatedServo.step`): with the torque on, the encoder position follows the
clamped goal as a first-order lag (time constant :data:`POSITION_TAU`), its speed limited by the
goal speed (46) or, at 0, by the servo's no-load speed scaled by the supply voltage and reduced
along the torque-speed line by the load; its acceleration limited by the acceleration register
(41, 100 steps/s^2 per unit; 0: no limit). With the torque off the position stays where it is
unless the scripted hand moves it (:mod:`.hand`). The load the servo holds (N m, about its own
axis) comes from outside (:class:`~.bus.FeetechBus` puts the arm's gravity torque there).

Status bits (65, and every status packet's error byte): voltage outside the min/max voltage
limits, temperature above the max temperature, overload (the load above the available torque for
longer than the protection time, 35), and any bits set on request (:attr:`EmulatedServo.injected`).
The bits in the unloading condition (19) switch the torque off, as the servo does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .control_table import (
    ACCELERATION_UNIT,
    CURRENT_UNIT_A,
    REGISTERS,
    STEPS_PER_TURN,
    TABLE_SIZE,
    decode_sign_magnitude,
    eeprom_bytes,
    encode_sign_magnitude,
    factory_table,
    writable_bytes,
)
from .packets import ErrorBit

#: Time constant of the position loop near the goal (s).
POSITION_TAU = 0.02
#: Steps per radian.
STEPS_PER_RAD = STEPS_PER_TURN / (2.0 * math.pi)

_WRITABLE = writable_bytes()
_EEPROM = eeprom_bytes()
_REG = REGISTERS


@dataclass(frozen=True)
class ServoSpec:
    """The servo's physical ratings (SI units).

    Attributes:
        name: Catalogue name (``STS3215``, ``STS3215-12V``).
        voltage: The supply voltage the ratings hold at (V).
        stall_torque: Torque at rest with full drive at that voltage (N m).
        no_load_speed: Speed without load at that voltage (rad/s).
        stall_current, idle_current: Currents at stall and holding without load (A).
        voltage_limits: The factory min/max voltage limit registers (0.1 V).
    """

    name: str = "STS3215"
    voltage: float = 7.4
    stall_torque: float = 19.5 * 0.0980665
    no_load_speed: float = (math.pi / 3.0) / 0.222
    stall_current: float = 2.7
    idle_current: float = 0.18
    voltage_limits: tuple[int, int] = (40, 80)


#: The two STS3215 versions (values of the project's servo catalogue, ``data/servos.toml``).
SPECS: dict[str, ServoSpec] = {
    "STS3215": ServoSpec(),
    "STS3215-12V": ServoSpec("STS3215-12V", 12.0, 30.0 * 0.0980665, (math.pi / 3.0) / 0.222, 2.7, 0.18, (90, 140)),
}


@dataclass
class ServoFaults:
    """Packet faults of one servo, for tests of a host's error handling.

    Attributes:
        silent: The servo executes instructions but sends no status packet.
        bad_checksum: Its status packets carry a wrong checksum.
        absent: The servo is unplugged: it neither executes nor answers.
    """

    silent: bool = False
    bad_checksum: bool = False
    absent: bool = False


@dataclass
class EmulatedServo:
    """One STS3215 on the emulated bus.

    Args:
        servo_id: Its ID (the ID register's value at the first start).
        spec: Its ratings.
        position: Its encoder position at the start (steps; the shaft's physical angle).
        voltage: The supply voltage (V).
        lock_policy: ``"volatile"`` or ``"refuse"`` (see the module's description).

    Attributes:
        table: The control table (bytes, what READ returns).
        saved: The EEPROM as stored in flash (what a power cycle restores).
        position: Encoder position (steps, float, not wrapped: the shaft's angle times 4096/2 pi).
        velocity: Shaft speed (steps/s).
        load_torque: The torque the servo must supply to hold still (N m, about its axis).
        voltage, temperature: Supply voltage (V) and temperature (deg C), settable.
        injected: Status bits set on request (kept until cleared).
        faults: Packet faults (:class:`ServoFaults`).
    """

    servo_id: int = 1
    spec: ServoSpec = field(default_factory=ServoSpec)
    position: float = 2048.0
    voltage: float | None = None
    lock_policy: str = "volatile"
    temperature: float = 25.0
    velocity: float = 0.0
    load_torque: float = 0.0
    injected: int = 0
    faults: ServoFaults = field(default_factory=ServoFaults)

    def __post_init__(self) -> None:
        if self.lock_policy not in ("volatile", "refuse"):
            raise ValueError(f"lock_policy: 'volatile' or 'refuse', got {self.lock_policy!r}")
        if self.voltage is None:
            self.voltage = self.spec.voltage
        self.table = factory_table()
        self.set("id", self.servo_id)
        self.set("min_voltage_limit", self.spec.voltage_limits[0])
        self.set("max_voltage_limit", self.spec.voltage_limits[1])
        self.saved = bytearray(self.table)
        self._overload_time = 0.0
        self._latched = 0
        self._pending: tuple[int, bytes] | None = None
        self._timed_speed = 0.0
        self.persist_count = 0
        self.power_cycle()

    # -- registers -----------------------------------------------------------------------
    @property
    def id(self) -> int:
        """The ID register."""
        return self.table[5]

    def get(self, name: str) -> int:
        """A register's value (decoded when it is sign-magnitude; present values up to date)."""
        r = _REG[name]
        if 56 <= r.address < 80:
            self._refresh()
        raw = int.from_bytes(self.table[r.address : r.address + r.size], "little")
        return decode_sign_magnitude(raw, r.sign_bit) if r.sign_bit is not None else raw

    def set(self, name: str, value: int, persist: bool = False) -> None:
        """Set a register directly (read-only ones included: the model number for a wrong-model test).

        With ``persist`` an EEPROM register is also stored in flash.
        """
        r = _REG[name]
        raw = encode_sign_magnitude(value, r.sign_bit) if r.sign_bit is not None else int(value)
        data = (raw & ((1 << (8 * r.size)) - 1)).to_bytes(r.size, "little")
        self.table[r.address : r.address + r.size] = data
        if persist and r.eeprom:
            self.saved[r.address : r.address + r.size] = data

    def read(self, address: int, length: int) -> bytes:
        """``length`` bytes of the table from ``address`` (the present values up to date; zeros past the end)."""
        self._refresh()
        end = address + length
        data = bytes(self.table[address : min(end, TABLE_SIZE)])
        return data + bytes(max(0, end - max(address, TABLE_SIZE)))

    def write(self, address: int, data: bytes) -> None:
        """A host's WRITE of ``data`` at ``address``: read-only bytes ignored, EEPROM bytes per the lock."""
        locked = self.table[55] != 0
        persisted = False
        for k, byte in enumerate(data):
            a = address + k
            if a >= TABLE_SIZE or not _WRITABLE[a]:
                continue
            if _EEPROM[a]:
                if locked and self.lock_policy == "refuse":
                    continue
                if not locked:
                    self.saved[a] = byte
                    persisted = True
            self.table[a] = byte
        if persisted:
            self.persist_count += 1
        end = address + len(data)
        if address <= 40 < end:
            self._torque_written(self.table[40])
        if address <= 43 and end > 42 or address <= 45 and end > 44:
            self._goal_written()

    def reg_write(self, address: int, data: bytes) -> None:
        """REG_WRITE: keep the write until ACTION."""
        self._pending = (address, bytes(data))

    def action(self) -> None:
        """ACTION: carry out the write kept by REG_WRITE (if any)."""
        if self._pending is not None:
            address, data = self._pending
            self._pending = None
            self.write(address, data)

    def factory_reset(self) -> None:
        """RESET: every register back to its factory value, the ID kept (stored in flash at once)."""
        keep = self.id
        self.table = factory_table()
        self.set("id", keep)
        self.set("min_voltage_limit", self.spec.voltage_limits[0])
        self.set("max_voltage_limit", self.spec.voltage_limits[1])
        self.saved = bytearray(self.table)
        self.power_cycle()

    def power_cycle(self) -> None:
        """Power off and on: the EEPROM from flash, the RAM at its power-up values, the goal at the position."""
        table = bytearray(self.saved)
        factory = factory_table()
        for a in range(TABLE_SIZE):
            if not _EEPROM[a]:
                table[a] = factory[a]
        self.table = table
        self.set("torque_limit", self.get("max_torque_limit"))
        self._latched = 0
        self._overload_time = 0.0
        self._pending = None
        self.velocity = 0.0
        self._refresh()
        self.set("goal_position", self.get("present_position"))

    # -- side effects of writes ------------------------------------------------------------
    def _torque_written(self, value: int) -> None:
        if value == 128:  # make the present position the middle: offset = encoder - 2048
            encoder = int(round(self.position)) % STEPS_PER_TURN
            offset = encoder - STEPS_PER_TURN // 2
            locked = self.table[55] != 0
            if not (locked and self.lock_policy == "refuse"):
                self.set("homing_offset", offset, persist=not locked)
            self.table[40] = 0
        elif value:
            self._latched = 0
            self._overload_time = 0.0
            self.table[40] = 1

    def _goal_written(self) -> None:
        goal_time = self.get("goal_time")
        if goal_time > 0:
            distance = abs(self._target() - self._present_float())
            self._timed_speed = distance / (goal_time / 1000.0)
        else:
            self._timed_speed = 0.0

    # -- state -----------------------------------------------------------------------------
    @property
    def torque_on(self) -> bool:
        """Whether the torque is enabled."""
        return self.table[40] != 0

    def _present_float(self) -> float:
        return (self.position - self.get("homing_offset")) % STEPS_PER_TURN

    def present_position(self) -> int:
        """What the present position register reads: ``(encoder - homing offset) mod 4096``."""
        return int(round(self.position - self.get("homing_offset"))) % STEPS_PER_TURN

    def _target(self) -> float:
        """The goal in present-position steps, clamped to the angle limits."""
        lo, hi = self.get("min_position_limit"), self.get("max_position_limit")
        lo, hi = min(lo, hi), max(lo, hi)
        return float(min(max(self.get("goal_position"), lo), hi))

    def _volt_scale(self) -> float:
        return max(0.0, float(self.voltage)) / self.spec.voltage

    def available_torque(self) -> float:
        """The torque the servo can give now (N m): stall torque at this voltage times the torque limit."""
        return self.spec.stall_torque * self._volt_scale() * min(self.get("torque_limit"), 1000) / 1000.0

    def status_bits(self) -> int:
        """The status register: limits exceeded now, latched overload, and bits set on request."""
        bits = self.injected | self._latched
        if not self.get("min_voltage_limit") <= self.voltage * 10.0 <= self.get("max_voltage_limit"):
            bits |= ErrorBit.VOLTAGE
        if self.temperature > self.get("max_temperature_limit"):
            bits |= ErrorBit.OVERHEAT
        return bits

    def moving(self) -> bool:
        """What the moving register (66) reads: the shaft turns, or is not yet at the goal."""
        return abs(self.velocity) > 0.5 or (self.torque_on and abs(self._target() - self._present_float()) >= 0.5)

    def at_rest(self) -> bool:
        """Whether a step would change nothing (no motion, nothing to catch up)."""
        if self.velocity != 0.0:
            return False
        if not self.torque_on:
            return True
        return abs(self._target() - self._present_float()) < 1e-6

    def _refresh(self) -> None:
        """Write the present values into the table."""
        t = self.table
        t[56:58] = self.present_position().to_bytes(2, "little")
        t[58:60] = encode_sign_magnitude(max(-32767, min(32767, int(round(self.velocity)))), 15).to_bytes(2, "little")
        torque = self.load_torque if self.torque_on else 0.0
        stall = self.spec.stall_torque * max(self._volt_scale(), 1e-9)
        load = max(-1000, min(1000, int(round(1000.0 * torque / stall))))
        t[60:62] = encode_sign_magnitude(load, 10).to_bytes(2, "little")
        t[62] = max(0, min(255, int(round(self.voltage * 10.0))))
        t[63] = max(0, min(255, int(round(self.temperature))))
        t[65] = self.status_bits()
        t[66] = 1 if self.moving() else 0
        amps = 0.0
        if self.torque_on:
            frac = min(1.0, abs(torque) / stall)
            amps = self.spec.idle_current + (self.spec.stall_current - self.spec.idle_current) * frac
        t[69:71] = min(65535, int(round(amps / CURRENT_UNIT_A))).to_bytes(2, "little")

    # -- motion ----------------------------------------------------------------------------
    def step(self, dt: float, hand_target: float | None = None, hand_speed: float = 0.0) -> None:
        """Advance the servo by ``dt`` seconds (the bus keeps ``dt`` to a few ms).

        Args:
            dt: Time step (s).
            hand_target: With the torque off, where a hand moves the shaft to (encoder steps).
            hand_speed: How fast the hand moves it (steps/s).
        """
        bits = self.status_bits()
        if self.torque_on:
            if abs(self.load_torque) > self.available_torque():
                self._overload_time += dt
                if self._overload_time > self.get("protection_time") * 0.01:
                    self._latched |= ErrorBit.OVERLOAD
                    bits |= ErrorBit.OVERLOAD
            else:
                self._overload_time = 0.0
            if bits & self.get("unloading_condition"):
                self.table[40] = 0
        if not self.torque_on:
            self.velocity = 0.0
            if hand_target is not None and hand_speed > 0.0:
                delta = hand_target - self.position
                move = min(abs(delta), hand_speed * dt)
                self.position += math.copysign(move, delta)
                self.velocity = math.copysign(move / dt, delta) if move > 0 and dt > 0 else 0.0
            return
        error = self._target() - self._present_float()
        if abs(error) < 1e-6 and self.velocity == 0.0:
            return
        speed_limit = self.spec.no_load_speed * STEPS_PER_RAD * self._volt_scale()
        stall = self.spec.stall_torque * max(self._volt_scale(), 1e-9)
        speed_limit *= max(0.05, 1.0 - min(1.0, abs(self.load_torque) / stall))
        goal_speed = abs(self.get("goal_speed")) or self._timed_speed
        if goal_speed > 0:
            speed_limit = min(speed_limit, goal_speed)
        acc = self.get("acceleration") * ACCELERATION_UNIT
        wanted = min(speed_limit, abs(error) / POSITION_TAU)
        if acc > 0:
            wanted = min(wanted, math.sqrt(2.0 * acc * abs(error)))
        wanted = math.copysign(wanted, error)
        if acc > 0:
            self.velocity += max(-acc * dt, min(acc * dt, wanted - self.velocity))
        else:
            self.velocity = wanted
        move = self.velocity * dt
        if abs(error) <= abs(self.velocity) * POSITION_TAU + 1e-9 and (acc <= 0 or abs(self.velocity) <= acc * dt * 2):
            # the linear region: the exact first-order step (no overshoot)
            move = error * (1.0 - math.exp(-dt / POSITION_TAU))
            self.velocity = move / dt if dt > 0 else 0.0
        elif (error > 0) != (error - move > 0):
            move = error
        self.position += move
        if abs(self._target() - self._present_float()) < 0.02:
            self.position += self._target() - self._present_float()
            self.velocity = 0.0
