"""Synchronised multi-joint point-to-point motions within per-joint limits.

:func:`plan_move` is the planner a user calls: every joint starts and ends together, the
duration is the shortest the limits allow (set by the slowest joint) unless a longer one is
given, and no joint exceeds its velocity, acceleration or jerk limit.

Two ways to synchronise the trapezoid and the S-curve:

* ``sync="time"`` (default): each joint runs its own time-optimal profile stretched to the
  common duration; the duration is exactly the slowest joint's time-optimal duration (what
  ruckig calls time synchronisation, for rest-to-rest moves).
* ``sync="phase"``: every joint follows the same time scaling, q(t) = q0 + (qf - q0) s(t), a
  straight line in joint space; the scaling is the fastest one that keeps every joint within
  its limits (possibly slower than ``"time"``).

The cubic and quintic are always phase-synchronised (one polynomial in t/T for all joints).

Limits come from an :class:`~arm5_pin.kinematics.model.Arm` (``arm.velocity_limit``,
``arm.acceleration_limit``; rad/s, rad/s^2) unless given explicitly. The arm description has
no jerk limit: the default is ``10 * acceleration_limit`` (rad/s^3), see
:data:`~arm5_pin.trajectory.timescaling.JERK_PER_ACCELERATION`. With an arm, ``q0`` and ``qf``
must lie within its joint limits.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, NamedTuple

import numpy as np

from .._query import CollisionQuery, as_query
from .errors import (
    TrajectoryError,
    check_choice,
    check_count,
    check_duration,
    check_duration_at_least,
    check_endpoints,
    check_floats,
    check_limit,
    check_vector,
    check_within,
    is_scalar,
)
from .piecewise import PiecewisePolynomial
from .polynomial import CubicProfile, QuinticProfile
from .seven_segment import SCurveProfile, TrapezoidProfile, scurve_constants, scurve_shapes, trapezoid_shape
from .timescaling import JERK_PER_ACCELERATION, PROFILES, ProfileName, TimeScaling, polynomial_min_duration

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import Arm

Sync = Literal["time", "phase"]


class MotionLimits(NamedTuple):
    """Per-joint limits: velocity (rad/s), acceleration (rad/s^2), jerk (rad/s^3), each ``(n,)``."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


def motion_limits(
    n: int,
    arm: Arm | None = None,
    velocity_limit: object = None,
    acceleration_limit: object = None,
    jerk_limit: object = None,
) -> MotionLimits | None:
    """The limits to plan with: explicit values override the arm's; ``None`` if none are known.

    Raises:
        TrajectoryError: A limit is not positive/finite or has the wrong length, or only some of
            velocity and acceleration are known.
    """
    if type(n) is not int or n < 1:  # a plain positive int passes without building a message
        n = check_count(n, "n")
    v = velocity_limit if velocity_limit is not None else (arm.velocity_limit if arm is not None else None)
    a = acceleration_limit if acceleration_limit is not None else (arm.acceleration_limit if arm is not None else None)
    if v is None and a is None:
        if jerk_limit is not None:
            raise TrajectoryError("acceleration_limit", "is needed with jerk_limit (or pass arm)")
        return None
    if v is None:
        raise TrajectoryError("velocity_limit", "is needed with acceleration_limit (or pass arm)")
    if a is None:
        raise TrajectoryError("acceleration_limit", "is needed with velocity_limit (or pass arm)")
    vv = check_limit(v, "velocity_limit", n)
    aa = check_limit(a, "acceleration_limit", n)
    jj = aa * JERK_PER_ACCELERATION if jerk_limit is None else check_limit(jerk_limit, "jerk_limit", n)
    return MotionLimits(vv, aa, jj)


