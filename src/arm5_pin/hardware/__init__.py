"""The hardware: the servo driver interface, servo calibration, the wire protocol, the serial
bridge (the Mega2560 firmware's driver), the emulated board and the firmware's configuration
header; Feetech bus servos in :mod:`.feetech` and their emulated bus in :mod:`.feetech_sim`."""

from .bridge import (
    BridgeError,
    BridgeInputError,
    NakError,
    NoAnswerError,
    PortClosedError,
    PortNotFoundError,
    ServoBridge,
    StreamError,
    SupplyLimitError,
    VersionMismatchError,
)
from .calibrate import CalibrationError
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
from .emulator import EmulatedBoard, EmulatorError, ToolchainMissingError
from .firmware_config import firmware_config_header
from .first_move import FirstMoveRefused
from .ports import PortError
from .protocol import ProtocolError
from .servo import ServoMap
from .servo_model import TwinError

__all__ = [
    "BridgeError",
    "BridgeInputError",
    "CalibrationError",
    "CommandRefusedError",
    "DriverCapabilities",
    "DriverError",
    "DriverLimits",
    "DriverState",
    "EmulatedBoard",
    "EmulatorError",
    "FirstMoveRefused",
    "JointFault",
    "JointState",
    "NakError",
    "NoAnswerError",
    "PortClosedError",
    "PortError",
    "PortNotFoundError",
    "ProtocolError",
    "ServoBridge",
    "ServoDriver",
    "ServoMap",
    "ServoRangeError",
    "StreamError",
    "StreamReport",
    "SupplyLimitError",
    "ToolchainMissingError",
    "TwinError",
    "VersionMismatchError",
    "firmware_config_header",
]
