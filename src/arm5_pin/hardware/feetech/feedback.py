"""The feedback block of the STS3215 (present position, speed, load, voltage, temperature,
status, moving flag, current), read from every servo with one SYNC_READ, its error bits as
:class:`~arm5_pin.hardware.driver.JointFault` and its values in SI units."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...description.bus import BusServo
from ..driver import DriverState, JointFault
from .bus import BusCounters, FeetechBus, NoAnswerError
from .errors import ServoMissingError
from .protocol import (
    CURRENT_A_PER_COUNT,
    ERROR_KINDS,
    FEEDBACK_SIZE,
    FEEDBACK_START,
    LOAD_PER_COUNT,
    STS3215,
    VOLT_PER_COUNT,
    decode_value,
    describe_error,
    errors_of,
)
from .ticks import RAD_PER_TICK

R = STS3215
#: The registers of the feedback block, in the order :func:`decode_feedback` gives them.
FEEDBACK_REGISTERS = (
    "present_position",
    "present_speed",
    "present_load",
    "present_voltage",
    "present_temperature",
    "status",
    "moving",
    "present_current",
)


@dataclass(frozen=True)
class Feedback:
    """One SYNC_READ of every servo, in the arm's joint order (raw register values).

    Attributes:
        time: When it was read (s, host monotonic clock).
        ticks: Present positions as reported (0..4095).
        speed: Present speeds (tick/s, signed).
        load: Present loads (0.1 % of the rated torque, signed).
        voltage: Supply voltages (0.1 V).
        temperature: Temperatures (deg C).
        status: Error bits (status packet's error byte | status register).
        moving: The moving flags.
        current: Currents (6.5 mA).
    """

    time: float
    ticks: np.ndarray
    speed: np.ndarray
    load: np.ndarray
    voltage: np.ndarray
    temperature: np.ndarray
    status: np.ndarray
    moving: np.ndarray
    current: np.ndarray


def decode_feedback(params: bytes) -> tuple[int, ...]:
    """The values of :data:`FEEDBACK_REGISTERS` in one servo's feedback block (raw units)."""

    def reg(name: str) -> int:
        r = R[name]
        off = r.address - FEEDBACK_START
        return decode_value(r, params[off : off + r.size])

    return tuple(reg(n) for n in FEEDBACK_REGISTERS)


def read_feedback(bus: FeetechBus, names: Sequence[str], servos: Sequence[BusServo]) -> Feedback:
    """One SYNC_READ of every servo's feedback block, in the joints' order.

    Raises:
        ServoMissingError: A servo did not answer, or its answers were damaged (names the joint).
    """
    ids = [s.id for s in servos]
    try:
        got = bus.sync_read(FEEDBACK_START, FEEDBACK_SIZE, ids)
    except NoAnswerError as exc:
        joint = next(n for n, s in zip(names, servos, strict=True) if s.id == exc.servo_id)
        what = "damaged answers to the feedback read" if exc.damaged else "no answer to the feedback read"
        raise ServoMissingError(
            f"{joint} (ID {exc.servo_id}): {what}: {exc}",
            joint=joint,
            servo_id=exc.servo_id,
            field="checksum" if exc.damaged else "present_position",
        ) from exc
    rows = np.array([decode_feedback(got[i].params) for i in ids], dtype=float)
    errors = np.array([got[i].error for i in ids], dtype=int)
    return Feedback(
        time=time.monotonic(),
        ticks=rows[:, 0],
        speed=rows[:, 1],
        load=rows[:, 2],
        voltage=rows[:, 3],
        temperature=rows[:, 4],
        status=errors | rows[:, 5].astype(int),
        moving=rows[:, 6].astype(bool),
        current=rows[:, 7],
    )


def faults_of(fb: Feedback, names: Sequence[str], servos: Sequence[BusServo]) -> tuple[JointFault, ...]:
    """The faults the error bits of ``fb`` report, one per joint and bit (the supply voltage and
    the temperature in the detail of a voltage or an overheat error)."""
    out = []
    for j, bits in enumerate(fb.status):
        for b in errors_of(int(bits)):
            detail = f"servo ID {servos[j].id} reports {describe_error(int(b))}"
            if b & 0x01:
                detail += f" (supply {fb.voltage[j] * VOLT_PER_COUNT:.1f} V)"
            if b & 0x04:
                detail += f" ({fb.temperature[j]:.0f} deg C)"
            out.append(JointFault(joint=names[j], kind=ERROR_KINDS[b], detail=detail))
    return tuple(out)


def in_si(fb: Feedback, direction: np.ndarray) -> dict[str, np.ndarray]:
    """The feedback in SI units, signed along each joint's ``direction``: ``velocity`` (rad/s),
    ``load`` (fraction of the rated torque), ``temperature`` (deg C), ``voltage`` (V),
    ``current`` (A)."""
    return {
        "velocity": direction * fb.speed * RAD_PER_TICK,
        "load": direction * fb.load * LOAD_PER_COUNT,
        "temperature": fb.temperature.copy(),
        "voltage": fb.voltage * VOLT_PER_COUNT,
        "current": fb.current * CURRENT_A_PER_COUNT,
    }


def bus_report(
    fb: Feedback,
    state: DriverState,
    servos: Sequence[BusServo],
    torque: np.ndarray,
    watchdog_trips: int,
    counters: BusCounters,
) -> dict[str, object]:
    """The bus's own report (:attr:`~arm5_pin.hardware.driver.JointState.detail`): the state,
    each servo's ID, reported tick, status bits, moving flag and torque, the watchdog's trips
    and the line's counters (for displays; control never reads it)."""
    return {
        "state": state.name,
        "ids": [s.id for s in servos],
        "ticks": [int(t) for t in fb.ticks],
        "status_bits": [int(b) for b in fb.status],
        "moving": [bool(m) for m in fb.moving],
        "torque_on": [bool(t) for t in torque],
        "watchdog_trips": watchdog_trips,
        "retries": counters.retries,
        "timeouts": counters.timeouts,
        "damaged_packets": counters.damaged,
        "packets": counters.packets,
    }


__all__ = ["FEEDBACK_REGISTERS", "Feedback", "bus_report", "decode_feedback", "faults_of", "in_si", "read_feedback"]
