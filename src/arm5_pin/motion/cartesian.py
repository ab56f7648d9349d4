"""Timed Cartesian motions: a straight line or circular arc of the tool under a chosen time profile.

The geometry and the IK along it come from :func:`arm5_pin.ik.path.cartesian_path` (each sample
seeded by the previous answer, so the arm stays on one branch; jumps, failures and joint-speed
violations reported with their sample and time); the timing from
:class:`arm5_pin.trajectory.TimeScaling` (s(t) from 0 to 1 with a cubic, quintic, trapezoid or
S-curve profile). The joint trajectory interpolates the IK samples with their velocities
qd = (dq/ds) s'(t) (limited as in monotone cubic interpolation, so that it never overshoots a
sample: it stays within the joint range and at rest wherever the profile is). The timed
trajectory itself is then checked at :data:`CHECK_HZ` (or ten times the IK rate): every joint
within its range, speed and acceleration limit, and the start at ``q0``; ``success`` says that all
of this holds (``status`` names the first failure, :class:`LimitViolation` lists the limits broken).

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> T0 = arm.fk(np.radians([90.0, 80.0, 30.0, -40.0, 90.0]))
    >>> Tf = T0.copy(); Tf[2, 3] -= 0.05                      # 5 cm straight down
    >>> motion = plan_cartesian(arm, T0, Tf, linear_speed_limit=0.05)   # m/s along the line
    >>> motion.success, round(motion.length, 3), round(motion.trajectory.duration, 3)   # 15/8 L / v_max
    (True, 0.05, 1.875)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Literal

import numpy as np

from .. import _validate
from .._deprecation import renamed, renamed_attribute
from .._query import CollisionQuery, as_query
from ..dynamics.check import TorqueReport, check_torque
from ..dynamics.topp import JointPath
from ..exceptions import InputError
from ..ik.path import PathResult, PathStatus, arc_poses, cartesian_path, line_poses
from ..kinematics.model import Arm
from ..trajectory import PROFILES, SampledTrajectory, ScalarSamples, TimeScaling, Trajectory, from_samples
from .timing import TimedTrajectory, time_optimal

#: Samples along the path used to measure its length and rotation.
_LENGTH_SAMPLES = 201
#: Rate (Hz) at which the timed trajectory is checked against the joint limits (at least ten
#: samples per IK sample).
CHECK_HZ = 1000.0
#: Most IK samples one motion may take (about 17 minutes at 100 Hz).
MAX_SAMPLES = 100_000
#: Slack of the limit checks (relative, and rad for the range).
_SLACK = 1e-6


class MotionInputError(InputError):
    """A bad argument to :func:`plan_cartesian` (the field is named)."""


@dataclass(frozen=True)
class LimitViolation:
    """Where the timed joint trajectory breaks a limit (the worst instant of that joint and kind).

    Attributes:
        kind: ``"range"`` (rad), ``"speed"`` (rad/s), ``"acceleration"`` (rad/s^2) or ``"start"``
            (the motion does not start at ``q0``; value = distance in rad).
        joint: Joint (0-based).
        time: Time of the worst sample (s).
        value: The value there (for ``range``: the distance outside, rad).
        limit: The limit it breaks.
    """

    kind: str
    joint: int
    time: float
    value: float
    limit: float

    def __str__(self) -> str:
        return f"joint{self.joint + 1} {self.kind} {self.value:.4g} > {self.limit:.4g} at t = {self.time:.4g} s"


class MotionStatus(StrEnum):
    """How a Cartesian motion came out (a ``str``), the first failure in this order.

    ``SOLVED``: every IK sample solved, no jump, the timed trajectory within every joint limit
    (and, with a checker, free; with servo models, within their torque). ``IK_FAILED``, ``JUMP``,
    ``SPEED_LIMIT``, ``COLLISION``: the IK along the path (:class:`~arm5_pin.ik.path.PathStatus`).
    ``LIMITS``: the timed trajectory breaks a joint's range, speed or acceleration limit or does not
    start at ``q0`` (``violations``). ``TORQUE_LIMIT``: a servo would stall or the supply is
    overloaded (``torque``).
    """

    SOLVED = "solved"
    IK_FAILED = "ik_failed"
    JUMP = "jump"
    SPEED_LIMIT = "speed_limit"
    LIMITS = "limits"
    COLLISION = "collision"
    TORQUE_LIMIT = "torque_limit"


@dataclass(kw_only=True)
class CartesianMotion:
    """A timed tool path and its joint trajectory (built by keyword).

    Attributes:
        trajectory: Joint trajectory through the IK samples (the trajectory protocol); with
            ``torque_limited``, a :class:`~arm5_pin.motion.timing.TimedTrajectory`.
        path: IK along the path: ``q``, per-sample results, ``jumps``, ``speed_violations``.
        scaling: The time scaling s(t); ``None`` when the path leaves the arm's reach (such a
            path is not timed: its samples are spread over a nominal second).
        times: Sample times (s), ``(N,)``.
        length: Length of the tool's path (m).
        rotation: Total rotation of the tool along it (rad).
        violations: Limits the timed trajectory breaks (empty when none), see :class:`LimitViolation`.
        collision: With a collision checker, the continuous check of the timed trajectory (a
            ``MotionReport``: ``success``, ``time`` in s, ``contact``, ``min_clearance``), else None.
        torque: When the arm has servo models, the torque check of the timed trajectory (a
            :class:`~arm5_pin.dynamics.check.TorqueReport`: ``success``, ``worst_joint``, ``margin``,
            ``time``), else None.
        status: :class:`MotionStatus` (derived). success: ``status`` is ``solved`` (derived;
            ``ok`` is its old name).
    """

    trajectory: SampledTrajectory | Trajectory
    path: PathResult
    scaling: TimeScaling | None = None
    times: np.ndarray
    length: float
    rotation: float
    violations: list[LimitViolation] = field(default_factory=list)
    collision: object = None
    torque: TorqueReport | None = None

    @property
    def status(self) -> MotionStatus:
        """The first failure: the IK along the path, the joint limits, collision, torque."""
        path = self.path.status
        if path is not PathStatus.SOLVED and path is not PathStatus.COLLISION:
            return MotionStatus(path.value)
        if self.violations:
            return MotionStatus.LIMITS
        if path is PathStatus.COLLISION or (self.collision is not None and not self.collision.success):
            return MotionStatus.COLLISION
        if self.torque is not None and not self.torque.success:
            return MotionStatus.TORQUE_LIMIT
        return MotionStatus.SOLVED

    @property
    def success(self) -> bool:
        """Every sample solved within tolerance, no jump, and the timed trajectory within every
        joint's range, speed and acceleration limit, starting at ``q0`` (with a checker: and free
        of collisions; with servo models: within every servo's torque and the supply's rating)."""
        return self.status is MotionStatus.SOLVED

    ok = renamed_attribute("success")

    def _timing(self) -> str:
        if isinstance(self.trajectory, TimedTrajectory):
            return "time-optimal within the joint, torque and path limits"
        return self.scaling.name if self.scaling else "not timed"

    def summary(self) -> str:
        """One line for a person: length, duration and what the IK along the path found."""
        text = (
            f"{self.length:.4g} m, {np.degrees(self.rotation):.3g} deg in {self.trajectory.duration:.4g} s "
            f"({self._timing()}): {self.path.summary()}"
        )
        if self.violations:
            text += "; limits broken: " + "; ".join(str(v) for v in self.violations[:4])
        c = self.collision
        if c is not None:
            text += f"; collision {c.contact} at t = {c.time:.4g} s" if not c.success else f"; collision {c}"
        if self.torque is not None and not self.torque.success:
            text += f"; torque: {self.torque.summary()}"
        return text


def _path_size(poses: np.ndarray) -> tuple[float, float]:
    """Length (m) and accumulated rotation (rad) of a densely sampled pose sequence."""
    dp = np.diff(poses[:, :3, 3], axis=0)
    R = poses[:, :3, :3]
    rel = np.einsum("nji,njk->nik", R[:-1], R[1:])  # R_k^T R_{k+1}
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.linalg.norm(dp, axis=1).sum()), float(np.arccos(cos).sum())


def _positive(value: object, name: str, unit: str) -> float:
    return _validate.positive(value, name, error=MotionInputError, unit=unit)


def _limited_slopes(t: np.ndarray, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``V`` (N, n) limited so that the cubic Hermite through ``(t, Q)`` never overshoots a sample.

    As in monotone (Fritsch-Carlson) interpolation: 0 where a joint turns (the secants on both
    sides differ in sign, or one is 0), otherwise the sign of the secants and at most three times
    the smaller one. Each piece then stays between its two samples, so within the joint range.
    """
    d = np.diff(Q, axis=0) / np.diff(t)[:, None]  # secants (N - 1, n)
    out = V.copy()
    for k in range(Q.shape[0]):
        left = d[k - 1] if k > 0 else d[0]
        right = d[k] if k < d.shape[0] else d[-1]
        same = (left * right > 0.0) & (V[k] * right > 0.0)
        bound = 3.0 * np.minimum(np.abs(left), np.abs(right))
        out[k] = np.where(same, np.sign(right) * np.minimum(np.abs(V[k]), bound), 0.0)
    return out


