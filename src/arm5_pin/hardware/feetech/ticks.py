"""Each joint's servo ticks and its angle: ``q = direction * (tick - zero_tick) * 2 pi / 4096``,
with the 12-bit ticks a servo reports unwrapped inside the band around its calibrated range,
and every angle checked against the joint's limits (which lie inside that range) before it
becomes a goal."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ...description.bus import BusServo
from ...description.params import ArmParams
from ...exceptions import ParamsError
from ..driver import ServoRangeError
from .protocol import TICKS_PER_TURN

#: One tick of the 12-bit position (rad).
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_TURN


class TickMap:
    """Ticks <-> joint angles of calibrated bus servos, in the arm's joint order.

    Args:
        names: The joints' names.
        servos: Each joint's calibrated servo (zero tick, direction, min/max tick).
        lower, upper: The joint limits (rad).
    """

    def __init__(self, names: Sequence[str], servos: Sequence[BusServo], lower: np.ndarray, upper: np.ndarray) -> None:
        self.names = tuple(names)
        self.ids = tuple(s.id for s in servos)
        self.lower, self.upper = lower, upper
        self.zero = np.array([s.zero_tick for s in servos])
        self.direction = np.array([s.direction for s in servos], dtype=float)
        lo = np.array([s.min_tick for s in servos], dtype=float)
        hi = np.array([s.max_tick for s in servos], dtype=float)
        self.band_lo = lo - 0.5 * (TICKS_PER_TURN - (hi - lo))  # unwrapped ticks fall in [band_lo, band_lo + 4096)

    @classmethod
    def of(cls, params: ArmParams) -> TickMap:
        """The tick map of a description's bus servos and joint limits.

        Raises:
            ParamsError: The description has no bus servos, or a joint is not calibrated.
        """
        if not params.has_bus_servos:
            raise ParamsError("servos", "the description has no bus servos ([servos.<joint>] with bus = ...)")
        servos = tuple(j.bus_servo for j in params.joints)
        for name, s in zip(params.joint_names, servos, strict=True):
            if not s.calibrated:  # type: ignore[union-attr]
                raise ParamsError(
                    f"servos.{name}", "not calibrated (no min_tick/max_tick): run `arm5 bus calibrate`", params.source
                )
        return cls(params.joint_names, servos, params.lower.copy(), params.upper.copy())  # type: ignore[arg-type]

    def unwrap(self, ticks: np.ndarray) -> np.ndarray:
        """Reported ticks (0..4095) as unwrapped ticks in each servo's band around its calibrated range."""
        t = np.asarray(ticks, dtype=float)
        return self.band_lo + np.mod(t - self.band_lo, TICKS_PER_TURN)

    def angles(self, ticks: np.ndarray) -> np.ndarray:
        """Joint angles (rad) of reported ticks ``(..., n)``."""
        return self.direction * (self.unwrap(ticks) - self.zero) * RAD_PER_TICK

    def goal_angles(self, goal: np.ndarray) -> np.ndarray:
        """Joint angles (rad) of unwrapped goal ticks."""
        return self.direction * (goal - self.zero) * RAD_PER_TICK

    def ticks(self, q: object, field: str = "q") -> np.ndarray:
        """Unwrapped goal ticks (rounded) of joint angles ``q`` (rad, ``(..., n)``), checked
        against the joint limits first (:meth:`check`)."""
        return np.round(self.zero + self.direction * self.check(q, field) / RAD_PER_TICK)

    def check(self, q: object, field: str = "q") -> np.ndarray:
        """``q`` (rad, ``(..., n)``) as floats inside the joint limits (within 1e-9 rad put on them).

        Raises:
            ServoRangeError: Outside a joint's limits, not finite, or the wrong shape (names the
                joint and its servo's ID).
        """
        try:
            a = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ServoRangeError(field, "all", math.nan, f"expected joint angles (rad), got {q!r}") from exc
        n = len(self.names)
        if a.ndim == 0 or a.shape[-1] != n:
            raise ServoRangeError(field, "all", math.nan, f"expected shape (..., {n}), got {a.shape}")
        bad = ~np.isfinite(a)
        if bad.any():
            idx = tuple(np.argwhere(bad)[0])
            raise ServoRangeError(field, self.names[idx[-1]], float(a[idx]), f"{a[idx]} is not a finite number")
        lo, hi = self.lower, self.upper
        out = (a < lo - 1e-9) | (a > hi + 1e-9)
        if out.any():
            idx = tuple(np.argwhere(out)[0])
            j, v = idx[-1], float(a[idx])
            raise ServoRangeError(
                field,
                self.names[j],
                v,
                f"{v:.6g} rad ({math.degrees(v):.4g} deg) is outside the calibrated range "
                f"{math.degrees(lo[j]):.4g}..{math.degrees(hi[j]):.4g} deg (servo ID {self.ids[j]})",
            )
        return np.clip(a, lo, hi)


__all__ = ["RAD_PER_TICK", "TickMap"]
