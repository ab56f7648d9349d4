"""The STS3215's control table: register addresses, sizes, areas, access and factory values.

Addresses and sizes are those of Feetech's STS/SMS memory table
(http://doc.feetech.cn/#/prodinfodownload?srcType=FT-SMS-STS-emanual-229f4476422d4059abfb1cb0),
as the vendor's SMS_STS headers (``SMS_STS.h`` of ftservo's SCServo libraries: ``SMS_STS_ID 5``,
``SMS_STS_OFS_L 31``, ``SMS_STS_TORQUE_ENABLE 40``, ``SMS_STS_ACC 41``, ``SMS_STS_LOCK 55``,
``SMS_STS_PRESENT_POSITION_L 56``, ...) and LeRobot's table for the SO-100/SO-101 arms
(huggingface/lerobot, ``src/lerobot/motors/feetech/tables.py``, ``STS_SMS_SERIES_CONTROL_TABLE``)
print them; the model number 777 of the STS3215 is LeRobot's ``MODEL_NUMBER_TABLE``. Multi-byte
values are little-endian (the SDK's ``PacketHandler(0)``). Signed values are sign-magnitude with
the sign bit LeRobot's ``STS_SMS_SERIES_ENCODINGS_TABLE`` names: bit 11 for the homing offset,
bit 10 for the present load, bit 15 for goal/present position and speed.

Addresses 0..39 are the EEPROM area (kept across a power cycle when the lock register is 0 at
the time of the write), 40..79 the RAM area, 80.. the factory area (EEPROM too). Factory values
(``default``) are the STS3215's as the memory table and LeRobot's comments give them where they
say (return delay 250 = 500 us, angle limits 0..4095, 1 Mbaud, ID 1, max torque 1000); the rest
(PID gains, protection settings) are plausible values that the emulator stores but does not use.

Example:
    >>> REGISTERS["homing_offset"].address, REGISTERS["homing_offset"].size
    (31, 2)
    >>> encode_sign_magnitude(-100, 11), decode_sign_magnitude(0x864, 11)
    (2148, -100)
"""

from __future__ import annotations

from dataclasses import dataclass

from ...exceptions import InputError

#: The STS3215's model number (address 3, 2 bytes); the 7.4 V (C001) and 12 V (C018) versions share it.
MODEL_STS3215 = 777
#: Encoder steps per turn (positions 0..4095).
STEPS_PER_TURN = 4096
#: The first address of the RAM area and of the factory area.
RAM_START, FACTORY_START = 40, 80
#: Size of the emulated table (bytes); reads beyond the registers return zeros.
TABLE_SIZE = 128

#: Baud-rate register values (address 6) -> bit/s (LeRobot's ``STS_SMS_SERIES_BAUDRATE_TABLE``).
BAUD_RATES: dict[int, int] = {
    0: 1_000_000,
    1: 500_000,
    2: 250_000,
    3: 128_000,
    4: 115_200,
    5: 57_600,
    6: 38_400,
    7: 19_200,
}


@dataclass(frozen=True)
class Register:
    """One register of the control table.

    Attributes:
        name: Snake-case name (LeRobot's name, lower case).
        address: First byte's address.
        size: Bytes (1 or 2, little-endian).
        writable: Whether the host may write it (read-only registers ignore writes).
        default: Factory value (for the present values: the value at power-up).
        sign_bit: The sign bit of a sign-magnitude value, or ``None`` for an unsigned one.
    """

    name: str
    address: int
    size: int
    writable: bool
    default: int = 0
    sign_bit: int | None = None

    @property
    def eeprom(self) -> bool:
        """Whether the register lies in the EEPROM area (or the factory area)."""
        return self.address < RAM_START or self.address >= FACTORY_START