def _violations(
    arm: Arm, trajectory: SampledTrajectory, rate_hz: float, q_start: np.ndarray | None, jump: float
) -> list[LimitViolation]:
    """The limits the timed trajectory breaks, checked at ``max(CHECK_HZ, 10 rate_hz)``."""
    T = trajectory.duration
    n = int(min(max(math.ceil(T * max(CHECK_HZ, 10.0 * rate_hz)), 2), 20 * MAX_SAMPLES)) + 1
    t = np.linspace(0.0, T, n)
    S = trajectory.sample(t)
    out: list[LimitViolation] = []
    outside = np.maximum(arm.lower - S.q, 0.0) + np.maximum(S.q - arm.upper, 0.0)
    for kind, value, limit in (
        ("range", outside, np.full(arm.nq, 1e-9)),
        ("speed", np.abs(S.qd), arm.velocity_limit * (1.0 + _SLACK)),
        ("acceleration", np.abs(S.qdd), arm.acceleration_limit * (1.0 + _SLACK)),
    ):
        worst = np.argmax(value, axis=0)
        for j in np.flatnonzero(value[worst, np.arange(arm.nq)] > limit):
            k = int(worst[j])
            bound = 0.0 if kind == "range" else float(limit[j] / (1.0 + _SLACK))
            out.append(LimitViolation(kind, int(j), float(t[k]), float(value[k, j]), bound))
    if q_start is not None:
        gap = np.abs(S.q[0] - q_start)
        j = int(np.argmax(gap))
        if gap[j] > jump:
            out.append(LimitViolation("start", j, 0.0, float(gap[j]), jump))
    return out


