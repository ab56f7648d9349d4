"""Calibration of bus servos with their own feedback: the zero pose, the range, offsets that fit.

With torque off, a person puts the arm in a known pose (the URDF's zero, or any pose whose joint
angles they give: the pose held is rarely the zero), then moves each joint by hand through its
whole range while :class:`RangeRecorder` samples every servo (one SYNC_READ per sample) and
records each joint's lowest and highest position. Positions are unwrapped from sample to sample,
so a range that passes the servo's 4095 -> 0 seam is still one range.

:func:`fit_joint` turns the recording into the description's numbers for a joint:

* the servo's position register reads ``present = (raw - homing_offset) mod 4096``; the homing
  offset is sign-magnitude with bit 11 the sign, so only -2047..2047 can be stored. The offset
  that puts the middle of the range at tick 2048 is reduced modulo 4096 into what the register
  holds, so the range lies inside 0..4095 after it, whatever offset earlier calibrations left
  (no "Magnitude 2114 exceeds 2047", no position + offset beyond 0..4095);
* a range that cannot be put inside 0..4095 (a whole turn), or a calibration kept off the
  servos (``write_servo=False``), keeps the offset on the host: the servo's register stays as
  it is, and ``min_tick``/``max_tick`` may run past 0..4095 (the driver unwraps);
* ``zero_tick`` is the tick of the joint's zero angle (the held pose's tick minus its angle),
  and the joint limits are the measured range less a margin, inside the URDF's limits.

:func:`write_calibration` writes the numbers into the description file (``[servos.<joint>]``
and ``[limits.<joint>]``; comments and layout kept) after checking that the result is still a
valid description; :func:`store_on_servo` writes the homing offset and the min/max angle-limit
registers into the servo's EEPROM (lock register opened, then closed) and reads them back.

Example:
    >>> c = fit_joint("wrist_roll", raw_zero=3900, raw_min=3000, raw_max=4700, old_offset=0, urdf=(-3.0, 3.0))
    >>> c.homing_offset, c.min_tick, c.max_tick, c.zero_tick, c.on_servo
    (1802, 1221, 2875, 2098.0, True)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...description.bus import HOMING_OFFSET_RANGE, TICKS_PER_TURN, BusServo
from ...description.params import ArmParams
from ...description.toml_edit import TomlDocument
from ...exceptions import InputError
from .bus import FeetechBus
from .protocol import STS3215, decode_value

R = STS3215
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_TURN
#: Margin kept off each end of a measured range (rad): commands stay off the hard stops.
DEFAULT_MARGIN = math.radians(2.0)
#: A joint that moved less than this while its range was recorded (ticks) was not moved.
MIN_SPAN_TICKS = 40


class BusCalibrationError(InputError):
    """A calibration that is refused (a joint not moved, a zero outside the range, a result that
    is not a valid description); ``field`` names the joint or the setting."""


@dataclass(frozen=True)
class JointCalibration:
    """One joint's calibration, in the ticks the servo reports after :attr:`homing_offset`.

    Attributes:
        joint: The joint's name.
        homing_offset: The homing-offset register's value (ticks, -2047..2047).
        on_servo: Whether the offset is meant for the servo's register (else kept on the host:
            the register stays at :attr:`homing_offset` as it was).
        zero_tick: The tick at the joint's zero angle.
        min_tick, max_tick: The usable range (ticks; the measured range less the margin).
        direction: +1 or -1.
        lower, upper: The joint limits (rad): the range's angles inside the URDF's limits.
        measured: The range as recorded, before the margin (ticks).
    """

    joint: str
    homing_offset: int
    on_servo: bool
    zero_tick: float
    min_tick: int
    max_tick: int
    direction: int
    lower: float
    upper: float
    measured: tuple[int, int]

    @property
    def registers_fit(self) -> bool:
        """Whether the range lies inside 0..4095 (the angle-limit registers can hold it)."""
        return 0 <= self.min_tick and self.max_tick <= TICKS_PER_TURN - 1

    def describe(self) -> str:
        """One line for a person."""
        where = "on the servo" if self.on_servo else "kept on the host"
        return (
            f"{self.joint}: ticks {self.min_tick}..{self.max_tick}, zero at {self.zero_tick:.0f}, "
            f"{math.degrees(self.lower):.1f}..{math.degrees(self.upper):.1f} deg, homing offset "
            f"{self.homing_offset} ({where}), direction {self.direction:+d}"
        )


def _reduce(offset: int) -> int:
    """``offset`` modulo 4096 into -2048..2047."""
    return (offset + 2048) % TICKS_PER_TURN - 2048


def fit_joint(
    joint: str,
    *,
    raw_zero: float,
    raw_min: float,
    raw_max: float,
    old_offset: int = 0,
    zero_angle: float = 0.0,
    direction: int = 1,
    urdf: tuple[float, float] | None = None,
    margin: float = DEFAULT_MARGIN,
    write_servo: bool = True,
) -> JointCalibration:
    """A joint's calibration from its recording, in raw ticks (before any homing offset, unwrapped).

    Args:
        joint: The joint's name (for the messages).
        raw_zero: The raw tick of the held pose.
        raw_min, raw_max: The lowest and highest raw tick of the recording.
        old_offset: The servo's homing-offset register now (kept when the offset stays on the host).
        zero_angle: The joint's angle in the held pose (rad; 0 for the URDF's zero pose).
        direction: +1 when the tick grows with the joint angle, -1 reversed.
        urdf: The URDF's limits (rad): the joint limits stay inside them.
        margin: Kept off each end of the range (rad).
        write_servo: Put the offset on the servo; ``False`` keeps it on the host.

    Raises:
        BusCalibrationError: The joint hardly moved, the range is more than a turn, the held pose
            is outside the range, or nothing is left inside the URDF's limits.
    """
    if direction not in (1, -1):
        raise BusCalibrationError(f"{joint}.direction", f"must be 1 or -1, got {direction!r}")
    lo, hi = float(raw_min), float(raw_max)
    if hi - lo < MIN_SPAN_TICKS:
        raise BusCalibrationError(
            joint,
            f"moved only {hi - lo:.0f} ticks ({math.degrees((hi - lo) * RAD_PER_TICK):.1f} deg): move it by "
            "hand through its whole range while the range is recorded",
        )
    if hi - lo > TICKS_PER_TURN - 1:
        raise BusCalibrationError(joint, f"moved {hi - lo:.0f} ticks, more than one turn: a joint has stops")
    if not lo - 1 <= raw_zero <= hi + 1:
        raise BusCalibrationError(
            joint,
            f"the held pose (tick {raw_zero:.0f}) is outside the recorded range {lo:.0f}..{hi:.0f}: record "
            "the zero pose first, then move the joint from there through its range",
        )
    if write_servo:
        centre = _reduce(round((lo + hi) / 2) - TICKS_PER_TURN // 2)
        offset = max(HOMING_OFFSET_RANGE[0], min(HOMING_OFFSET_RANGE[1], centre))  # -2048 -> -2047
        on_servo = True
    else:
        offset, on_servo = int(old_offset), False
    pmin = lo - offset
    k = math.floor(pmin / TICKS_PER_TURN)
    shift = offset + k * TICKS_PER_TURN  # present = raw - shift on this joint's range
    if write_servo and hi - shift > TICKS_PER_TURN - 1:  # the reduction cost a tick: keep it on the host
        offset, on_servo = int(old_offset), False
        shift = offset + math.floor((lo - offset) / TICKS_PER_TURN) * TICKS_PER_TURN
    m = margin / RAD_PER_TICK
    tmin, tmax = math.ceil(lo - shift + m), math.floor(hi - shift - m)
    if tmax <= tmin:
        raise BusCalibrationError(joint, f"the range {lo:.0f}..{hi:.0f} is no wider than the margins")
    zero_tick = raw_zero - shift - direction * zero_angle / RAD_PER_TICK

    def angle(t: float) -> float:
        return direction * (t - zero_tick) * RAD_PER_TICK

    lower, upper = sorted((angle(tmin), angle(tmax)))
    if urdf is not None:
        lower, upper = max(lower, urdf[0]), min(upper, urdf[1])
        if lower >= upper:
            raise BusCalibrationError(
                joint,
                f"the measured range {math.degrees(lower):.1f}..{math.degrees(upper):.1f} deg does not overlap "
                f"the URDF's {math.degrees(urdf[0]):.1f}..{math.degrees(urdf[1]):.1f} deg: check the zero pose and "
                "the direction",
            )
    return JointCalibration(
        joint=joint,
        homing_offset=int(offset),
        on_servo=on_servo,
        zero_tick=round(zero_tick, 3),
        min_tick=int(tmin),
        max_tick=int(tmax),
        direction=direction,
        lower=lower,
        upper=upper,
        measured=(round(lo - shift), round(hi - shift)),
    )


class RangeRecorder:
    """Samples every servo's position (one SYNC_READ) and records unwrapped raw ticks.

    Args:
        bus: The open bus.
        ids: The servos' IDs, in joint order.
        offsets: Each servo's homing-offset register now (ticks): raw = present + offset.
    """

    def __init__(self, bus: FeetechBus, ids: Sequence[int], offsets: Sequence[int]) -> None:
        self.bus = bus
        self.ids = list(ids)
        self.offsets = np.asarray(offsets, dtype=float)
        self.last: np.ndarray | None = None
        self.low: np.ndarray | None = None
        self.high: np.ndarray | None = None
        self.samples = 0

    def read_raw(self) -> np.ndarray:
        """The servos' positions now, as raw ticks 0..4095 (the homing offsets added back)."""
        reg = R["present_position"]
        got = self.bus.sync_read(reg.address, reg.size, self.ids)
        present = np.array([decode_value(reg, got[i].params) for i in self.ids], dtype=float)
        return np.mod(present + self.offsets, TICKS_PER_TURN)

    def start(self) -> np.ndarray:
        """Begin at the pose held now (its raw ticks, the reference of the unwrapping)."""
        self.last = self.read_raw()
        self.low, self.high = self.last.copy(), self.last.copy()
        self.samples = 1
        return self.last.copy()

    def sample(self) -> np.ndarray:
        """One sample: the unwrapped raw ticks now (the lowest and highest so far are updated)."""
        if self.last is None:
            return self.start()
        raw = self.read_raw()
        step = np.mod(raw - self.last + TICKS_PER_TURN / 2, TICKS_PER_TURN) - TICKS_PER_TURN / 2
        self.last = self.last + step
        self.low = np.minimum(self.low, self.last)
        self.high = np.maximum(self.high, self.last)
        self.samples += 1
        return self.last.copy()

    def record(self, until: Callable[[], bool], period: float = 0.02, on_sample=None) -> None:
        """Sample every ``period`` s until ``until()`` is true (``on_sample(ticks)`` after each)."""
        while not until():
            t = time.monotonic()
            ticks = self.sample()
            if on_sample is not None:
                on_sample(ticks)
            time.sleep(max(0.0, period - (time.monotonic() - t)))