def _endpoints(q0: object, qf: object, arm: Arm | None) -> tuple[np.ndarray, np.ndarray]:
    if arm is None:
        return check_endpoints(q0, qf)
    a = check_vector(q0, "q0", arm.nq)
    b = check_vector(qf, "qf", arm.nq)
    lo, hi = arm.lower - 1e-12, arm.upper + 1e-12
    if not ((a >= lo) & (a <= hi) & (b >= lo) & (b <= hi)).all():  # within the range (so not huge)
        check_within(a, arm.lower, arm.upper, "q0")
        check_within(b, arm.lower, arm.upper, "qf")
    return a, b


_BY_DURATION = {
    "cubic": CubicProfile,
    "quintic": QuinticProfile,
    "trapezoid": TrapezoidProfile,
    "scurve": SCurveProfile,
}


def _from_duration(profile: str, a: np.ndarray, b: np.ndarray, T: float) -> PiecewisePolynomial:
    """The named profile with its default shape (see its class) lasting ``T`` (s)."""
    return _BY_DURATION[profile](a, b, T)


def minimum_duration(
    q0: object,
    qf: object,
    profile: ProfileName = "scurve",
    arm: Arm | None = None,
    velocity_limit: object = None,
    acceleration_limit: object = None,
    jerk_limit: object = None,
    sync: Sync = "time",
) -> float:
    """The shortest duration (s) of :func:`plan_move` for these limits."""
    return plan_move(
        q0,
        qf,
        profile=profile,
        arm=arm,
        velocity_limit=velocity_limit,
        acceleration_limit=acceleration_limit,
        jerk_limit=jerk_limit,
        sync=sync,
    ).duration


def plan_move(
    q0: object,
    qf: object,
    profile: ProfileName = "scurve",
    duration: float | None = None,
    arm: Arm | None = None,
    velocity_limit: object = None,
    acceleration_limit: object = None,
    jerk_limit: object = None,
    sync: Sync = "time",
    checker: CollisionQuery | None = None,
    torque_check: bool = True,
) -> PiecewisePolynomial:
    """A synchronised rest-to-rest move of all joints from ``q0`` to ``qf`` (rad).

    Args:
        q0, qf: Start and end configurations (rad), ``(n,)``.
        profile: ``"scurve"`` (default), ``"trapezoid"``, ``"quintic"`` or ``"cubic"``.
        duration: Duration (s). ``None``: the shortest the limits allow. Given together with
            limits, it must be at least that long.
        arm: Supplies the velocity and acceleration limits and the joint range (q0 and qf are
            checked against it).
        velocity_limit, acceleration_limit, jerk_limit: Explicit limits (rad/s, rad/s^2,
            rad/s^3; scalar or ``(n,)``), overriding the arm's. Jerk default: 10 x acceleration.
        sync: ``"time"`` or ``"phase"`` (see the module docstring; trapezoid and S-curve only).
        checker: A :class:`~arm5_pin.collision.CollisionQuery`: the move is checked
            continuously in its scene and refused if it collides.
        torque_check: When the arm's description has servo models, the move is checked for
            torque (:func:`~arm5_pin.dynamics.check.check_torque` at 1 kHz) and refused if a servo
            would stall or the supply is overloaded; ``False`` skips the check.

    Returns:
        The profile (a :class:`~arm5_pin.trajectory.piecewise.PiecewisePolynomial`).

    Raises:
        TrajectoryError: Bad input (field named), no limits and no duration, a duration
            shorter than the limits allow, or ``q0 == qf`` without a duration.
        CollisionError: With ``checker``, the move collides (time and pair named).
        TorqueLimitError: A servo would stall (the joint, time and margin named), see ``torque_check``.

    Example:
        >>> from arm5_pin import Arm
        >>> arm = Arm.default()
        >>> traj = plan_move(arm.neutral(), arm.neutral() + 0.5, arm=arm)
        >>> lim = motion_limits(arm.nq, arm)
        >>> bool(traj.metrics().within(lim.velocity, lim.acceleration, lim.jerk))
        True
    """
    traj = _plan_move(q0, qf, profile, duration, arm, velocity_limit, acceleration_limit, jerk_limit, sync)
    if checker is not None:
        as_query(checker, "checker", TrajectoryError).require_free(traj, "plan_move")
    if torque_check and arm is not None and arm.params.has_servo_models:
        from ..dynamics.check import require_torque

        require_torque(arm, traj, "plan_move")
    return traj


