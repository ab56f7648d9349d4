"""Point-to-point profiles: cubic, quintic, trapezoidal velocity (LSPB) and jerk-limited S-curve.

Each profile moves all joints from ``q0`` to ``qf`` (rad) in one ``duration`` (s) and is a
:class:`~arm5_pin.trajectory.piecewise.PiecewisePolynomial`, so it follows the trajectory
protocol: ``duration``, vectorised ``sample(t)`` -> ``Samples(t, q, qd, qdd, qddd)``,
``resample(rate_hz)``, ``to_csv``, ``metrics``, ``plot``.

========================  ==========================  =========================================
profile                   continuity                  peaks for a rest-to-rest move D in T
========================  ==========================  =========================================
:class:`CubicProfile`     C1 (acceleration jumps)     v = 1.5 D/T, a = 6 D/T^2, j = 12 D/T^3
:class:`QuinticProfile`   C2 (jerk jumps at 0, T)     v = 15/8 D/T, a = 10/sqrt(3) D/T^2, j = 60 D/T^3
:class:`TrapezoidProfile` C1 (acceleration jumps)     v = D/(T - Ta), a = v/Ta
:class:`SCurveProfile`    C2, jerk bounded            v = D/(T - Ta), a = v/(Ta - Tj), j = a/Tj
========================  ==========================  =========================================

The trapezoid and the S-curve can also be planned from limits (``from_limits``): each joint's
time-optimal rest-to-rest profile is computed, the slowest joint sets the duration and every
other joint's profile is stretched in time to the same duration (a profile stretched by k has
its velocity divided by k, its acceleration by k^2 and its jerk by k^3, so no limit is
exceeded). For the same limits these durations equal ruckig's time-optimal ones.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import (
    TrajectoryError,
    check_duration,
    check_floats,
    check_optional_vector,
    check_positive_floats,
    check_vector,
)
from .piecewise import PiecewisePolynomial

#: Peak |velocity|, |acceleration|, |jerk| of the rest-to-rest cubic and quintic, as multiples
#: of D/T, D/T^2 and D/T^3.
CUBIC_PEAKS = (1.5, 6.0, 12.0)
QUINTIC_PEAKS = (15.0 / 8.0, 10.0 / math.sqrt(3.0), 60.0)


def _endpoints(q0: object, qf: object) -> tuple[np.ndarray, np.ndarray]:
    a = check_vector(q0, "q0")
    b = check_vector(qf, "qf", a.shape[0])
    return a, b


class CubicProfile(PiecewisePolynomial):
    """The paper's third-order polynomial, per joint, with given start and end velocities.

    With the constraints q(0) = q0, q(tf) = qf, qd(0) = v0, qd(tf) = vf (the paper's Eqs.
    24-27, on q(t) = a0 + a1 t + a2 t^2 + a3 t^3, Eqs. 21-23):

        a0 = q0,  a1 = v0,
        a2 = (3 (qf - q0) - (2 v0 + vf) tf) / tf^2,
        a3 = (-2 (qf - q0) + (v0 + vf) tf) / tf^3.

    With v0 = vf = 0 these are the paper's Eqs. 28-31 (a2 = 3 (qf - q0)/tf^2,
    a3 = -2 (qf - q0)/tf^3) and the motion is Eqs. 32-34:

        q(t)   = q0 + 3 (qf - q0) t^2 / tf^2 - 2 (qf - q0) t^3 / tf^3
        qd(t)  = 6 (qf - q0) t / tf^2 - 6 (qf - q0) t^2 / tf^3
        qdd(t) = 6 (qf - q0) / tf^2 - 12 (qf - q0) t / tf^3

    The acceleration starts at 6 (qf - q0)/tf^2 and ends at -6 (qf - q0)/tf^2: a motion that
    starts or ends at rest jumps by that much, which is the discontinuity the paper reports.

    Args:
        q0, qf: Start and end configurations (rad), ``(n,)``.
        duration: tf (s), > 0.
        v0, vf: Start and end velocities (rad/s): ``None`` (0), a scalar or ``(n,)``.

    Example:
        >>> p = CubicProfile([0.0, 1.0], [1.0, 0.0], 2.0)
        >>> s = p.sample(1.0)
        >>> s.q.tolist(), s.qd.tolist()
        ([0.5, 0.5], [0.75, -0.75])
    """

    def __init__(self, q0: object, qf: object, duration: float, v0: object = None, vf: object = None) -> None:
        a, b = _endpoints(q0, qf)
        n = a.shape[0]
        T = check_duration(duration)
        v_0 = check_optional_vector(v0, "v0", n)
        v_f = check_optional_vector(vf, "vf", n)
        D = b - a
        c = np.stack([a, v_0, (3.0 * D - (2.0 * v_0 + v_f) * T) / T**2, (-2.0 * D + (v_0 + v_f) * T) / T**3], axis=1)
        super().__init__(np.array([0.0, T]), c[:, None, :])
        self.q0, self.qf, self.v0, self.vf = a, b, v_0, v_f


class QuinticProfile(PiecewisePolynomial):
    """A fifth-order polynomial per joint with given start/end velocity and acceleration.

    The six constraints q, qd, qdd at t = 0 and t = T fix q(t) = sum_{i<=5} c_i t^i:

        c0 = q0, c1 = v0, c2 = a0/2,
        c3 = (20 D - (8 vf + 12 v0) T - (3 a0 - af) T^2) / (2 T^3),
        c4 = (-30 D + (14 vf + 16 v0) T + (3 a0 - 2 af) T^2) / (2 T^4),
        c5 = (12 D - 6 (vf + v0) T + (af - a0) T^2) / (2 T^5),   D = qf - q0.

    Rest to rest (all zero) this is q0 + D (10 u^3 - 15 u^4 + 6 u^5), u = t/T: the
    fifth-order polynomial the paper's conclusion calls for, with zero acceleration at both
    ends (no jump).

    Args:
        q0, qf: Start and end configurations (rad), ``(n,)``.
        duration: T (s), > 0.
        v0, vf: Start and end velocities (rad/s); a0, af: accelerations (rad/s^2); each
            ``None`` (0), a scalar or ``(n,)``.
    """

    def __init__(
        self,
        q0: object,
        qf: object,
        duration: float,
        v0: object = None,
        vf: object = None,
        a0: object = None,
        af: object = None,
    ) -> None:
        a, b = _endpoints(q0, qf)
        n = a.shape[0]
        T = check_duration(duration)
        v_0, v_f = check_optional_vector(v0, "v0", n), check_optional_vector(vf, "vf", n)
        a_0, a_f = check_optional_vector(a0, "a0", n), check_optional_vector(af, "af", n)
        D = b - a
        c = np.stack(
            [
                a,
                v_0,
                0.5 * a_0,
                (20.0 * D - (8.0 * v_f + 12.0 * v_0) * T - (3.0 * a_0 - a_f) * T**2) / (2.0 * T**3),
                (-30.0 * D + (14.0 * v_f + 16.0 * v_0) * T + (3.0 * a_0 - 2.0 * a_f) * T**2) / (2.0 * T**4),
                (12.0 * D - 6.0 * (v_f + v_0) * T + (a_f - a_0) * T**2) / (2.0 * T**5),
            ],
            axis=1,
        )
        super().__init__(np.array([0.0, T]), c[:, None, :])
        self.q0, self.qf, self.v0, self.vf, self.a0, self.af = a, b, v_0, v_f, a_0, a_f


# -- seven-segment profiles (trapezoid = S-curve without jerk phases) -----------------------

#: A rest-to-rest shape for a distance D >= 0: jerk time Tj, acceleration-phase time Ta
#: (jerk phases included), cruise time Tv, peak velocity, peak acceleration, jerk.
Shape = tuple[float, float, float, float, float, float]


def trapezoid_shape(D: float, v: float, a: float) -> Shape:
    """Time-optimal rest-to-rest trapezoid for a distance ``D >= 0`` (rad) under v, a.

    Ta = v/a and Tv = D/v - v/a when the cruise speed is reached (D >= v^2/a), otherwise a
    triangle: Ta = sqrt(D/a), Tv = 0. Duration 2 Ta + Tv.
    """
    if D <= 0.0:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if D * a >= v * v:
        Ta = v / a
        return (0.0, Ta, max(D / v - Ta, 0.0), v, a, 0.0)
    Ta = math.sqrt(D / a)
    return (0.0, Ta, 0.0, a * Ta, a, 0.0)


def scurve_shape(D: float, v: float, a: float, j: float) -> Shape:
    """Time-optimal rest-to-rest seven-segment S-curve for ``D >= 0`` (rad) under v, a, j.

    Cases (Biagiotti and Melchiorri, *Trajectory Planning for Automatic Machines*, 3.4):

    * v reached: Tj = a/j, Ta = Tj + v/a if v j >= a^2, else Tj = sqrt(v/j), Ta = 2 Tj;
      Tv = D/v - Ta >= 0.
    * v not reached, a reached (D >= 2 a^3/j^2): Tj = a/j, Ta = (Tj + sqrt(Tj^2 + 4 D/a))/2.
    * neither: Tj = (D/(2 j))^(1/3), Ta = 2 Tj.

    Duration 2 Ta + Tv; peak acceleration j Tj, peak velocity j Tj (Ta - Tj).
    """
    if D <= 0.0:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if v * j >= a * a:
        Tj = a / j
        Ta = Tj + v / a
    else:
        Tj = math.sqrt(v / j)
        Ta = 2.0 * Tj
    Tv = D / v - Ta
    if Tv < 0.0:
        Tv = 0.0
        if D * j * j >= 2.0 * a**3:
            Tj = a / j
            Ta = 0.5 * (Tj + math.sqrt(Tj * Tj + 4.0 * D / a))
        else:
            Tj = (D / (2.0 * j)) ** (1.0 / 3.0)
            Ta = 2.0 * Tj
    A = j * Tj
    return (Tj, Ta, Tv, A * (Ta - Tj), A, j)


def _stretch(shape: Shape, T: float) -> Shape:
    """``shape`` stretched in time to last ``T`` (s); a joint at rest cruises at 0 for ``T``."""
    Tj, Ta, Tv, vp, A, J = shape
    Ti = 2.0 * Ta + Tv
    if Ti <= 0.0:
        return (0.0, 0.0, T, 0.0, 0.0, 0.0)
    k = T / Ti
    return (Tj * k, Ta * k, Tv * k, vp / k, A / (k * k), J / (k * k * k))


def _seven_segment_pieces(
    q0: list[float], D: list[float], shapes: list[Shape], T: float
) -> tuple[np.ndarray, np.ndarray]:
    """Breaks ``(n, 8)`` and cubic coefficients ``(n, 7, 4)`` of seven-segment profiles.

    Segments: jerk +J, constant acceleration A, jerk -J, cruise, jerk -J, constant -A, jerk +J
    (signs flipped for D < 0). A trapezoid has Tj = 0: its jerk segments have length zero.
    The position and velocity are carried from segment to segment; the breaks are clipped
    to ``T`` and the last one is ``T`` exactly.
    """
    breaks: list[list[float]] = []
    coeffs: list[list[tuple[float, float, float, float]]] = []
    for x0, d, (Tj, Ta, Tv, _vp, A, J) in zip(q0, D, shapes, strict=True):
        s = -1.0 if d < 0.0 else 1.0
        Tc = max(Ta - 2.0 * Tj, 0.0)
        sA, sJ = s * A, s * J
        hs = (Tj, Tc, Tj, Tv, Tj, Tc, Tj)
        accs = (0.0, sA, sA, 0.0, 0.0, -sA, -sA)
        jerks = (sJ, 0.0, -sJ, 0.0, -sJ, 0.0, sJ)
        p, v, t = x0, 0.0, 0.0
        row_b = []
        row_c = []
        for h, a, jj in zip(hs, accs, jerks, strict=True):
            row_b.append(t if t < T else T)
            row_c.append((p, v, 0.5 * a, jj / 6.0))
            p += h * (v + h * (0.5 * a + h * jj / 6.0))
            v += h * (a + 0.5 * h * jj)
            t += h
        row_b.append(T)
        breaks.append(row_b)
        coeffs.append(row_c)
    return np.array(breaks), np.array(coeffs)


class _SevenSegmentProfile(PiecewisePolynomial):
    """Shared machinery of :class:`TrapezoidProfile` and :class:`SCurveProfile`.

    Planning only computes each joint's shape (its phase durations, peak velocity,
    acceleration and jerk) and the common duration; the stretch of every joint to that
    duration and the piecewise coefficients are computed on first use.
    """

    def _build(
        self,
        q0: np.ndarray | list[float],
        qf: np.ndarray | list[float],
        shapes: list[Shape],
        T: float,
        stretch: bool = False,
    ) -> None:
        self._q0_raw, self._qf_raw = q0, qf
        self._q0 = self._qf = None
        self._raw_shapes = shapes
        self._stretch_pending = stretch
        self._duration = T
        self._n = len(shapes)

    @property
    def q0(self) -> np.ndarray:
        """Start configuration (rad)."""
        if self._q0 is None:
            self._q0 = np.array(self._q0_raw, dtype=np.float64)
        return self._q0

    @property
    def qf(self) -> np.ndarray:
        """End configuration (rad)."""
        if self._qf is None:
            self._qf = np.array(self._qf_raw, dtype=np.float64)
        return self._qf

    @property
    def _shapes(self) -> list[Shape]:
        if self._stretch_pending:
            T = self._duration
            self._raw_shapes = [_stretch(sh, T) for sh in self._raw_shapes]
            self._stretch_pending = False
        return self._raw_shapes

    def _make_pieces(self) -> tuple[np.ndarray, np.ndarray]:
        return _seven_segment_pieces(self.q0.tolist(), (self.qf - self.q0).tolist(), self._shapes, self._duration)

    def _shape_column(self, k: int) -> np.ndarray:
        return np.array([s[k] for s in self._shapes])

    @property
    def t_jerk(self) -> np.ndarray:
        """Per joint: duration of each jerk phase (s); 0 for the trapezoid."""
        return self._shape_column(0)

    @property
    def t_accel(self) -> np.ndarray:
        """Per joint: duration of the acceleration phase, jerk phases included (s)."""
        return self._shape_column(1)

    @property
    def t_cruise(self) -> np.ndarray:
        """Per joint: duration of the constant-velocity phase (s)."""
        return self._shape_column(2)

    @property
    def peak_velocity(self) -> np.ndarray:
        """Per joint: cruise speed |qd| (rad/s)."""
        return self._shape_column(3)

    @property
    def peak_acceleration(self) -> np.ndarray:
        """Per joint: |qdd| on the constant-acceleration phase (rad/s^2)."""
        return self._shape_column(4)

    @property
    def jerk(self) -> np.ndarray:
        """Per joint: |qddd| on the jerk phases (rad/s^3); 0 for the trapezoid."""
        return self._shape_column(5)

    @classmethod
    def _from_shapes(
        cls,
        q0: np.ndarray | list[float],
        qf: np.ndarray | list[float],
        shapes: list[Shape],
        T: float,
        stretch: bool = False,
    ) -> _SevenSegmentProfile:
        obj = cls.__new__(cls)
        obj._build(q0, qf, shapes, T, stretch)
        return obj

    @classmethod
    def _sync(
        cls,
        a: np.ndarray | list[float],
        b: np.ndarray | list[float],
        shapes: list[Shape],
        duration: float | None,
    ) -> _SevenSegmentProfile:
        T_min = 0.0
        for sh in shapes:
            Ti = 2.0 * sh[1] + sh[2]
            if Ti > T_min:
                T_min = Ti
        if T_min <= 0.0 and duration is None:
            raise TrajectoryError("qf", "equals q0: a motion of zero length has no time-optimal duration")
        T = T_min if duration is None else _limits_duration(duration, T_min)
        return cls._from_shapes(a, b, shapes, T, stretch=True)


def _limits_duration(duration: float | None, T_min: float, field: str = "duration") -> float:
    if duration is None:
        return T_min
    T = check_duration(duration, field)
    if T < T_min * (1.0 - 1e-12):
        raise TrajectoryError(field, f"{T:.6g} s is shorter than the {T_min:.6g} s the limits allow")
    return max(T, T_min)


class TrapezoidProfile(_SevenSegmentProfile):
    """Trapezoidal velocity (linear segments with parabolic blends, LSPB), per joint.

    Each joint accelerates at a constant rate for Ta, cruises for T - 2 Ta and decelerates for
    Ta. From a duration, Ta = ``accel_fraction`` * T and, per joint, the cruise speed is
    v = D / (T - Ta) and the acceleration a = v / Ta (``accel_fraction`` = 1/3 gives the same
    peak speed as the cubic, 1.5 D/T; 1/2 is the triangular profile). C1: the acceleration
    jumps (by a) at 0, Ta, T - Ta and T.

    Args:
        q0, qf: Start and end configurations (rad), ``(n,)``.
        duration: T (s), > 0.
        accel_fraction: Ta / T, in (0, 0.5].

    See :meth:`from_limits` for the time-optimal, synchronised version.
    """

    def __init__(self, q0: object, qf: object, duration: float, accel_fraction: float = 1.0 / 3.0) -> None:
        a, b = _endpoints(q0, qf)
        T = check_duration(duration)
        f = float(accel_fraction)
        if not 0.0 < f <= 0.5:
            raise TrajectoryError("accel_fraction", f"must be in (0, 0.5], got {accel_fraction}")
        Ta = f * T
        shapes: list[Shape] = []
        for D in np.abs(b - a).tolist():
            vp = D / (T - Ta)
            shapes.append((0.0, Ta, T - 2.0 * Ta, vp, vp / Ta, 0.0) if D > 0.0 else (0.0, 0.0, T, 0.0, 0.0, 0.0))
        self._build(a, b, shapes, T)

    @classmethod
    def from_limits(
        cls,
        q0: object,
        qf: object,
        velocity_limit: object,
        acceleration_limit: object,
        duration: float | None = None,
    ) -> TrapezoidProfile:
        """Time-optimal synchronised trapezoid: the slowest joint sets the duration.

        Args:
            q0, qf: Start and end configurations (rad), ``(n,)``.
            velocity_limit: rad/s, scalar or ``(n,)``, > 0.
            acceleration_limit: rad/s^2, scalar or ``(n,)``, > 0.
            duration: A longer duration (s) than the minimum, or ``None`` for the minimum.

        Raises:
            TrajectoryError: Bad input, or ``duration`` shorter than the limits allow.
        """
        a = check_floats(q0, "q0")
        n = len(a)
        b = check_floats(qf, "qf", n)
        v = check_positive_floats(velocity_limit, "velocity_limit", n)
        acc = check_positive_floats(acceleration_limit, "acceleration_limit", n)
        shapes = [trapezoid_shape(abs(b[i] - a[i]), v[i], acc[i]) for i in range(n)]
        return cls._sync(a, b, shapes, duration)  # type: ignore[return-value]


class SCurveProfile(_SevenSegmentProfile):
    """Jerk-limited seven-segment S-curve per joint: bounded jerk, continuous acceleration.

    Segments: jerk +J for Tj, acceleration A for Ta - 2 Tj, jerk -J for Tj, cruise for Tv, and
    the mirror image. From a duration T: Ta = ``accel_fraction`` * T and
    Tj = ``jerk_fraction`` * Ta; per joint the cruise speed is v = D / (T - Ta), the
    acceleration A = v / (Ta - Tj) and the jerk J = A / Tj.

    Args:
        q0, qf: Start and end configurations (rad), ``(n,)``.
        duration: T (s), > 0.
        accel_fraction: Ta / T in (0, 0.5].
        jerk_fraction: Tj / Ta in (0, 0.5] (0.5: no constant-acceleration phase).

    See :meth:`from_limits` for the time-optimal, synchronised version.
    """

    def __init__(
        self,
        q0: object,
        qf: object,
        duration: float,
        accel_fraction: float = 1.0 / 3.0,
        jerk_fraction: float = 0.25,
    ) -> None:
        a, b = _endpoints(q0, qf)
        T = check_duration(duration)
        f, g = float(accel_fraction), float(jerk_fraction)
        if not 0.0 < f <= 0.5:
            raise TrajectoryError("accel_fraction", f"must be in (0, 0.5], got {accel_fraction}")
        if not 0.0 < g <= 0.5:
            raise TrajectoryError("jerk_fraction", f"must be in (0, 0.5], got {jerk_fraction}")
        Ta = f * T
        Tj = g * Ta
        shapes: list[Shape] = []
        for D in np.abs(b - a).tolist():
            if D > 0.0:
                vp = D / (T - Ta)
                A = vp / (Ta - Tj)
                shapes.append((Tj, Ta, T - 2.0 * Ta, vp, A, A / Tj))
            else:
                shapes.append((0.0, 0.0, T, 0.0, 0.0, 0.0))
        self._build(a, b, shapes, T)

    @classmethod
    def from_limits(
        cls,
        q0: object,
        qf: object,
        velocity_limit: object,
        acceleration_limit: object,
        jerk_limit: object,
        duration: float | None = None,
    ) -> SCurveProfile:
        """Time-optimal synchronised S-curve: the slowest joint sets the duration.

        Args:
            q0, qf: Start and end configurations (rad), ``(n,)``.
            velocity_limit: rad/s; acceleration_limit: rad/s^2; jerk_limit: rad/s^3; each a
                scalar or ``(n,)``, > 0.
            duration: A longer duration (s) than the minimum, or ``None`` for the minimum.

        Raises:
            TrajectoryError: Bad input, or ``duration`` shorter than the limits allow.
        """
        a = check_floats(q0, "q0")
        n = len(a)
        b = check_floats(qf, "qf", n)
        v = check_positive_floats(velocity_limit, "velocity_limit", n)
        acc = check_positive_floats(acceleration_limit, "acceleration_limit", n)
        jj = check_positive_floats(jerk_limit, "jerk_limit", n)
        shapes = [scurve_shape(abs(b[i] - a[i]), v[i], acc[i], jj[i]) for i in range(n)]
        return cls._sync(a, b, shapes, duration)  # type: ignore[return-value]