@renamed(
    T_start="T0",
    T_end="Tf",
    max_speed="linear_speed_limit",
    max_acceleration="linear_acceleration_limit",
    max_angular_speed="angular_speed_limit",
    max_angular_acceleration="angular_acceleration_limit",
)
def plan_cartesian(
    arm: Arm,
    T0: object,
    Tf: object,
    *,
    kind: Literal["line", "arc"] = "line",
    via: Sequence[float] | np.ndarray | None = None,
    profile: str = "quintic",
    duration: float | None = None,
    linear_speed_limit: float = 0.1,
    linear_acceleration_limit: float = 0.5,
    angular_speed_limit: float = 1.0,
    angular_acceleration_limit: float = 5.0,
    mode: str = "pose",
    orientation: str = "slerp",
    q0: Sequence[float] | np.ndarray | None = None,
    rate_hz: float = 100.0,
    checker: CollisionQuery | None = None,
    torque_check: bool = True,
    torque_limited: bool = False,
) -> CartesianMotion:
    """A straight line (or an arc through ``via``) of the tool from ``T0`` to ``Tf``, timed.

    Args:
        arm: The arm.
        T0, Tf: Tool poses (4x4 or ``pin.SE3``, m) at the start and the end.
        kind: ``"line"`` or ``"arc"`` (then ``via``, a point of the arc in m, is required).
        via: See ``kind``.
        profile: Time profile of s(t): ``"cubic"``, ``"quintic"`` (default), ``"trapezoid"`` or
            ``"scurve"``.
        duration: Duration (s); ``None``: the shortest that keeps the tool within the speed and
            acceleration limits below. A given duration must not be shorter than that.
        linear_speed_limit, linear_acceleration_limit: Limits of the tool's speed and
            acceleration along the path (m/s, m/s^2).
        angular_speed_limit, angular_acceleration_limit: Limits of the tool's rotation (rad/s,
            rad/s^2). (Deprecated names: ``T_start``, ``T_end``, ``max_speed``,
            ``max_acceleration``, ``max_angular_speed``, ``max_angular_acceleration``.)
        mode, orientation, q0: As :func:`arm5_pin.ik.path.cartesian_path`.
        rate_hz: IK samples per second along the path (Hz).
        checker: A :class:`~arm5_pin.collision.CollisionQuery`: the timed trajectory is checked
            continuously in its scene; the result is in ``collision`` (status ``collision`` if it
            collides).
        torque_check: When the arm has servo models, the timed trajectory is checked for torque
            at 1 kHz; the result is in ``torque`` (status ``torque_limit`` where a servo would stall
            or the supply is overloaded; ``torque.worst_joint`` names the joint). ``False`` skips it.
        torque_limited: Time the joint path through the IK samples as fast as the joint
            velocity, acceleration and (with servo models) torque limits allow, and the path's
            speed and acceleration limits above (TOPP-RA,
            :func:`~arm5_pin.motion.timing.time_optimal`), instead of the ``profile``; needs no
            ``duration``.

    Returns:
        The motion; check ``success`` (``status``, ``summary()``) before sending it anywhere.

    Raises:
        MotionInputError: A bad profile, limit or rate, a ``q0`` outside the joint limits, or a
            motion that would need more than :data:`MAX_SAMPLES` IK samples (the field is named);
            a path that leaves the arm's reach is not an error (status ``ik_failed``). See also
            :func:`~arm5_pin.ik.path.cartesian_path` and :class:`~arm5_pin.trajectory.TimeScaling`.
    """
    if torque_limited and duration is not None:
        raise MotionInputError("duration", "torque_limited times the path itself: leave the duration out")
    if profile not in PROFILES:
        raise MotionInputError("profile", f"expected one of {', '.join(PROFILES)}, got {profile!r}")
    rate_hz = _positive(rate_hz, "rate_hz", "Hz")
    speeds = [
        _positive(linear_speed_limit, "linear_speed_limit", "m/s"),
        _positive(angular_speed_limit, "angular_speed_limit", "rad/s"),
    ]
    accels = [
        _positive(linear_acceleration_limit, "linear_acceleration_limit", "m/s^2"),
        _positive(angular_acceleration_limit, "angular_acceleration_limit", "rad/s^2"),
    ]
    q_start = None if q0 is None else _start(arm, q0)
    s_dense = np.linspace(0.0, 1.0, _LENGTH_SAMPLES)
    if kind == "line":
        poses = line_poses(T0, Tf, s_dense, orientation)  # type: ignore[arg-type]
    elif kind == "arc":
        if via is None:
            raise MotionInputError("via", "an arc needs a via point (m)")
        poses = arc_poses(T0, Tf, via, s_dense, orientation)  # type: ignore[arg-type]
    else:
        raise MotionInputError("kind", f"expected 'line' or 'arc', got {kind!r}")
    length, rotation = _path_size(poses)
    beyond = np.linalg.norm(poses[:, :3, 3], axis=1) > arm.reach + 1e-9
    if beyond.any():  # out of reach: the IK of the path's geometry says where, no timing needed
        scaling = None
        times = s_dense.copy()
        ss = ScalarSamples(times, s_dense, np.ones_like(s_dense), np.zeros_like(s_dense), np.zeros_like(s_dense))
    else:
        scaling = TimeScaling.from_limits(
            [length, rotation],
            speeds,
            accels,
            profile=profile,  # type: ignore[arg-type]
            duration=duration,
        )
        T = scaling.duration
        count = int(math.ceil(T * rate_hz)) + 1
        if count > MAX_SAMPLES:
            raise MotionInputError(
                "rate_hz",
                f"the motion takes {T:.4g} s: {count} IK samples at {rate_hz:g} Hz, more than {MAX_SAMPLES}; "
                "lower the rate or shorten the path",
            )
        times = np.linspace(0.0, T, max(3, count))
        ss = scaling.sample(times)
    path = cartesian_path(
        arm,
        T0,
        Tf,
        ss.s,
        kind=kind,
        via=via,
        mode=mode,  # type: ignore[arg-type]
        orientation=orientation,
        q0=q_start,
        times=times,
        ignore_torque=True,  # the timed trajectory's torque check below is the complete one
    )  # type: ignore[arg-type]
    trajectory: SampledTrajectory | Trajectory
    if torque_limited and path.success and not beyond.any():
        trajectory, times = _time_optimal(arm, path.q, ss.s, length, rotation, speeds, accels)
        scaling = None
    else:
        dq_ds = np.gradient(path.q, ss.s, axis=0, edge_order=2)
        qd = _limited_slopes(times, path.q, dq_ds * ss.sd[:, None])
        trajectory = from_samples(times, path.q, qd)
    violations = [] if beyond.any() else _violations(arm, trajectory, rate_hz, q_start, 0.35)
    collision = None if checker is None else as_query(checker, "checker", MotionInputError).check_motion(trajectory)
    torque = None
    if torque_check and not beyond.any() and arm.params.has_servo_models:
        torque = check_torque(arm, trajectory)
    return CartesianMotion(
        trajectory=trajectory,
        path=path,
        scaling=scaling,
        times=times,
        length=length,
        rotation=rotation,
        violations=violations,
        collision=collision,
        torque=torque,
    )