def _plan_move(
    q0: object,
    qf: object,
    profile: ProfileName,
    duration: float | None,
    arm: Arm | None,
    velocity_limit: object,
    acceleration_limit: object,
    jerk_limit: object,
    sync: Sync,
) -> PiecewisePolynomial:
    """:func:`plan_move` without the collision check."""
    check_choice(profile, "profile", PROFILES)
    check_choice(sync, "sync", ("time", "phase"))
    a, b = _endpoints(q0, qf, arm)
    n = a.shape[0]
    lim = motion_limits(n, arm, velocity_limit, acceleration_limit, jerk_limit)
    if lim is None:
        if duration is None:
            raise TrajectoryError("duration", "is needed when no limits are given (pass arm or the limits)")
        return _from_duration(profile, a, b, check_duration(duration))
    D = np.abs(b - a)
    moving = D > 0.0
    if not moving.any():
        if duration is None:
            raise TrajectoryError("qf", "equals q0: a motion of zero length has no time-optimal duration")
        return _from_duration(profile, a, b, check_duration(duration))
    if profile in ("cubic", "quintic"):
        m = moving
        T_min = polynomial_min_duration(profile, lim.velocity[m] / D[m], lim.acceleration[m] / D[m], lim.jerk[m] / D[m])
        T = check_duration_at_least(duration, T_min)
        return (CubicProfile if profile == "cubic" else QuinticProfile)._rest_to_rest(a, b, T)
    if sync == "phase":
        ts = TimeScaling.from_limits(D, lim.velocity, lim.acceleration, lim.jerk, profile=profile, duration=duration)
        return ts._along(a, b)
    if profile == "trapezoid":
        return TrapezoidProfile.from_limits(a, b, lim.velocity, lim.acceleration, duration)
    return SCurveProfile.from_limits(a, b, lim.velocity, lim.acceleration, lim.jerk, duration)


