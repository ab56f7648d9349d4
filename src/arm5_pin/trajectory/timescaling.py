"""Time scalings: a scalar s(t) from 0 to 1 for moving along any path.

A path p(s), s in [0, 1] (a Cartesian line or arc, a straight line in joint space) becomes a
motion p(s(t)) with velocity p'(s) s_dot and acceleration p''(s) s_dot^2 + p'(s) s_ddot. A
:class:`TimeScaling` gives s, s_dot (1/s), s_ddot (1/s^2) and s_dddot (1/s^3) at any t in
``[0, duration]``; it starts and ends at rest (s_dot = 0).

For a path of length L (m or rad) and a speed limit v, an acceleration limit a and a jerk
limit j along it, the scaling must satisfy L |s_dot| <= v, L |s_ddot| <= a, L |s_dddot| <= j:
:meth:`TimeScaling.from_limits` picks the shortest duration (time-optimal for the trapezoid and
the S-curve; the smallest T that keeps the cubic's and quintic's analytic peaks within the
limits). Several quantities can be limited at once (translation L1 with v1, a1 and rotation
L2 with v2, a2): pass sequences; the scaling respects all of them.

Example:
    >>> ts = TimeScaling.from_limits(0.2, velocity_limit=0.1, acceleration_limit=0.5, profile="trapezoid")
    >>> round(ts.duration, 6)      # 0.2 m at 0.1 m/s with 0.2 s ramps
    2.2
    >>> s = ts.sample(ts.duration)
    >>> round(float(s.s), 12), abs(round(float(s.sd), 12))
    (1.0, 0.0)
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

import numpy as np

from .._deprecation import renamed
from .errors import (
    MAX_POSITION,
    TrajectoryError,
    check_choice,
    check_duration,
    check_duration_at_least,
    check_endpoints,
    check_limit,
    check_vector,
)
from .piecewise import PiecewisePolynomial
from .polynomial import CUBIC_PEAKS, QUINTIC_PEAKS, CubicProfile, QuinticProfile
from .seven_segment import SCurveProfile, TrapezoidProfile, scurve_shape, trapezoid_shape

ProfileName = Literal["cubic", "quintic", "trapezoid", "scurve"]
PROFILES: tuple[str, ...] = ("cubic", "quintic", "trapezoid", "scurve")

#: Default jerk limit as a multiple of the acceleration limit (1/s): j = 10 a.
JERK_PER_ACCELERATION = 10.0


class ScalarSamples(NamedTuple):
    """A time scaling at times ``t`` (s): s (1), sd (1/s), sdd (1/s^2), sddd (1/s^3), each like ``t``."""

    t: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    sddd: np.ndarray


def peak_multiples(profile: str) -> tuple[float, float, float]:
    """Peak |s_dot| T, |s_ddot| T^2, |s_dddot| T^3 of the rest-to-rest cubic or quintic (s: 0 -> 1)."""
    return CUBIC_PEAKS if profile == "cubic" else QUINTIC_PEAKS


def polynomial_min_duration(profile: str, v: np.ndarray, a: np.ndarray, j: np.ndarray | None) -> float:
    """Smallest T (s) for which the cubic/quintic 0 -> 1 stays within s-limits ``v, a, j``.

    With peaks cv/T, ca/T^2, cj/T^3: T = max(cv/v, sqrt(ca/a), cbrt(cj/j)) over all entries.
    """
    cv, ca, cj = peak_multiples(profile)
    T = max(float(np.max(cv / v)), math.sqrt(float(np.max(ca / a))))
    if j is not None:
        T = max(T, float(np.max(cj / j)) ** (1.0 / 3.0))
    return T


class TimeScaling:
    """A rest-to-rest scalar motion s(t): 0 -> 1 over ``duration`` (s).

    Build one with :meth:`cubic`, :meth:`quintic`, :meth:`trapezoid`, :meth:`scurve` (from a
    duration) or :meth:`from_limits` (from a path length and limits along the path).
    """

    def __init__(self, profile: PiecewisePolynomial, name: str) -> None:
        if not isinstance(profile, PiecewisePolynomial):
            raise TrajectoryError("profile", f"expected a PiecewisePolynomial, got {type(profile).__name__}")
        check_choice(name, "name", PROFILES)
        if profile.n_joints != 1:
            raise TrajectoryError("profile", f"a time scaling has one coordinate, got {profile.n_joints}")
        self.profile = profile
        """The underlying one-joint profile from 0 to 1."""
        self.name = name
        """``"cubic"``, ``"quintic"``, ``"trapezoid"`` or ``"scurve"``."""

    @property
    def duration(self) -> float:
        """T (s)."""
        return self.profile.duration

    def sample(self, t: float | np.ndarray) -> ScalarSamples:
        """s, s_dot, s_ddot, s_dddot at ``t`` (s; clamped to [0, T]), each shaped like ``t``."""
        smp = self.profile.sample(t)
        return ScalarSamples(smp.t, smp.q[..., 0], smp.qd[..., 0], smp.qdd[..., 0], smp.qddd[..., 0])

    __call__ = sample

    def along(self, q0: object, qf: object) -> PiecewisePolynomial:
        """The straight line ``q0 + (qf - q0) s(t)`` in joint space (rad), as a trajectory."""
        a, b = check_endpoints(q0, qf)
        return self._along(a, b)

    def _along(self, a: np.ndarray, b: np.ndarray) -> PiecewisePolynomial:
        """:meth:`along` for configurations the caller has already checked."""
        D = b - a
        c = self.profile.coeffs[0]  # (m, K)
        coeffs = D[:, None, None] * c[None, :, :]
        coeffs[:, :, 0] += a[:, None]
        breaks = self.profile.breaks
        return PiecewisePolynomial(breaks[0] if breaks.ndim == 2 else breaks, coeffs)

    # -- from a duration ---------------------------------------------------------------------
    @classmethod
    def cubic(cls, duration: float) -> TimeScaling:
        """s = 3 u^2 - 2 u^3, u = t/T (the paper's Eq. 32 for 0 -> 1)."""
        return cls(CubicProfile([0.0], [1.0], duration), "cubic")

    @classmethod
    def quintic(cls, duration: float) -> TimeScaling:
        """s = 10 u^3 - 15 u^4 + 6 u^5, u = t/T: zero velocity and acceleration at both ends."""
        return cls(QuinticProfile([0.0], [1.0], duration), "quintic")

    @classmethod
    def trapezoid(cls, duration: float, accel_fraction: float = 1.0 / 3.0) -> TimeScaling:
        """Trapezoidal s_dot with ramps of ``accel_fraction`` * T."""
        return cls(TrapezoidProfile([0.0], [1.0], duration, accel_fraction), "trapezoid")

    @classmethod
    def scurve(cls, duration: float, accel_fraction: float = 1.0 / 3.0, jerk_fraction: float = 0.25) -> TimeScaling:
        """Seven-segment S-curve (see :class:`~arm5_pin.trajectory.seven_segment.SCurveProfile`)."""
        return cls(SCurveProfile([0.0], [1.0], duration, accel_fraction, jerk_fraction), "scurve")

    @classmethod
    def from_duration(cls, profile: ProfileName, duration: float) -> TimeScaling:
        """The named profile with its default shape, lasting ``duration`` (s)."""
        check_duration(duration)
        check_choice(profile, "profile", PROFILES)
        return getattr(cls, profile)(duration)

    # -- from limits -------------------------------------------------------------------------
    @classmethod
    @renamed(max_speed="velocity_limit", max_acceleration="acceleration_limit", max_jerk="jerk_limit")
    def from_limits(
        cls,
        length: object,
        velocity_limit: object,
        acceleration_limit: object,
        jerk_limit: object = None,
        profile: ProfileName = "scurve",
        duration: float | None = None,
    ) -> TimeScaling:
        """The fastest scaling that moves a path of ``length`` within the limits along it.

        Args:
            length: Path length L >= 0 (m, or rad for a rotation); a sequence for several
                quantities limited at once.
            velocity_limit: v > 0 along the path (m/s or rad/s), scalar or one per length.
            acceleration_limit: a > 0 (m/s^2 or rad/s^2).
            jerk_limit: j > 0 (m/s^3 or rad/s^3); ``None``: 10 a (1/s) times a.
                (``max_speed``, ``max_acceleration`` and ``max_jerk`` are their deprecated names.)
            profile: ``"scurve"`` (default), ``"trapezoid"`` (ignores the jerk), ``"quintic"``,
                ``"cubic"``.
            duration: A longer duration than the minimum (s), or ``None`` for the minimum.

        Raises:
            TrajectoryError: Bad input (field named), a zero length, or a ``duration`` shorter
                than the limits allow.
        """
        check_choice(profile, "profile", PROFILES)
        L = np.abs(check_vector(length, "length"))
        if L.max() > MAX_POSITION:
            raise TrajectoryError("length", f"must be at most {MAX_POSITION:g} (m or rad), got {L.max():g}")
        n = L.shape[0]
        v = check_limit(velocity_limit, "velocity_limit", n)
        a = check_limit(acceleration_limit, "acceleration_limit", n)
        j = a * JERK_PER_ACCELERATION if jerk_limit is None else check_limit(jerk_limit, "jerk_limit", n)
        moving = L > 0.0
        if not moving.any():
            raise TrajectoryError("length", "is zero: a path of zero length needs no time scaling")
        vs = float(np.min(v[moving] / L[moving]))
        as_ = float(np.min(a[moving] / L[moving]))
        js = float(np.min(j[moving] / L[moving]))
        if profile in ("cubic", "quintic"):
            T_min = polynomial_min_duration(profile, np.array(vs), np.array(as_), np.array(js))
            T = check_duration_at_least(duration, T_min)
            return cls.from_duration(profile, T)
        if profile == "trapezoid":
            prof = TrapezoidProfile._sync(np.zeros(1), np.ones(1), [trapezoid_shape(1.0, vs, as_)], duration)
        else:
            prof = SCurveProfile._sync(np.zeros(1), np.ones(1), [scurve_shape(1.0, vs, as_, js)], duration)
        return cls(prof, profile)

    def __repr__(self) -> str:
        return f"TimeScaling({self.name!r}, duration={self.duration:.6g} s)"