_R = Register
#: Every register of the STS3215, by name.
REGISTERS: dict[str, Register] = {
    r.name: r
    for r in (
        # EEPROM, read-only
        _R("firmware_major_version", 0, 1, False, 3),
        _R("firmware_minor_version", 1, 1, False, 10),
        _R("model_number", 3, 2, False, MODEL_STS3215),
        # EEPROM, read-write
        _R("id", 5, 1, True, 1),
        _R("baud_rate", 6, 1, True, 0),
        _R("return_delay_time", 7, 1, True, 250),  # 2 us per unit
        _R("response_status_level", 8, 1, True, 1),  # 0: answer PING and READ only
        _R("min_position_limit", 9, 2, True, 0),
        _R("max_position_limit", 11, 2, True, 4095),
        _R("max_temperature_limit", 13, 1, True, 70),  # deg C
        _R("max_voltage_limit", 14, 1, True, 80),  # 0.1 V
        _R("min_voltage_limit", 15, 1, True, 40),  # 0.1 V
        _R("max_torque_limit", 16, 2, True, 1000),  # 0.1 % of the stall torque
        _R("phase", 18, 1, True, 0),
        _R("unloading_condition", 19, 1, True, 0x2C),  # status bits that switch the torque off
        _R("led_alarm_condition", 20, 1, True, 0x2F),
        _R("p_coefficient", 21, 1, True, 32),
        _R("d_coefficient", 22, 1, True, 32),
        _R("i_coefficient", 23, 1, True, 0),
        _R("minimum_startup_force", 24, 2, True, 16),
        _R("cw_dead_zone", 26, 1, True, 1),
        _R("ccw_dead_zone", 27, 1, True, 1),
        _R("protection_current", 28, 2, True, 500),
        _R("angular_resolution", 30, 1, True, 1),
        _R("homing_offset", 31, 2, True, 0, sign_bit=11),
        _R("operating_mode", 33, 1, True, 0),  # 0: position servo
        _R("protective_torque", 34, 1, True, 20),
        _R("protection_time", 35, 1, True, 200),  # 10 ms per unit
        _R("overload_torque", 36, 1, True, 80),
        _R("velocity_p_coefficient", 37, 1, True, 10),
        _R("over_current_protection_time", 38, 1, True, 200),
        _R("velocity_i_coefficient", 39, 1, True, 200),
        # RAM, read-write
        _R("torque_enable", 40, 1, True, 0),  # 128: make the present position the middle (2048)
        _R("acceleration", 41, 1, True, 0),  # 100 steps/s^2 per unit; 0: the highest
        _R("goal_position", 42, 2, True, 0, sign_bit=15),
        _R("goal_time", 44, 2, True, 0),  # ms
        _R("goal_speed", 46, 2, True, 0, sign_bit=15),  # steps/s; 0: the highest
        _R("torque_limit", 48, 2, True, 1000),  # 0.1 %; set from max_torque_limit at power-up
        _R("lock", 55, 1, True, 1),
        # RAM, read-only
        _R("present_position", 56, 2, False, 0, sign_bit=15),
        _R("present_speed", 58, 2, False, 0, sign_bit=15),  # steps/s
        _R("present_load", 60, 2, False, 0, sign_bit=10),  # 0.1 % of the stall torque
        _R("present_voltage", 62, 1, False, 74),  # 0.1 V
        _R("present_temperature", 63, 1, False, 25),  # deg C
        _R("status", 65, 1, False, 0),  # ErrorBit flags
        _R("moving", 66, 1, False, 0),
        _R("present_current", 69, 2, False, 0),  # 6.5 mA per unit
        # factory area (EEPROM)
        _R("moving_velocity_threshold", 80, 1, True, 1),
        _R("dts", 81, 1, True, 1),
        _R("velocity_unit_factor", 82, 1, True, 1),
        _R("hts", 83, 1, True, 0),
        _R("maximum_velocity_limit", 84, 1, True, 0),
        _R("maximum_acceleration", 85, 1, True, 254),
        _R("acceleration_multiplier", 86, 1, True, 0),
    )
}
#: The register starting at each address.
BY_ADDRESS: dict[int, Register] = {r.address: r for r in REGISTERS.values()}

#: Amps per unit of the present current register (6.5 mA).
CURRENT_UNIT_A = 0.0065
#: Steps/s^2 per unit of the acceleration register.
ACCELERATION_UNIT = 100.0


def writable_bytes() -> bytes:
    """A 0/1 mask of the table's bytes that the host may write."""
    mask = bytearray(TABLE_SIZE)
    for r in REGISTERS.values():
        if r.writable:
            mask[r.address : r.address + r.size] = b"\x01" * r.size
    return bytes(mask)


def eeprom_bytes() -> bytes:
    """A 0/1 mask of the table's EEPROM (and factory) bytes."""
    mask = bytearray(TABLE_SIZE)
    for r in REGISTERS.values():
        if r.eeprom:
            mask[r.address : r.address + r.size] = b"\x01" * r.size
    return bytes(mask)


def factory_table() -> bytearray:
    """The control table as it leaves the factory (every register at its default)."""
    table = bytearray(TABLE_SIZE)
    for r in REGISTERS.values():
        table[r.address : r.address + r.size] = r.default.to_bytes(r.size, "little")
    return table


def encode_sign_magnitude(value: int, sign_bit: int) -> int:
    """``value`` as sign-magnitude with the sign at ``sign_bit`` (the magnitude in the bits below).

    Raises:
        InputError: The magnitude does not fit below the sign bit (e.g. 2114 for bit 11).
    """
    value = int(value)
    limit = (1 << sign_bit) - 1
    if abs(value) > limit:
        raise InputError("value", f"magnitude {abs(value)} exceeds {limit} (sign bit {sign_bit})")
    return (-value | (1 << sign_bit)) if value < 0 else value


def decode_sign_magnitude(raw: int, sign_bit: int) -> int:
    """The signed value of a sign-magnitude register (bits above the sign bit are ignored)."""
    magnitude = raw & ((1 << sign_bit) - 1)
    return -magnitude if raw & (1 << sign_bit) else magnitude
