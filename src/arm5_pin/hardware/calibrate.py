"""Servo calibration: find the pulse of each joint at reference angles, fit, check, write back.

A person steps one servo's pulse (fine and coarse steps, never outside the pulse range the
description allows; the arm enabled only while calibrating) until the joint sits at a
reference angle (0 and 90 deg against a square, say), records it, repeats for two or more
angles, and :func:`fit_servo` fits pulse <-> angle:

    p(q) = offset + direction * scale * q          (us, q in rad)

by least squares (with more than two points also the piecewise-linear map through them, and
the largest deviation of the line from it). A fit that is not plausible is refused with the
reason: fewer than two distinct angles, pulses that do not grow (or shrink) monotonically
with the angle, a scale outside what hobby servos have, or joint limits that map outside the
pulse range a servo accepts. :func:`write_servo_calibration` writes the fit into the
description file with ``tomlkit`` (comments and layout kept): every recorded point goes into
``angle_deg`` / ``pulse_us``, and :class:`~arm5_pin.hardware.servo.ServoMap` maps through them
piecewise linearly (two points: the line through them), then regenerates the firmware header.

The session on the board (:class:`arm5_pin.hands_on.calibrate.CalibrationSession`) takes these
commands (one per line, from a file or typed):

==================  ========================================================
``+`` / ``-``       one fine step (1 us) up / down
``>`` / ``<``       one coarse step (20 us) up / down
``goto US``         set the pulse (us)
``record DEG``      the joint is at DEG degrees now: record the pulse
``fit``             fit the recorded points and say what came out
``verify DEG ...``  move to test angles with the fit (check them by eye)
``next``            on to the next joint
``write``           write every accepted fit into the description file
``quit``            stop (the outputs are switched off)
==================  ========================================================

Example:
    >>> import math
    >>> f = fit_servo("joint1", [0.0, 90.0, 180.0], [510.0, 1500.0, 2490.0])
    >>> round(f.scale, 1), f.direction, round(f.offset, 1)
    (630.3, 1, 510.0)
    >>> fit_servo("joint1", [0.0, 90.0, 180.0], [510.0, 1600.0, 1500.0])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    arm5_pin.hardware.calibrate.CalibrationError: joint1: not monotonic: the pulse goes up then down ...
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._deprecation import moved_names
from .._validate import array
from ..description.params import PULSE_RANGE_US, ArmParams
from ..description.toml_edit import TomlDocument
from ..exceptions import InputError
from .firmware_config import firmware_config_header

if TYPE_CHECKING:
    pass

log = logging.getLogger(__name__)

#: Fine and coarse pulse steps (us).
FINE_US = 1.0
COARSE_US = 20.0
#: Plausible servo scales (us/rad): 2000 us over 180 deg is 637 us/rad, over 270 deg 424.
SCALE_RANGE = (250.0, 1600.0)


class CalibrationError(InputError):
    """A fit that is refused, or a bad calibration command; ``field`` names the joint."""


@dataclass(frozen=True)
class ServoFit:
    """A servo's pulse <-> angle map.

    Attributes:
        joint: Joint name.
        angles: Reference angles (rad), sorted.
        pulses: Pulses recorded at them (us).
        offset: Pulse at q = 0 (us) of the least-squares line.
        scale: |dp/dq| (us/rad).
        direction: +1 if the pulse grows with the angle, -1 for a reversed servo.
        max_residual: Largest distance of a recorded point from the line (us).
    """

    joint: str
    angles: np.ndarray
    pulses: np.ndarray
    offset: float
    scale: float
    direction: int
    max_residual: float

    def pulse_at(self, q: float | np.ndarray) -> np.ndarray:
        """Pulse (us) of the line at joint angle(s) ``q`` (rad)."""
        return self.offset + self.direction * self.scale * np.asarray(q, dtype=float)

    def piecewise_pulse_at(self, q: float | np.ndarray) -> np.ndarray:
        """Pulse (us) of the piecewise-linear map through the points, the map the description stores
        (outside the outermost points the first or last segment extended)."""
        q = np.asarray(q, dtype=float)
        a, p = self.angles, self.pulses
        k = np.clip(np.searchsorted(a, q, side="right") - 1, 0, len(a) - 2)
        line = p[k] + (q - a[k]) * (p[k + 1] - p[k]) / (a[k + 1] - a[k])
        return np.where(q == a[k], p[k], np.where(q == a[k + 1], p[k + 1], line))

    def points(self) -> tuple[list[float], list[float]]:
        """``(angle_deg, pulse_us)`` for the description: every recorded point, angles ascending."""
        return [round(math.degrees(float(x)), 4) for x in self.angles], [round(float(x), 1) for x in self.pulses]

    def describe(self) -> str:
        """One line for a person."""
        sign = "" if self.direction > 0 else " (reversed)"
        return (
            f"{self.joint}: {self.offset:.1f} us at 0 deg, {self.scale * math.pi / 180:.3f} us/deg{sign}, "
            f"{len(self.angles)} points, largest residual {self.max_residual:.1f} us"
        )


def _listed(values: object) -> object:
    """A one-shot iterable as a list (numbers are checked by the caller)."""
    if isinstance(values, str | bytes | np.ndarray | list | tuple):
        return values
    try:
        return list(values)  # type: ignore[call-overload]
    except TypeError:
        return values


def fit_servo(
    joint: str,
    angles_deg: Iterable[float],
    pulses_us: Iterable[float],
    limits_rad: tuple[float, float] | None = None,
) -> ServoFit:
    """Fit pulse <-> angle from reference points, or refuse with the reason.

    Args:
        joint: Joint name (for the messages).
        angles_deg: Reference angles (deg); at least two distinct.
        pulses_us: The pulse recorded at each (us).
        limits_rad: The joint's range (rad): both ends must map inside the servo pulse range.

    Raises:
        CalibrationError: Too few points, not monotonic, implausible scale, out of range.
    """
    a = np.radians(array(_listed(angles_deg), f"{joint}.angles_deg", error=CalibrationError, what="angles"))
    p = array(_listed(pulses_us), f"{joint}.pulses_us", error=CalibrationError, what="pulses")
    if a.ndim != 1 or a.shape != p.shape or a.size < 2:
        raise CalibrationError(joint, f"needs two or more (angle, pulse) points, got {a.size} and {p.size}")
    if limits_rad is not None:
        lims = array(_listed(limits_rad), f"{joint}.limits_rad", error=CalibrationError, what="limits")
        if lims.shape != (2,) or not lims[0] < lims[1]:
            raise CalibrationError(
                f"{joint}.limits_rad", f"expected (lower, upper) with lower < upper, got {limits_rad!r}"
            )
        limits_rad = (float(lims[0]), float(lims[1]))
    order = np.argsort(a)
    a, p = a[order], p[order]
    if np.any(np.diff(a) < math.radians(5.0)):
        raise CalibrationError(joint, "the reference angles must differ by at least 5 deg")
    dp = np.diff(p)
    if not (np.all(dp > 0) or np.all(dp < 0)):
        trend = "up then down" if dp[0] > 0 else "down then up"
        pts = ", ".join(f"{x:g}" for x in p)
        degs = ", ".join(f"{math.degrees(x):g}" for x in a)
        raise CalibrationError(joint, f"not monotonic: the pulse goes {trend} ({pts} us at {degs} deg)")
    slope, offset = np.polyfit(a, p, 1)
    scale = abs(float(slope))
    if not SCALE_RANGE[0] <= scale <= SCALE_RANGE[1]:
        raise CalibrationError(
            joint,
            f"implausible scale {scale * math.pi / 180:.2f} us/deg (hobby servos have "
            f"{SCALE_RANGE[0] * math.pi / 180:.1f}..{SCALE_RANGE[1] * math.pi / 180:.1f} us/deg): check the angles",
        )
    fit = ServoFit(
        joint,
        a,
        p,
        float(offset),
        scale,
        1 if slope > 0 else -1,
        float(np.max(np.abs(np.polyval([slope, offset], a) - p))),
    )
    if limits_rad is not None:
        for name, q in zip(("lower", "upper"), limits_rad, strict=True):
            pq = float(fit.piecewise_pulse_at(q))
            if not PULSE_RANGE_US[0] <= pq <= PULSE_RANGE_US[1]:
                raise CalibrationError(
                    joint,
                    f"out of range: the {name} limit {math.degrees(q):g} deg maps to {pq:.0f} us, outside "
                    f"{PULSE_RANGE_US[0]:g}..{PULSE_RANGE_US[1]:g} us",
                )
    return fit


def write_servo_calibration(
    path: str | Path, fits: Iterable[ServoFit], header: str | Path | None = None
) -> tuple[Path, Path | None]:
    """Write fits into the description file (comments and layout kept) and regenerate the header.

    The new text is checked as a description before anything is written.

    Returns:
        ``(description path, header path or None)``.

    Raises:
        CalibrationError: A joint not in the file, or the result is not a valid description.
    """
    path = Path(path)
    doc = TomlDocument.read(path)
    names = [str(j.get("name")) for j in doc.get("joints", [])]
    for fit in fits:
        if fit.joint not in names:
            raise CalibrationError(fit.joint, f"no such joint in {path}")
        angles, pulses = fit.points()
        doc.set(("joints", names.index(fit.joint), "servo", "angle_deg"), angles)
        doc.set(("joints", names.index(fit.joint), "servo", "pulse_us"), pulses)
    checked: list[ArmParams] = []
    try:
        doc.write(check=lambda text: checked.append(ArmParams.from_toml(text, source=str(path))))
    except ValueError as exc:
        raise CalibrationError("calibration", f"the calibrated description would be invalid: {exc}") from exc
    params = checked[0]
    out = None
    if header is not None:
        out = Path(header)
        out.write_text(firmware_config_header(params), encoding="utf-8")
    return path, out


#: Names that moved to :mod:`arm5_pin.hands_on.calibrate` (re-exported here for one release).
MOVED = {"CalibrationSession": "arm5_pin.hands_on.calibrate", "run_calibration_cli": "arm5_pin.hands_on.calibrate"}


__getattr__, _ = moved_names(__name__, MOVED)  # the module's own names stay in dir()
