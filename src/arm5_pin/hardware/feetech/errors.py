"""The errors of the Feetech driver: each names the joint, its servo's ID and the register or
setting at fault."""

from __future__ import annotations

from collections.abc import Sequence

from ...exceptions import InputError
from ..driver import JointFault
from .bus import BusError


class FeetechDriverError(BusError):
    """Base class of the errors of the Feetech driver that name a joint.

    Attributes:
        joint: The joint's name (``None`` where no single joint is to blame).
        servo_id: Its servo's ID.
        field: The register or setting at fault (``model_number``, ``present_voltage``, ...).
    """

    def __init__(self, message: str, *, joint: str | None = None, servo_id: int | None = None, field: str = "") -> None:
        self.joint = joint
        self.servo_id = servo_id
        self.field = field
        super().__init__(message)


class ServoMissingError(FeetechDriverError):
    """A configured servo does not answer its ID."""


class DuplicateIdError(FeetechDriverError):
    """More than one servo answers one ID (their answers collide on the line)."""


class WrongModelError(FeetechDriverError):
    """A servo reports another model number than its description's model."""


class CalibrationMismatchError(FeetechDriverError):
    """A servo's homing-offset register is not what calibration left: it was recalibrated
    elsewhere or replaced."""


class SupplyVoltageError(FeetechDriverError):
    """The supply voltage a servo measures is outside its model's range (torque stays off)."""


class DriverStateError(FeetechDriverError):
    """A command the driver's state does not allow (a move with torque off, after an E-STOP)."""


class ServoFaultError(FeetechDriverError):
    """A servo reported an error (overload, overheat, voltage, ...): the motion stopped.

    Attributes:
        faults: Every fault reported.
    """

    def __init__(self, faults: Sequence[JointFault], ids: dict[str, int]) -> None:
        self.faults = tuple(faults)
        first = self.faults[0]
        what = "; ".join(f"{f.joint} (ID {ids.get(f.joint)}): {f.kind}" for f in self.faults)
        super().__init__(
            f"the motion stopped: {what}. The other servos hold where they are; enable() re-arms once the "
            "fault has cleared",
            joint=first.joint,
            servo_id=ids.get(first.joint),
            field="status",
        )


class FeetechInputError(FeetechDriverError, InputError):
    """A bad argument (a duration, a rate, a trajectory); nothing was sent.

    Attributes:
        field: The argument.
    """

    def __init__(self, field: str, message: str) -> None:
        InputError.__init__(self, field, message)
        self.joint = None
        self.servo_id = None


__all__ = [
    "CalibrationMismatchError",
    "DriverStateError",
    "DuplicateIdError",
    "FeetechDriverError",
    "FeetechInputError",
    "ServoFaultError",
    "ServoMissingError",
    "SupplyVoltageError",
    "WrongModelError",
]