def read_offsets(bus: FeetechBus, ids: Iterable[int]) -> list[int]:
    """Each servo's homing-offset register (ticks)."""
    return [bus.read(i, R["homing_offset"]) for i in ids]


def store_on_servo(bus: FeetechBus, servo_id: int, cal: JointCalibration) -> None:
    """Write the homing offset (and, where the range lies in 0..4095, the min/max angle-limit
    registers) into the servo's EEPROM: torque off, lock open, write, lock closed, read back.

    Raises:
        BusCalibrationError: A register reads back another value.
    """
    writes = [("homing_offset", cal.homing_offset)] if cal.on_servo else []
    if cal.registers_fit:
        writes += [("min_angle_limit", cal.min_tick), ("max_angle_limit", cal.max_tick)]
    else:
        writes += [("min_angle_limit", 0), ("max_angle_limit", TICKS_PER_TURN - 1)]
    bus.write(servo_id, R["torque_enable"], 0)
    bus.write(servo_id, R["lock"], 0)
    try:
        for name, value in writes:
            bus.write(servo_id, R[name], value)
    finally:
        bus.write(servo_id, R["lock"], 1)
    for name, value in writes:
        got = bus.read(servo_id, R[name])
        if got != value:
            raise BusCalibrationError(
                f"{cal.joint}.{name}", f"servo ID {servo_id} reads back {got}, {value} was written"
            )


