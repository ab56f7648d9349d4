"""Feetech STS/SCS serial bus servos (the STS3215 of SO-100/SO-101 arms): the protocol and
control table, the bus on a serial port, the :class:`~arm5_pin.hardware.driver.ServoDriver`
that drives an arm's joints through them (its errors, the open-time checks, the feedback block,
the tick map and the goal block in modules of their own), and their calibration."""

from .bus import BusError, BusInputError, BusPortError, NoAnswerError
from .calibrate import BusCalibrationError
from .driver import FeetechDriver
from .errors import (
    CalibrationMismatchError,
    DriverStateError,
    DuplicateIdError,
    FeetechDriverError,
    FeetechInputError,
    ServoFaultError,
    ServoMissingError,
    SupplyVoltageError,
    WrongModelError,
)
from .protocol import ChecksumError, PacketIdError, PacketLengthError, ProtocolError, RegisterValueError

__all__ = [
    "BusCalibrationError",
    "BusError",
    "BusInputError",
    "BusPortError",
    "CalibrationMismatchError",
    "ChecksumError",
    "DriverStateError",
    "DuplicateIdError",
    "FeetechDriver",
    "FeetechDriverError",
    "FeetechInputError",
    "NoAnswerError",
    "PacketIdError",
    "PacketLengthError",
    "ProtocolError",
    "RegisterValueError",
    "ServoFaultError",
    "ServoMissingError",
    "SupplyVoltageError",
    "WrongModelError",
]
