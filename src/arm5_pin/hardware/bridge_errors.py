"""The errors of the serial bridge (:class:`~arm5_pin.hardware.bridge.ServoBridge`): the port, the
board's answers and refusals, and the checks of what it is asked to stream."""

from __future__ import annotations

from ..exceptions import InputError
from .driver import CommandRefusedError, DriverError
from .protocol import Command, ErrorCode


def command_name(cmd: int) -> str:
    """A command byte by its name (``STREAM``), else in hex."""
    try:
        return Command(cmd).name
    except ValueError:
        return f"command 0x{cmd:02X}"


class BridgeError(DriverError):
    """Base class of the serial bridge's errors."""


class PortNotFoundError(BridgeError, OSError):
    """The serial port does not exist or cannot be opened."""


class PortClosedError(BridgeError):
    """The bridge was used after :meth:`ServoBridge.close`, or the port went away."""


class NoAnswerError(BridgeError, TimeoutError):
    """The board did not answer a frame after every retry."""


class VersionMismatchError(BridgeError):
    """The board speaks another protocol version, or its configuration differs from the
    arm description (joint count, pulse limits): regenerate and upload the firmware."""


class NakError(BridgeError, CommandRefusedError):
    """The board refused a command.

    Attributes:
        command: The refused command.
        code: Why (:class:`~arm5_pin.hardware.protocol.ErrorCode`).
        detail: More detail: the joint index for ``OUT_OF_RANGE``.
    """

    def __init__(self, command: int, code: ErrorCode, detail: int) -> None:
        self.command = command
        self.code = code
        self.detail = detail
        name = command_name(command)
        extra = {
            ErrorCode.OUT_OF_RANGE: f" (joint {detail + 1})",
            ErrorCode.BAD_ARGUMENT: f" (the field at data offset {detail})",
            ErrorCode.STALE: " (the board has read newer frames: is another host talking to it?)",
            ErrorCode.STALE_INDEX: " (a stream index that does not grow: is another stream running?)",
        }.get(code, "")
        super().__init__(f"the board refused {name}: {code.name}{extra}")


class BridgeInputError(BridgeError, InputError):
    """A bad argument to the bridge (a duration, a rate, a timeout); nothing was sent.

    Attributes:
        field: The argument, e.g. ``duration`` or ``rate_hz``.
    """


class SupplyLimitError(BridgeInputError):
    """A stream whose predicted peak supply current exceeds the description's ``[power] current_a``
    (from the servo models and the arm's dynamics); nothing was sent.

    Attributes:
        report: The :class:`~arm5_pin.dynamics.check.TorqueReport` of the setpoints.
    """

    def __init__(self, message: str, report: object) -> None:
        self.report = report
        super().__init__("trajectory", message)


class StreamError(BridgeInputError):
    """A trajectory to stream is malformed or faster than a joint's speed limit.

    Attributes:
        field: What is wrong (``trajectory``, ``times``, ``rate_hz``, or a joint name).
    """


__all__ = [
    "BridgeError",
    "BridgeInputError",
    "NakError",
    "NoAnswerError",
    "PortClosedError",
    "PortNotFoundError",
    "StreamError",
    "SupplyLimitError",
    "VersionMismatchError",
    "command_name",
]