def _time_optimal(
    arm: Arm,
    Q: np.ndarray,
    s: np.ndarray,
    length: float,
    rotation: float,
    speeds: list[float],
    accels: list[float],
) -> tuple[TimedTrajectory, np.ndarray]:
    """The IK samples ``Q`` at path parameters ``s`` timed by TOPP-RA; their times (s)."""
    keep = np.concatenate([[True], np.diff(s) > 1e-12])
    sd_cap = min((v / x for v, x in zip(speeds, (length, rotation), strict=True) if x > 1e-12), default=math.inf)
    sdd_cap = min((a / x for a, x in zip(accels, (length, rotation), strict=True) if x > 1e-12), default=math.inf)
    traj = time_optimal(
        arm, JointPath.spline(Q[keep], s[keep]), path_speed_limit=sd_cap, path_acceleration_limit=sdd_cap
    )
    assert isinstance(traj, TimedTrajectory)
    return traj, np.interp(s, traj.timed.grid, traj.timed.t)


def _start(arm: Arm, q0: object) -> np.ndarray:
    """``q0`` checked: one finite angle per joint (rad), within the joint limits."""
    q = arm.check_q(q0, field="q0")
    outside = np.maximum(arm.lower - q, 0.0) + np.maximum(q - arm.upper, 0.0)
    j = int(np.argmax(outside))
    if outside[j] > 1e-9:
        raise MotionInputError(
            "q0", f"joint{j + 1} = {q[j]:.6g} rad is outside its limits [{arm.lower[j]:.6g}, {arm.upper[j]:.6g}]"
        )
    return q