def write_calibration(path: str | Path, cals: Iterable[JointCalibration], *, dry_run: bool = False) -> ArmParams:
    """Write calibrations into the description file: ``zero_tick``, ``min_tick``, ``max_tick``,
    ``homing_offset`` and ``direction`` in ``[servos.<joint>]``, ``lower_deg``/``upper_deg`` in
    ``[limits.<joint>]`` (comments and layout kept, through
    :class:`~arm5_pin.description.toml_edit.TomlDocument`). The new text is checked as a
    description before anything is written, and written atomically (``dry_run``: only
    checked); returns it.

    Raises:
        BusCalibrationError: A joint without a ``[servos.<joint>]`` table, or an invalid result.
    """
    path = Path(path)
    doc = TomlDocument.read(path)
    servos = doc.get("servos", None)
    if not isinstance(servos, dict):
        raise BusCalibrationError("servos", f"{path} has no [servos.<joint>] tables")
    for c in cals:
        if c.joint not in servos:
            raise BusCalibrationError(c.joint, f"no [servos.{c.joint}] in {path}")
        for key, value in (
            ("direction", c.direction),
            ("zero_tick", float(c.zero_tick)),
            ("min_tick", c.min_tick),
            ("max_tick", c.max_tick),
            ("homing_offset", c.homing_offset),
        ):
            doc.set(("servos", c.joint, key), value)
        doc.set(("limits", c.joint, "lower_deg"), round(math.degrees(c.lower), 4))
        doc.set(("limits", c.joint, "upper_deg"), round(math.degrees(c.upper), 4))
    checked: list[ArmParams] = []

    def check(text: str) -> None:
        try:
            checked.append(ArmParams.from_toml(text, source=str(path)))
        except ValueError as exc:
            raise BusCalibrationError("calibration", f"the calibrated description would be invalid: {exc}") from exc

    if dry_run:
        check(doc.text())
    else:
        doc.write(check=check)
    return checked[0]


def urdf_limits(params: ArmParams) -> list[tuple[float, float]]:
    """Each joint's limits as its URDF (or DH row) gives them, before ``[limits.<joint>]`` (rad)."""
    if params.urdf is not None:
        by = {j.name: (j.lower, j.upper) for j in params.urdf.joints}
        return [by[n] for n in params.joint_names]
    return [(j.limits.lower, j.limits.upper) for j in params.joints]


def check_stored(bus: FeetechBus, joints: Mapping[str, BusServo]) -> list[str]:
    """Whether each calibrated servo still holds what calibration left (its homing offset): the
    problems found, in words (empty: all as described)."""
    out = []
    for name, s in joints.items():
        got = bus.read(s.id, R["homing_offset"])
        if got != s.homing_offset:
            out.append(f"{name} (ID {s.id}): homing offset {got}, the description's calibration left {s.homing_offset}")
    return out


__all__ = [
    "DEFAULT_MARGIN",
    "BusCalibrationError",
    "JointCalibration",
    "RangeRecorder",
    "check_stored",
    "fit_joint",
    "read_offsets",
    "store_on_servo",
    "urdf_limits",
    "write_calibration",
]
