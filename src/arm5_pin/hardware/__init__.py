"""The hardware: the servo driver interface, servo calibration, the wire protocol, the serial
bridge (the Mega2560 firmware's driver), the emulated board and the firmware's configuration
header."""

from .bridge import ServoBridge
from .driver import (
    CommandRefusedError,
    DriverCapabilities,
    DriverError,
    DriverLimits,
    DriverState,
    JointFault,
    JointState,
    ServoDriver,
    ServoRangeError,
    StreamReport,
)
from .emulator import EmulatedBoard
from .firmware_config import firmware_config_header
from .servo import ServoMap

__all__ = [
    "CommandRefusedError",
    "DriverCapabilities",
    "DriverError",
    "DriverLimits",
    "DriverState",
    "EmulatedBoard",
    "JointFault",
    "JointState",
    "ServoBridge",
    "ServoDriver",
    "ServoMap",
    "ServoRangeError",
    "StreamReport",
    "firmware_config_header",
]
