"""What is checked of the servos before anything moves: on open, that each configured servo
answers its ID alone, reports its model's number and holds the homing offset calibration left
(:func:`check_servo`); before torque goes on, that each measures a supply voltage inside its
model's range (:func:`check_supply`)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ...description.bus import BusServo
from .bus import FeetechBus
from .errors import (
    CalibrationMismatchError,
    DuplicateIdError,
    ServoMissingError,
    SupplyVoltageError,
    WrongModelError,
)
from .protocol import STS3215, STS3215_MODEL_NUMBER, VOLT_PER_COUNT, read

R = STS3215
#: The model number each catalogue bus servo reports.
MODEL_NUMBERS: dict[str, int] = {"STS3215": STS3215_MODEL_NUMBER, "STS3215-12V": STS3215_MODEL_NUMBER}


@dataclass(frozen=True)
class ServoInfo:
    """What :meth:`~arm5_pin.hardware.feetech.driver.FeetechDriver.open` found of one servo.

    Attributes:
        joint: The joint's name.
        id: The servo's ID.
        model_number: The model number it reports.
        firmware: Its firmware version (major, minor).
        homing_offset: Its homing-offset register (ticks).
        voltage: The supply voltage it measures (V).
    """

    joint: str
    id: int
    model_number: int
    firmware: tuple[int, int]
    homing_offset: int
    voltage: float


def check_servo(bus: FeetechBus, joint: str, s: BusServo, *, tries: int = 3, check_offset: bool = True) -> ServoInfo:
    """Check that ``s`` answers its ID alone, reports its model's number and (``check_offset``)
    holds the homing offset its description's calibration left; what it reports.

    Raises:
        ServoMissingError, DuplicateIdError, WrongModelError, CalibrationMismatchError: Name the
            joint, the ID and the field.
    """
    answers, damaged = 0, False
    for _ in range(tries):
        answers, damaged = bus.probe(s.id)
        if answers or damaged:
            break
    if answers == 1 and not damaged:  # two servos' answers to a PING may be the same bytes: read a position
        position = read(s.id, R["present_position"])
        for _ in range(2):  # damaged twice: not noise
            answers, damaged = bus.probe(s.id, packet=position)
            if answers == 1 and not damaged:
                break
    where = f"{joint} (ID {s.id})"
    if answers == 0 and not damaged:
        raise ServoMissingError(
            f"{where}: no servo answers ID {s.id} on {bus.port_name}: check its cable and power, and its ID "
            "(`arm5 bus scan`)",
            joint=joint,
            servo_id=s.id,
            field="id",
        )
    if answers > 1 or damaged:
        raise DuplicateIdError(
            f"{where}: more than one servo answers ID {s.id} (their answers collide); give each servo its "
            "own ID, one at a time on the bus (`arm5 bus set-id`)",
            joint=joint,
            servo_id=s.id,
            field="id",
        )
    model = bus.read(s.id, R["model_number"])
    want = MODEL_NUMBERS[s.model]
    if model != want:
        raise WrongModelError(
            f"{where}: the servo reports model number {model}, the description's {s.model} is {want}",
            joint=joint,
            servo_id=s.id,
            field="model_number",
        )
    offset = bus.read(s.id, R["homing_offset"])
    if check_offset and offset != s.homing_offset:
        raise CalibrationMismatchError(
            f"{where}: the servo's homing offset is {offset} ticks, the description's calibration left "
            f"{s.homing_offset}: the servo was recalibrated elsewhere or replaced; calibrate again "
            "(`arm5 bus calibrate --redo`)",
            joint=joint,
            servo_id=s.id,
            field="homing_offset",
        )
    fw = (bus.read(s.id, R["firmware_major"]), bus.read(s.id, R["firmware_minor"]))
    volts = bus.read(s.id, R["present_voltage"]) * VOLT_PER_COUNT
    return ServoInfo(joint, s.id, model, fw, offset, volts)


def check_supply(
    volts: np.ndarray,
    names: Sequence[str],
    servos: Sequence[BusServo],
    ranges: Sequence[tuple[float, float]],
    joints: Iterable[int] | None = None,
) -> np.ndarray:
    """``volts``, the supply voltage each servo measures (V), checked against its model's range
    ``ranges[j]`` (V) for the ``joints`` (indices; default: every joint).

    Raises:
        SupplyVoltageError: A servo's supply is outside its model's range (names the joint).
    """
    for j in range(len(servos)) if joints is None else joints:
        lo, hi = ranges[j]
        if not lo - 1e-9 <= volts[j] <= hi + 1e-9:
            s = servos[j]
            other = "STS3215-12V" if volts[j] > hi else "STS3215"
            hint = f' (a {other} servo is model = "{other}")' if s.model.startswith("STS3215") else ""
            raise SupplyVoltageError(
                f"{names[j]} (ID {s.id}): the supply measures {volts[j]:.1f} V, outside the {s.model}'s "
                f"{lo:g}..{hi:g} V{hint}: torque stays off",
                joint=names[j],
                servo_id=s.id,
                field="present_voltage",
            )
    return volts


__all__ = ["MODEL_NUMBERS", "ServoInfo", "check_servo", "check_supply"]
