"""The hardware: servo calibration, the wire protocol, the serial bridge, the emulated board
and the firmware's configuration header."""

from .bridge import ServoBridge, StreamReport
from .emulator import EmulatedBoard
from .firmware_config import firmware_config_header
from .servo import ServoMap

__all__ = ["EmulatedBoard", "ServoBridge", "ServoMap", "StreamReport", "firmware_config_header"]
