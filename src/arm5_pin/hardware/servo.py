"""Joint angle (rad) <-> servo pulse width (us), per joint, checked against the joint range.

Each joint's servo is calibrated by two or more points (``[joints.servo]`` in the description
file): joint angle ``angle[k]`` gives pulse width ``pulse_us[k]``, and between neighbouring
points ``k``, ``k + 1`` the map is the line through them,

    p(q) = p_k + (q - q_k) * (p_{k+1} - p_k) / (q_{k+1} - q_k)        (us, q in rad)

(the first or last segment extended outside the outermost points; one line with two points),
with negative slopes for a reversed servo. The pulses are strictly monotonic in the angle (the
description refuses anything else), so :meth:`ServoMap.angle` is the exact inverse of
:meth:`ServoMap.pulse_us`: both return the calibration points exactly. The joint limits
``[lower, upper]`` are the range. :class:`ServoMap` refuses every angle outside the
joint's range and every pulse outside the pulse range the firmware accepts, so nothing it
produces can drive a servo beyond its limits. Batched over ``(..., n)``.

Example:
    >>> m = ServoMap.default()
    >>> [round(float(p), 1) for p in m.pulse_us([0.0, 1.5707963267948966, 0.0, 0.0, 0.0])]
    [500.0, 1500.0, 1500.0, 1500.0, 500.0]
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ..description.params import ArmParams
from ..description.piecewise import piecewise_inverse, piecewise_linear
from .driver import ANGLE_TOLERANCE, DriverLimits, ServoRangeError
from .firmware_config import joint_configs
from .protocol import TICKS_PER_US


class ServoMap:
    """The calibrated, range-checked map between joint angles and pulse widths of an arm.

    Attributes:
        names: Joint names.
        lower, upper: Joint limits (rad), arrays ``(n,)``.
        slope: Pulse-width change per radian of the line through the outermost calibration
            points (us/rad), negative for reversed servos.
        offset: Pulse width at q = 0 (us) of that line.
        points_rad, points_us: Per joint, the calibration angles (rad, ascending) and the pulses
            at them (us) that the piecewise-linear map runs through.
        min_us, max_us: Pulse-width range the firmware accepts per joint (us), the joint range
            mapped through the calibration and rounded inward to 0.5 us.
        min_ticks, max_ticks: The same range in 0.5 us ticks (integers).
        resolution: Per joint, the angle of one tick at the flattest segment of the calibration
            (rad): a commanded angle reads back from the pulse within it.
    """

    def __init__(self, params: ArmParams) -> None:
        self.params = params
        self.names = params.joint_names
        self.lower = params.lower
        self.upper = params.upper
        self.slope = np.array([j.servo.us_per_rad for j in params.joints])
        self.offset = np.array([j.servo.pulse_us[0] - j.servo.angle[0] * j.servo.us_per_rad for j in params.joints])
        self.points_rad = [np.array(j.servo.angle, dtype=float) for j in params.joints]
        self.points_us = [np.array(j.servo.pulse_us, dtype=float) for j in params.joints]
        cfg = joint_configs(params)
        self.min_ticks = np.array([c.min_ticks for c in cfg], dtype=np.int64)
        self.max_ticks = np.array([c.max_ticks for c in cfg], dtype=np.int64)
        self.min_us = self.min_ticks / TICKS_PER_US
        self.max_us = self.max_ticks / TICKS_PER_US
        pairs = zip(self.points_rad, self.points_us, strict=True)
        self.resolution = np.array([np.max(np.abs(np.diff(a) / np.diff(p))) / TICKS_PER_US for a, p in pairs])

    @classmethod
    def default(cls) -> ServoMap:
        """The map of the paper's arm."""
        return cls(ArmParams.default())

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.names)

    def limits(self, velocity: ArrayLike | None = None) -> DriverLimits:
        """The limits of a driver that commands through this map: the joint ranges, ``velocity``
        (rad/s; default: the description's ``velocity_rad_s``) and :attr:`resolution`."""
        v = self.params.velocity_limit if velocity is None else np.asarray(velocity, dtype=float)
        return DriverLimits(
            names=tuple(self.names),
            lower=self.lower.copy(),
            upper=self.upper.copy(),
            velocity=np.array(v, dtype=float),
            resolution=self.resolution.copy(),
        )

    def _array(self, values: ArrayLike, field: str) -> np.ndarray:
        a = np.asarray(values, dtype=float)
        if a.ndim == 0 or a.shape[-1] != self.n_joints:
            raise ServoRangeError(field, "all", float("nan"), f"expected shape (..., {self.n_joints}), got {a.shape}")
        bad = ~np.isfinite(a)
        if bad.any():
            idx = np.argwhere(bad)[0]
            raise ServoRangeError(
                field, self.names[idx[-1]], float(a[tuple(idx)]), f"{a[tuple(idx)]} is not a finite number"
            )
        return a

    def check_angles(self, q: ArrayLike, field: str = "q") -> np.ndarray:
        """``q`` as a float array, after checking shape, finiteness and joint limits (rad).

        Raises:
            ServoRangeError: Names the first offending joint and its value.
        """
        a = self._array(q, field)
        low = a < self.lower - ANGLE_TOLERANCE
        high = a > self.upper + ANGLE_TOLERANCE
        if (low | high).any():
            idx = tuple(np.argwhere(low | high)[0])
            j = idx[-1]
            v = float(a[idx])
            lo, hi = math.degrees(self.lower[j]), math.degrees(self.upper[j])
            raise ServoRangeError(
                field,
                self.names[j],
                v,
                f"{v:.6g} rad ({math.degrees(v):.4g} deg) is outside the joint range {lo:g}..{hi:g} deg",
            )
        return np.clip(a, self.lower, self.upper)

    def pulse_us(self, q: ArrayLike) -> np.ndarray:
        """Pulse widths (us) for joint angles ``q`` (rad), ``(..., n) -> (..., n)``.

        Raises:
            ServoRangeError: An angle is outside its joint range or not finite.
        """
        a = self.check_angles(q)
        out = np.empty_like(a)
        for j in range(self.n_joints):
            out[..., j] = piecewise_linear(a[..., j], self.points_rad[j], self.points_us[j])
        return np.clip(out, self.min_us, self.max_us)

    def ticks(self, q: ArrayLike) -> np.ndarray:
        """Pulse widths in firmware ticks of 0.5 us (int64) for joint angles ``q`` (rad).

        Rounded to the nearest tick and kept inside the range the firmware accepts.

        Raises:
            ServoRangeError: An angle is outside its joint range or not finite.
        """
        t = np.rint(self.pulse_us(q) * TICKS_PER_US).astype(np.int64)
        return np.clip(t, self.min_ticks, self.max_ticks)

    def angle(self, pulse_us: ArrayLike) -> np.ndarray:
        """Joint angles (rad) for pulse widths (us), ``(..., n) -> (..., n)``.

        Raises:
            ServoRangeError: A pulse is outside the joint's pulse range or not finite.
        """
        p = self._array(pulse_us, "pulse_us")
        bad = (p < self.min_us - 1e-9) | (p > self.max_us + 1e-9)
        if bad.any():
            idx = tuple(np.argwhere(bad)[0])
            j = idx[-1]
            raise ServoRangeError(
                "pulse_us",
                self.names[j],
                float(p[idx]),
                f"{p[idx]:g} us is outside the pulse range {self.min_us[j]:g}..{self.max_us[j]:g} us",
            )
        return self.angle_unchecked(p)

    def angle_unchecked(self, pulse_us: ArrayLike) -> np.ndarray:
        """Joint angles (rad) for pulse widths (us) without range checks (a board's raw report)."""
        p = np.asarray(pulse_us, dtype=float)
        out = np.empty_like(p)
        for j in range(self.n_joints):
            out[..., j] = piecewise_inverse(p[..., j], self.points_rad[j], self.points_us[j])
        return out
