"""IK along a sequence of targets, and the geometry of straight-line and circular tool paths.

:func:`solve_path` solves one target after the other, each seeded by the previous answer (the
closed form, where it applies, then returns its solutions nearest to that answer, so the arm
stays on one branch). It never hides a discontinuity: a step whose largest joint change exceeds
``jump_threshold`` (rad) is reported as a :class:`Jump`, and with sample ``times`` (s) a step
whose joint speed |dq|/dt exceeds the arm's limit is reported as a :class:`SpeedViolation`.

Paths of the tool between two poses are sampled at path parameters ``s`` in [0, 1] (a time
scaling s(t) from the trajectory module plugs in directly: pass ``s(t_k)`` and ``t_k``):

* :func:`line_poses`: p(s) = p0 + s (p1 - p0);
* :func:`arc_poses`: the circle through p0, a via point and p1, from p0 to p1 through the via
  point, p(s) at angle s * (total angle);
* in both, R(s) = R0 exp(s log(R0^T R1)): the geodesic on SO(3) (SLERP).

:func:`cartesian_path` combines them.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> T0 = arm.fk(np.radians([60.0, 40.0, 30.0, -70.0, 90.0]))   # theta_234 = 0: tool down
    >>> T1 = arm.fk(np.radians([100.0, 60.0, 0.0, -60.0, 60.0]))
    >>> res = cartesian_path(arm, T0, T1, np.linspace(0.0, 1.0, 21), mode="pose")
    >>> res.success, res.status, len(res.jumps)
    (True, <PathStatus.SOLVED: 'solved'>, 0)

    A 5-DOF arm can only keep an approach axis in the vertical plane through the tool: a line
    whose orientation is interpolated out of that plane is reported sample by sample
    (``orientation_unreachable``) rather than solved wrongly; ``orientation="arm"`` interpolates
    relative to that plane instead:

    >>> T0 = arm.fk(np.radians([60.0, 70.0, 40.0, -30.0, 90.0]))
    >>> T1 = arm.fk(np.radians([100.0, 80.0, 30.0, -20.0, 90.0]))
    >>> s = np.linspace(0.0, 1.0, 21)
    >>> cartesian_path(arm, T0, T1, s, mode="pose").status
    <PathStatus.IK_FAILED: 'ik_failed'>
    >>> cartesian_path(arm, T0, T1, s, mode="pose", orientation="arm").success
    True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Literal

import numpy as np
import pinocchio as pin

from .. import _validate
from .._deprecation import renamed, renamed_attribute
from .._query import CollisionQuery, as_query
from ..kinematics.model import Arm
from .result import IKInputError, IKResult, IKStatus, Mode
from .solve import solve_ik
from .targets import parse_pose, real_array


@dataclass(frozen=True)
class Jump:
    """A step of a path where the joints change by more than the threshold.

    Attributes:
        index: Sample k (the jump is from sample k - 1 to k).
        joint: Joint (0-based) with the largest change.
        delta: That change (rad).
    """

    index: int
    joint: int
    delta: float


@dataclass(frozen=True)
class SpeedViolation:
    """A step whose joint speed |q_k - q_{k-1}| / (t_k - t_{k-1}) exceeds the joint's limit.

    Attributes:
        index: Sample k. joint: Joint (0-based). speed: Needed speed (rad/s). limit: The limit (rad/s).
        time: t_k (s).
    """

    index: int
    joint: int
    speed: float
    limit: float
    time: float


class PathStatus(StrEnum):
    """How IK along a path ended (a ``str``), the first failure in this order.

    ``SOLVED``: every sample solved, no jump, no speed violation (and, with a checker, free of
    collisions). ``IK_FAILED``: some sample's IK failed (``first_failure``). ``JUMP``: the joints
    jump between samples (``jumps``). ``SPEED_LIMIT``: a step is too fast for the joints
    (``speed_violations``). ``COLLISION``: the joint path collides (``collision``).
    """

    SOLVED = "solved"
    IK_FAILED = "ik_failed"
    JUMP = "jump"
    SPEED_LIMIT = "speed_limit"
    COLLISION = "collision"


@dataclass(kw_only=True)
class PathResult:
    """IK along a path (built by keyword).

    Attributes:
        q: ``(N, n)`` joint angles (rad), within limits.
        results: The :class:`~arm5_pin.ik.solve.IKResult` of every sample.
        jumps: Steps larger than the threshold (empty: continuous at that resolution).
        speed_violations: Steps too fast for the joints (only with ``times``).
        poses: ``(N, 4, 4)`` target poses (Cartesian paths) or None.
        collision: With a collision checker, the continuous check of the joint path through the
            samples (a ``MotionReport``: ``success``, ``time`` = path parameter, ``contact``), else None.
        joint_names: The arm's joint names, which :meth:`summary` uses (``joint<k>`` when unknown).
        status: :class:`PathStatus` (derived). success: ``status`` is ``solved`` (derived).
        sample_success: ``(N,)`` bool, the samples whose IK succeeded (derived).
    """

    q: np.ndarray
    results: list[IKResult]
    jumps: list[Jump] = field(default_factory=list)
    speed_violations: list[SpeedViolation] = field(default_factory=list)
    poses: np.ndarray | None = None
    collision: object = None
    joint_names: list[str] | None = None

    def joint_name(self, j: int) -> str:
        """The name of joint ``j`` (0-based): the arm's own, or ``joint<j + 1>`` when unknown."""
        names = self.joint_names
        return names[j] if names is not None and 0 <= j < len(names) else f"joint{j + 1}"

    @property
    def sample_success(self) -> np.ndarray:
        """``(N,)`` bool: the samples whose IK succeeded."""
        return np.array([r.success for r in self.results], dtype=bool)

    @property
    def status(self) -> PathStatus:
        """The first failure (IK, jump, speed, collision), or :attr:`PathStatus.SOLVED`."""
        if not all(r.success for r in self.results):
            return PathStatus.IK_FAILED
        if self.jumps:
            return PathStatus.JUMP
        if self.speed_violations:
            return PathStatus.SPEED_LIMIT
        if self.collision is not None and not self.collision.success:
            return PathStatus.COLLISION
        return PathStatus.SOLVED

    @property
    def success(self) -> bool:
        """Every sample solved, no jump, no speed violation (and, with a checker, no collision).

        (This name used to hold the per-sample array, now :attr:`sample_success`.)
        """
        return self.status is PathStatus.SOLVED

    ok = renamed_attribute("success")

    @property
    def first_failure(self) -> int | None:
        """Index of the first sample whose IK failed, or None."""
        bad = np.flatnonzero(~self.sample_success)
        return int(bad[0]) if bad.size else None

    def summary(self) -> str:
        """One paragraph for a person."""
        n = len(self.results)
        parts = [f"{int(self.sample_success.sum())}/{n} samples solved"]
        k = self.first_failure
        if k is not None:
            parts.append(f"first failure at sample {k}: {self.results[k].status.value} ({self.results[k].message})")
        for j in self.jumps[:3]:
            parts.append(f"jump at sample {j.index}: {self.joint_name(j.joint)} by {math.degrees(j.delta):.3g} deg")
        for v in self.speed_violations[:3]:
            parts.append(
                f"{self.joint_name(v.joint)} needs {v.speed:.3g} rad/s > {v.limit:.3g} rad/s "
                f"at sample {v.index} (t = {v.time:.4g} s)"
            )
        c = self.collision
        if c is not None and not c.success:
            parts.append(f"collision {c.contact} after sample {int(c.time)} (path parameter {c.time:.4g})")
        return "; ".join(parts)


