"""Feetech STS/SCS serial bus servos (the STS3215 of SO-100/SO-101 arms): the protocol and
control table (:mod:`.protocol`), the bus on a serial port (:mod:`.bus`), the
:class:`~arm5_pin.hardware.driver.ServoDriver` that drives an arm's joints through them
(:mod:`.driver`), and their calibration (:mod:`.calibrate`)."""

from .bus import BusCounters, BusInputError, BusNoAnswerError, BusPortError, FeetechBus, FeetechBusError
from .calibrate import BusCalibrationError, JointCalibration, RangeRecorder, fit_joint, write_calibration
from .driver import (
    CalibrationMismatchError,
    DriverStateError,
    DuplicateIdError,
    FeetechDriver,
    FeetechDriverError,
    FeetechInputError,
    ServoFaultError,
    ServoMissingError,
    SupplyVoltageError,
    WrongModelError,
    emulated_bus,
    line_rate_hz,
)
from .protocol import (
    STS3215,
    ChecksumError,
    FeetechProtocolError,
    PacketIdError,
    PacketLengthError,
    RegisterValueError,
)

__all__ = [
    "STS3215",
    "BusCalibrationError",
    "BusCounters",
    "BusInputError",
    "BusNoAnswerError",
    "BusPortError",
    "CalibrationMismatchError",
    "ChecksumError",
    "DriverStateError",
    "DuplicateIdError",
    "FeetechBus",
    "FeetechBusError",
    "FeetechDriver",
    "FeetechDriverError",
    "FeetechInputError",
    "FeetechProtocolError",
    "JointCalibration",
    "PacketIdError",
    "PacketLengthError",
    "RangeRecorder",
    "RegisterValueError",
    "ServoFaultError",
    "ServoMissingError",
    "SupplyVoltageError",
    "WrongModelError",
    "emulated_bus",
    "fit_joint",
    "line_rate_hz",
    "write_calibration",
]