class MovePlanner:
    """A reusable planner of rest-to-rest moves with fixed limits.

    The limits are checked once, here; :meth:`plan` then only checks ``q0`` and ``qf``. Use it
    when many moves share the same limits (a pick-and-place loop, a planner in a control
    loop), as ruckig's ``Ruckig`` object and its ``InputParameter`` are reused.

    Args:
        arm: Supplies the limits and the joint range (``q0``/``qf`` are checked against it).
        velocity_limit, acceleration_limit, jerk_limit: Explicit limits (rad/s, rad/s^2,
            rad/s^3; scalar or ``(n,)``) overriding the arm's; jerk default 10 x acceleration.
        profile: ``"scurve"`` (default), ``"trapezoid"``, ``"quintic"`` or ``"cubic"``.
        sync: ``"time"`` (default) or ``"phase"``, see :func:`plan_move`.
        n_joints: Number of joints when no arm is given (default: the length of the limits;
            needed when every limit is a scalar).
        torque_check: When the arm's description has servo models, every planned move is
            checked for torque as :func:`plan_move` checks it (a servo that would stall raises
            :class:`~arm5_pin.exceptions.TorqueLimitError` naming the joint); ``False`` skips it.

    Example:
        >>> from arm5_pin import Arm
        >>> arm = Arm.default()
        >>> planner = MovePlanner(arm)
        >>> traj = planner.plan(arm.neutral(), arm.neutral() + 0.3)
        >>> round(traj.duration, 4)      # 0.3 rad at 6 rad/s, 20 rad/s^2, 200 rad/s^3
        0.3634
    """

    def __init__(
        self,
        arm: Arm | None = None,
        velocity_limit: object = None,
        acceleration_limit: object = None,
        jerk_limit: object = None,
        profile: ProfileName = "scurve",
        sync: Sync = "time",
        n_joints: int | None = None,
        torque_check: bool = True,
    ) -> None:
        check_choice(profile, "profile", PROFILES)
        check_choice(sync, "sync", ("time", "phase"))
        if not isinstance(torque_check, bool):
            raise TrajectoryError("torque_check", f"expected True or False, got {torque_check!r}")
        if arm is not None:
            n = arm.nq
        elif n_joints is not None:
            n = check_count(n_joints, "n_joints")
        else:
            sizes = [len(x) for x in (velocity_limit, acceleration_limit, jerk_limit) if not is_scalar(x)]
            if not sizes:
                raise TrajectoryError("n_joints", "is needed with scalar limits and no arm")
            n = sizes[0]
        lim = motion_limits(n, arm, velocity_limit, acceleration_limit, jerk_limit)
        if lim is None:
            raise TrajectoryError("velocity_limit", "is needed (or pass arm)")
        self.arm, self.limits, self.profile, self.sync, self.n_joints = arm, lim, profile, sync, n
        self._v, self._a, self._j = lim.velocity.tolist(), lim.acceleration.tolist(), lim.jerk.tolist()
        self._scurve = scurve_constants(self._v, self._a, self._j)
        self._fast = sync == "time" and profile in ("scurve", "trapezoid")
        self._lower = (arm.lower - 1e-12).tolist() if arm is not None else None
        self._upper = (arm.upper + 1e-12).tolist() if arm is not None else None
        self._torque = torque_check and arm is not None and arm.params.has_servo_models

    def _range_error(self, a: list[float], b: list[float]) -> None:
        assert self.arm is not None
        check_within(np.array(a), self.arm.lower, self.arm.upper, "q0")
        check_within(np.array(b), self.arm.lower, self.arm.upper, "qf")

    def plan(self, q0: object, qf: object, duration: float | None = None) -> PiecewisePolynomial:
        """The move from ``q0`` to ``qf`` (rad), in the shortest time or in ``duration`` (s).

        Raises:
            TrajectoryError: ``q0`` or ``qf`` malformed or outside the joint range.
            TorqueLimitError: With servo models (and ``torque_check``), a servo would stall.
        """
        traj = self._plan(q0, qf, duration)
        if self._torque:
            from ..dynamics.check import require_torque

            require_torque(self.arm, traj, "MovePlanner.plan")
        return traj

    def _plan(self, q0: object, qf: object, duration: float | None) -> PiecewisePolynomial:
        if self._fast:
            n = self.n_joints
            a = check_floats(q0, "q0", n)
            b = check_floats(qf, "qf", n)
            if self._lower is not None:
                for x, y, lo, hi in zip(a, b, self._lower, self._upper, strict=True):  # type: ignore[arg-type]
                    if not (lo <= x <= hi and lo <= y <= hi):
                        self._range_error(a, b)
            if self.profile == "scurve":
                shapes, T = scurve_shapes(a, b, self._scurve)
                cls: type[SCurveProfile | TrapezoidProfile] = SCurveProfile
            else:
                v, acc = self._v, self._a
                shapes = [trapezoid_shape(abs(b[i] - a[i]), v[i], acc[i]) for i in range(n)]
                T = max(2.0 * sh[1] + sh[2] for sh in shapes)
                cls = TrapezoidProfile
            return cls._sync(a, b, shapes, duration, T)
        lim = self.limits
        return plan_move(
            q0,
            qf,
            profile=self.profile,
            duration=duration,
            arm=self.arm,
            velocity_limit=lim.velocity,
            acceleration_limit=lim.acceleration,
            jerk_limit=lim.jerk,
            sync=self.sync,
            torque_check=False,
        )

    def __repr__(self) -> str:
        return f"MovePlanner(profile={self.profile!r}, sync={self.sync!r}, n_joints={self.n_joints})"