def _targets(targets: object, mode: Mode) -> list[object]:
    if isinstance(targets, list | tuple) and targets and isinstance(targets[0], pin.SE3):
        return list(targets)
    arr = real_array(targets, "targets", "poses (N, 4, 4) or positions (N, 3)")
    if arr.ndim == 3 and arr.shape[1:] == (4, 4):
        return list(arr)
    if arr.ndim == 2 and arr.shape[1] == 3 and mode == "position":
        return list(arr)
    raise IKInputError(
        "targets", f"expected (N, 4, 4) poses (or (N, 3) positions in position mode), got shape {arr.shape}"
    )


def _check_times(times: object, n: int) -> np.ndarray:
    t = real_array(times, "times", f"{n} sample times (s)")
    if t.shape != (n,):
        raise IKInputError("times", f"expected {n} sample times (s), got shape {t.shape}")
    if not np.isfinite(t).all() or np.any(np.diff(t) <= 0.0):
        raise IKInputError("times", "must be finite and strictly increasing")
    return t


def solve_path(
    arm: Arm,
    targets: object,
    mode: Mode | str = "pose",
    q0: Sequence[float] | np.ndarray | None = None,
    *,
    jump_threshold: float = 0.35,
    times: Sequence[float] | np.ndarray | None = None,
    checker: CollisionQuery | None = None,
    **ik_kwargs: object,
) -> PathResult:
    """IK of every target in order, each seeded by the previous answer.

    Args:
        arm: The arm.
        targets: ``(N, 4, 4)`` poses (or a list of ``pin.SE3``), or ``(N, 3)`` positions in
            ``position`` mode.
        mode: IK mode (see :func:`arm5_pin.ik.solve.solve_ik`).
        q0: Configuration the path starts from (rad): the first target's solution nearest to it
            is taken. Default: the solver's default seed.
        jump_threshold: Largest joint change between consecutive samples (rad) not reported
            as a jump.
        times: Optional sample times (s), strictly increasing, for the joint-speed check.
        checker: A :class:`~arm5_pin.collision.CollisionQuery`: the joint path through the
            samples (straight joint-space segments) is checked continuously; a collision is
            reported in ``collision`` (status ``collision``).
        **ik_kwargs: Passed to :func:`~arm5_pin.ik.solve.solve_ik` (tolerances, weights, ...).

    Returns:
        :class:`PathResult`; failures, jumps and speed violations are reported, not raised.
    """
    items = _targets(targets, mode)
    if not items:
        raise IKInputError("targets", "is empty")
    jump_threshold = _validate.positive(jump_threshold, "jump_threshold", error=IKInputError, unit="rad")
    t = None if times is None else _check_times(times, len(items))
    q_prev = None if q0 is None else arm.check_q(q0, field="q0")
    results: list[IKResult] = []
    qs = np.empty((len(items), arm.nq))
    jumps: list[Jump] = []
    for k, target in enumerate(items):
        r = solve_ik(arm, target, mode, q_prev, **ik_kwargs)  # type: ignore[arg-type]
        if k > 0 and q_prev is not None:
            d = np.abs(r.q - q_prev)
            j = int(np.argmax(d))
            if d[j] > jump_threshold:
                # the nearest-branch seed failed to stay close: try continuing from the previous answer
                local = {**ik_kwargs, "closed_form": False, "max_restarts": 0}
                alt = solve_ik(arm, target, mode, q_prev, **local)  # type: ignore[arg-type]
                if alt.success and np.abs(alt.q - q_prev).max() < d[j]:
                    r = alt
                    d = np.abs(r.q - q_prev)
                    j = int(np.argmax(d))
                if d[j] > jump_threshold:
                    jumps.append(Jump(k, j, float(d[j])))
        results.append(r)
        qs[k] = r.q
        q_prev = r.q
    violations: list[SpeedViolation] = []
    if t is not None and len(items) > 1:
        speed = np.abs(np.diff(qs, axis=0)) / np.diff(t)[:, None]
        for k, j in zip(*np.nonzero(speed > arm.velocity_limit), strict=True):
            violations.append(
                SpeedViolation(int(k) + 1, int(j), float(speed[k, j]), float(arm.velocity_limit[j]), float(t[k + 1]))
            )
    collision = None if checker is None else as_query(checker, "checker", IKInputError).check_motion(qs)
    return PathResult(
        q=qs,
        results=results,
        jumps=jumps,
        speed_violations=violations,
        collision=collision,
        joint_names=list(arm.joint_names),
    )


# ------------------------------------------------------------------------------------------
# Geometry of tool paths
# ------------------------------------------------------------------------------------------


def _check_s(s: object) -> np.ndarray:
    """The path parameters: a 1-D sequence of at least one finite real number in [0, 1]."""
    if isinstance(s, str | bytes | dict | set):
        raise IKInputError("s", f"expected path parameters (numbers in [0, 1]), got {s!r}")
    arr = np.atleast_1d(real_array(s, "s", "path parameters (numbers in [0, 1])"))
    if arr.ndim != 1:
        raise IKInputError("s", f"expected a 1-D sequence of path parameters, got shape {arr.shape}")
    if arr.size == 0:
        raise IKInputError("s", "is empty; give at least one path parameter in [0, 1]")
    if not np.isfinite(arr).all() or arr.min() < -1e-12 or arr.max() > 1.0 + 1e-12:
        raise IKInputError("s", "path parameters must be finite numbers in [0, 1]")
    return np.clip(arr, 0.0, 1.0)


def _slerp(R0: np.ndarray, R1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """R0 exp(s log(R0^T R1)) for every s: ``(N, 3, 3)``."""
    w = pin.log3(R0.T @ R1)
    return np.array([R0 @ pin.exp3(si * w) for si in s])


Orientation = Literal["slerp", "arm"]


def _arm_angles(p: np.ndarray, R: np.ndarray, yaw_fallback: float) -> tuple[float, float, float]:
    """(yaw, elevation, roll) of a tool pose relative to the vertical plane through the base axis and p.

    yaw = atan2(py, px); the approach is a = (c s_e, s s_e, -c_e) in that plane (its elevation e is
    theta_234 for the paper's arm) and the x axis is cos(r) u + sin(r) v with u = (c c_e, s c_e, s_e),
    v = (s, -c, 0) (r is theta5). An approach out of the plane is projected into it.
    """
    yaw = math.atan2(p[1], p[0]) if math.hypot(p[0], p[1]) > 1e-9 else yaw_fallback
    c, sn = math.cos(yaw), math.sin(yaw)
    a, x = R[:, 2], R[:, 0]
    e = math.atan2(c * a[0] + sn * a[1], -a[2])
    u = np.array([c * math.cos(e), sn * math.cos(e), math.sin(e)])
    v = np.array([sn, -c, 0.0])
    return yaw, e, math.atan2(float(x @ v), float(x @ u))


def _orientations(
    R0: np.ndarray, R1: np.ndarray, p0: np.ndarray, p1: np.ndarray, s: np.ndarray, P: np.ndarray, how: str
) -> np.ndarray:
    """Rotations at the samples ``P`` of a path from (p0, R0) to (p1, R1).

    ``"slerp"``: R0 exp(s log(R0^T R1)). ``"arm"``: the elevation and roll relative to the vertical
    plane through the base axis and the tool (see :func:`_arm_angles`) move linearly in s while the
    plane turns with the tool position, so the approach always stays in the plane a 5-DOF arm of
    the paper's kind can reach.
    """
    if how == "slerp":
        return _slerp(R0, R1, s)
    if how != "arm":
        raise IKInputError("orientation", f"expected 'slerp' or 'arm', got {how!r}")
    yaw0, e0, r0 = _arm_angles(p0, R0, 0.0)
    _, e1, r1 = _arm_angles(p1, R1, yaw0)
    r1 = r0 + (r1 - r0 + math.pi) % (2.0 * math.pi) - math.pi  # the shorter way round
    out = np.empty((s.size, 3, 3))
    yaw = yaw0
    for k, sk in enumerate(s):  # (a path through the base axis keeps the last yaw there)
        yaw = math.atan2(P[k, 1], P[k, 0]) if math.hypot(P[k, 0], P[k, 1]) > 1e-9 else yaw
        e = e0 + sk * (e1 - e0)
        r = r0 + sk * (r1 - r0)
        c, sn, ce, se = math.cos(yaw), math.sin(yaw), math.cos(e), math.sin(e)
        a = np.array([c * se, sn * se, -ce])
        u = np.array([c * ce, sn * ce, se])
        v = np.array([sn, -c, 0.0])
        x = math.cos(r) * u + math.sin(r) * v
        out[k, :, 0] = x
        out[k, :, 1] = np.cross(a, x)
        out[k, :, 2] = a
    return out


@renamed(T_start="T0", T_end="Tf")
def line_poses(
    T0: object, Tf: object, s: Sequence[float] | np.ndarray, orientation: Orientation = "slerp"
) -> np.ndarray:
    """Poses along the straight line between two tool poses, ``(N, 4, 4)`` (m).

    Position p0 + s (p1 - p0); orientation on the SO(3) geodesic from R0 to R1 (``"slerp"``) or,
    with ``orientation="arm"``, with elevation and roll interpolated relative to the arm's
    vertical plane (reachable by a 5-DOF arm all along, see :func:`cartesian_path`).
    """
    p0, R0 = parse_pose(T0, "T0")
    p1, R1 = parse_pose(Tf, "Tf")
    s = _check_s(s)
    out = np.zeros((s.size, 4, 4))
    out[:, :3, 3] = p0 + s[:, None] * (p1 - p0)
    out[:, :3, :3] = _orientations(R0, R1, p0, p1, s, out[:, :3, 3], orientation)
    out[:, 3, 3] = 1.0
    return out


@renamed(T_start="T0", T_end="Tf")
def arc_poses(
    T0: object,
    Tf: object,
    via: Sequence[float] | np.ndarray,
    s: Sequence[float] | np.ndarray,
    orientation: Orientation = "slerp",
) -> np.ndarray:
    """Poses along the circular arc from the start position through ``via`` (m) to the end position.

    The position moves at a constant angular rate about the circle's centre (p(s) at angle
    s * total angle); the orientation follows the SO(3) geodesic from R0 to R1, or with
    ``orientation="arm"`` the arm-relative interpolation (see :func:`line_poses`).

    Raises:
        IKInputError: ``via`` is not finite, or the three points are (nearly) collinear or coincide.
    """
    p0, R0 = parse_pose(T0, "T0")
    p1, R1 = parse_pose(Tf, "Tf")
    pv = real_array(via, "via", "a 3-D point (m)")
    if pv.shape != (3,) or not np.isfinite(pv).all():
        raise IKInputError("via", f"expected a finite 3-D point (m), got {via!r}")
    s = _check_s(s)
    u, v = pv - p0, p1 - p0
    n = np.cross(u, v)
    nn = float(n.dot(n))
    scale = max(float(u.dot(u)), float(v.dot(v)), 1e-300)
    if nn <= 1e-12 * scale * scale:
        raise IKInputError("via", "start, via and end points are collinear: no unique circle (use line_poses)")
    # circumcentre of the triangle (p0, pv, p1)
    c = p0 + (np.cross(n, u) * v.dot(v) + np.cross(v, n) * u.dot(u)) / (2.0 * nn)
    radius = float(np.linalg.norm(p0 - c))
    e1 = (p0 - c) / radius
    axis = n / math.sqrt(nn)
    e2 = np.cross(axis, e1)

    def angle(p: np.ndarray) -> float:
        d = p - c
        return math.atan2(float(d.dot(e2)), float(d.dot(e1))) % (2.0 * math.pi)

    total = angle(p1)  # the orientation of `axis` makes the via point lie before p1
    out = np.zeros((s.size, 4, 4))
    th = s * total
    out[:, :3, 3] = c + radius * (np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2)
    out[:, :3, :3] = _orientations(R0, R1, p0, p1, s, out[:, :3, 3], orientation)
    out[:, 3, 3] = 1.0
    return out


@renamed(T_start="T0", T_end="Tf")
def cartesian_path(
    arm: Arm,
    T0: object,
    Tf: object,
    s: Sequence[float] | np.ndarray,
    *,
    kind: Literal["line", "arc"] = "line",
    orientation: Orientation = "slerp",
    via: Sequence[float] | np.ndarray | None = None,
    mode: Mode | str = "pose",
    q0: Sequence[float] | np.ndarray | None = None,
    times: Sequence[float] | np.ndarray | None = None,
    jump_threshold: float = 0.35,
    checker: CollisionQuery | None = None,
    **ik_kwargs: object,
) -> PathResult:
    """IK along a straight line or circular arc of the tool, sampled at ``s`` (and ``times``).

    Args:
        arm: The arm.
        T0, Tf: Tool poses (4x4 or ``pin.SE3``) at s = 0 and s = 1 (``T_start`` and ``T_end``
            are their deprecated names).
        s: Path parameters in [0, 1] (a time scaling's s(t_k)).
        kind: ``"line"`` or ``"arc"`` (then ``via`` is a point of the arc, m).
        orientation: ``"slerp"`` (the SO(3) geodesic) or ``"arm"``: elevation and roll of the tool
            relative to the vertical plane through the base axis and the tool are interpolated, so
            that a 5-DOF arm of the paper's kind can keep up with the orientation (SLERP between two
            reachable poses generally turns the approach out of that plane when the yaw changes).
        mode: IK mode; ``position+axis`` follows the interpolated approach axis.
        q0: Start configuration (rad); default: the first pose's solution nearest the default seed.
        times: Sample times (s) for the joint-speed check, same length as ``s``.
        jump_threshold: See :func:`solve_path` (rad).
        checker: See :func:`solve_path`: the joint path is checked continuously for collisions.

    Returns:
        :class:`PathResult` with ``poses`` set: the first failing sample, jumps and speed
        violations are reported with their index (and time).
    """
    if kind == "line":
        if via is not None:
            raise IKInputError("via", "only for kind='arc'")
        poses = line_poses(T0, Tf, s, orientation)
    elif kind == "arc":
        if via is None:
            raise IKInputError("via", "kind='arc' needs a via point (m)")
        poses = arc_poses(T0, Tf, via, s, orientation)
    else:
        raise IKInputError("kind", f"expected 'line' or 'arc', got {kind!r}")
    targets = poses[:, :3, 3] if mode == "position" else poses
    res = solve_path(arm, targets, mode, q0, jump_threshold=jump_threshold, times=times, checker=checker, **ik_kwargs)
    res.poses = poses
    return res


__all__ = [
    "Jump",
    "PathResult",
    "PathStatus",
    "SpeedViolation",
    "arc_poses",
    "cartesian_path",
    "line_poses",
    "solve_path",
    "IKStatus",
]
