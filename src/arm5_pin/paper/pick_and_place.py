"""Pick and place for the paper's four cases: from the conveyor to the discharge station.

The paper's arm sorts objects from a conveyor belt into a discharge station (its Figure 3,
four cases). The four cases' joint angles, recovered from Table 2
(:func:`arm5_pin.paper.data.recovered_cases`), put the tool about 0.22 m above the base plane,
reaching outwards and slightly down: they are the poses at which the arm takes the objects.
This module turns them into a complete motion:

for each case: home or station -> above the object (joint-space S-curve within the joint
limits) -> in along the tool axis (straight line, IK along the path) -> dwell -> back out ->
above the station -> down onto the station (straight line) -> dwell -> up; finally home.

Every joint-space move is planned by :func:`arm5_pin.trajectory.plan_move` within the arm's
speed and acceleration limits; every straight line is solved by
:func:`arm5_pin.motion.cartesian.plan_cartesian` (no branch jumps) under a quintic time scaling, so the
motion starts and stops at rest with continuous acceleration. The plan reports whether the whole
motion stays within the joint limits and speeds, checked on its samples.

In a scene (``scene=``, e.g. :meth:`arm5_pin.collision.Scene.paper`, the table, the conveyor and
the discharge station of Figure 3), the IK answers must be collision-free, the joint-space moves
are planned around the obstacles by :func:`arm5_pin.planning.plan_path` (OMPL, then timed within
the same limits), the straight lines are checked, and the whole motion is checked once more,
independently and continuously (:func:`arm5_pin.collision.check_motion`): ``plan.collision``
holds that report, with the smallest clearance along the motion.

Example:
    >>> from arm5_pin import Arm
    >>> plan = plan_pick_and_place(Arm.default(), cases=[1])
    >>> plan.success, [s.kind for s in plan.segments][:3]
    (True, ['joint', 'line', 'dwell'])
    >>> from arm5_pin.collision import Scene
    >>> plan = plan_pick_and_place(Arm.default(), cases=[1], scene=Scene.paper())
    >>> plan.success, plan.collision.success, bool(plan.collision.min_clearance > 0.001)
    (True, True, True)
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from .._deprecation import renamed_attribute
from ..ik.solve import solve_ik
from ..kinematics.model import Arm
from ..motion.cartesian import plan_cartesian
from ..trajectory import Metrics, compute_metrics, plan_move
from ..trajectory.piecewise import hold
from ..trajectory.sequence import concatenate
from .data import recovered_cases
from .errors import PickAndPlaceError

log = logging.getLogger(__name__)

#: Home configuration (rad): the middle of every joint's range.
HOME_DEG = (90.0, 90.0, 0.0, 0.0, 90.0)
#: Discharge station: tool position (m) and approach axis (pointing down).
STATION = (-0.10, 0.08, 0.03)
STATION_APPROACH = (0.0, 0.0, -1.0)
#: Distance (m) the tool backs off along its axis above an object or the station.
CLEARANCE = 0.05
#: Straight-line moves: tool speed and acceleration limits (m/s, m/s^2) and IK samples per second.
LINE_SPEED = 0.1
LINE_ACCELERATION = 0.5
LINE_RATE_HZ = 100.0
#: Standing still at the object and at the station (s).
DWELL = 0.3
#: Joint-space moves run at this fraction of the joint speed and acceleration limits.
SPEED_FRACTION = 0.5


@dataclass(frozen=True)
class Segment:
    """One piece of the motion.

    Attributes:
        kind: ``"joint"`` (S-curve in joint space), ``"line"`` (straight tool line), ``"dwell"``.
        label: What it does, e.g. ``"case 1: in to the object"``.
        start: Start time within the whole motion (s).
        duration: Its duration (s).
    """

    kind: str
    label: str
    start: float
    duration: float


class PickAndPlaceStatus(StrEnum):
    """How a planned pick and place checks out (a ``str``): ``SOLVED``; ``LIMITS`` (a sample
    outside the joint range, or a peak speed or acceleration over the arm's limits);
    ``COLLISION`` (the independent check in the scene found a contact)."""

    SOLVED = "solved"
    LIMITS = "limits"
    COLLISION = "collision"


@dataclass(kw_only=True)
class PickAndPlacePlan:
    """A planned pick and place: the trajectory, its pieces and its checks (built by keyword).

    Attributes:
        trajectory: The whole motion (the trajectory protocol: ``sample``, ``resample``, ...).
        segments: Its pieces in order.
        picks: ``(k, 4, 4)`` tool poses at the objects (m).
        station: ``(4, 4)`` tool pose at the discharge station (m).
        metrics: Peaks and acceleration jumps of the whole motion.
        within_limits: Every sample within the joint range (checked at 200 Hz).
        within_speeds: Peak joint speeds and accelerations within the arm's limits.
        cases: The case numbers planned.
        collision: With a scene, the independent continuous check of the whole motion (a
            ``MotionReport``: ``success``, ``min_clearance`` in m, ``checks``), else None.
        scene: The scene it was planned in, or None.
        planned: With a scene, for each joint-space move the planner used (``"straight"`` when the
            direct move was free, else the OMPL planner's name).
        status: :class:`PickAndPlaceStatus` (derived). success: ``status`` is ``solved``
            (derived; ``ok`` is its old name).
    """

    trajectory: object
    segments: list[Segment]
    picks: np.ndarray
    station: np.ndarray
    metrics: Metrics
    within_limits: bool
    within_speeds: bool
    cases: list[int] = field(default_factory=list)
    collision: object = None
    scene: object = None
    planned: list[str] = field(default_factory=list)

    @property
    def status(self) -> PickAndPlaceStatus:
        """``limits``, ``collision`` or ``solved``, from the checks."""
        if not (self.within_limits and self.within_speeds):
            return PickAndPlaceStatus.LIMITS
        if self.collision is not None and not self.collision.success:
            return PickAndPlaceStatus.COLLISION
        return PickAndPlaceStatus.SOLVED

    @property
    def success(self) -> bool:
        """The motion is within the joint range, speeds and accelerations (and free in its scene)."""
        return self.status is PickAndPlaceStatus.SOLVED

    ok = renamed_attribute("success")

    @property
    def duration(self) -> float:
        """Length of the whole motion (s)."""
        return float(self.trajectory.duration)


def _pose(position: Sequence[float], approach: Sequence[float], roll_ref: np.ndarray | None = None) -> np.ndarray:
    """A tool pose with z along ``approach`` at ``position`` (x from ``roll_ref`` when given)."""
    z = np.asarray(approach, dtype=float)
    z = z / np.linalg.norm(z)
    x = np.array([1.0, 0.0, 0.0]) if roll_ref is None else np.asarray(roll_ref, dtype=float)
    x = x - z * (x @ z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([0.0, 1.0, 0.0]) - z * z[1]
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, position
    return T


def _backed_off(T: np.ndarray, distance: float) -> np.ndarray:
    """``T`` moved back by ``distance`` (m) along its own approach axis."""
    out = T.copy()
    out[:3, 3] -= distance * T[:3, 2]
    return out


def _solve(arm: Arm, T: np.ndarray, q_ref: np.ndarray, what: str, checker: object = None) -> np.ndarray:
    r = solve_ik(arm, T, mode="pose", q0=q_ref, checker=checker)
    if not r.success:
        raise PickAndPlaceError(f"{what}: {r.message}")
    return r.q


def _line(arm: Arm, T0: np.ndarray, T1: np.ndarray, q0: np.ndarray, what: str, checker: object = None):
    """The straight line T0 -> T1 under a quintic time scaling: a joint trajectory at rest at both ends."""
    motion = plan_cartesian(
        arm,
        T0,
        T1,
        profile="quintic",
        linear_speed_limit=LINE_SPEED,
        linear_acceleration_limit=LINE_ACCELERATION,
        q0=q0,
        rate_hz=LINE_RATE_HZ,
        checker=checker,
    )
    if not motion.success:
        raise PickAndPlaceError(f"{what}: {motion.summary()}")
    return motion.trajectory


def plan_pick_and_place(
    arm: Arm | None = None,
    cases: Sequence[int] = (1, 2, 3, 4),
    station: Sequence[float] = STATION,
    station_approach: Sequence[float] = STATION_APPROACH,
    home: np.ndarray | None = None,
    clearance: float = CLEARANCE,
    speed_fraction: float = SPEED_FRACTION,
    progress: Callable[[str], None] | None = None,
    scene: object = None,
    seed: int = 0,
) -> PickAndPlacePlan:
    """Plan the pick and place of the paper's ``cases`` (1..4) into the discharge station.

    Args:
        arm: The arm (default: the paper's).
        cases: Which of the four cases, in order.
        station: Tool position at the discharge station (m).
        station_approach: Tool approach axis there (unit vector, base frame).
        home: Start and end configuration (rad); default :data:`HOME_DEG`.
        clearance: Back-off distance along the tool axis above objects and the station (m).
        speed_fraction: Joint-space moves use this fraction (0, 1] of the speed and
            acceleration limits (the jerk limit scales with it too).
        progress: Called with a short message as each case is planned.
        scene: A :class:`~arm5_pin.collision.Scene`: plan collision free in it (see the module
            docstring).
        seed: Seed of the planner (with a scene; same seed, same motion).

    Raises:
        ValueError: Bad ``cases``, ``clearance`` or ``speed_fraction``.
        PickAndPlaceError: A target cannot be reached (the message says which and why).
    """
    arm = arm if arm is not None else Arm.default()
    cases = list(cases)
    if not cases or any(c not in (1, 2, 3, 4) for c in cases):
        raise ValueError(f"cases: expected case numbers among 1, 2, 3, 4, got {cases}")
    if not clearance > 0:
        raise ValueError(f"clearance: must be > 0 m, got {clearance}")
    if not 0 < speed_fraction <= 1:
        raise ValueError(f"speed_fraction: must be in (0, 1], got {speed_fraction}")
    home = np.radians(HOME_DEG) if home is None else arm.check_q(home, field="home")
    v_lim = arm.velocity_limit * speed_fraction
    a_lim = arm.acceleration_limit * speed_fraction
    checker = None
    planned: list[str] = []
    if scene is not None:
        from ..collision import CollisionChecker

        checker = CollisionChecker(arm, scene)

    q_cases = recovered_cases()
    picks = np.stack([arm.fk(q_cases[c - 1]) for c in cases])
    T_station = _pose(station, station_approach)
    T_station_above = _backed_off(T_station, clearance)
    q_station_above = _solve(arm, T_station_above, home, "above the discharge station", checker)

    parts: list[object] = []
    segments: list[Segment] = []
    clock = 0.0

    def add(kind: str, label: str, traj: object) -> None:
        nonlocal clock
        parts.append(traj)
        segments.append(Segment(kind, label, clock, float(traj.duration)))
        clock += float(traj.duration)

    def joint_move(q_from: np.ndarray, q_to: np.ndarray, label: str) -> None:
        if np.allclose(q_from, q_to, atol=1e-12):
            return
        if checker is not None:
            from ..planning import plan_path

            result = plan_path(arm, q_from, q_to, checker, seed=seed, velocity_limit=v_lim, acceleration_limit=a_lim)
            if not result.success:
                raise PickAndPlaceError(f"{label}: {result.message}")
            planned.append(result.planner)
            add("joint", label, result.trajectory)
            return
        add(
            "joint",
            label,
            plan_move(q_from, q_to, profile="scurve", arm=arm, velocity_limit=v_lim, acceleration_limit=a_lim),
        )

    q = home
    for case, T_pick in zip(cases, picks, strict=True):
        if progress:
            progress(f"case {case}: IK and trajectories")
        log.info("planning case %d", case)
        T_above = _backed_off(T_pick, clearance)
        q_above = _solve(arm, T_above, q_cases[case - 1], f"case {case}: above the object", checker)
        joint_move(q, q_above, f"case {case}: to the object")
        line_in = _line(arm, T_above, T_pick, q_above, f"case {case}: in to the object", checker)
        add("line", f"case {case}: in to the object", line_in)
        q_pick = line_in.q_end
        add("dwell", f"case {case}: take the object", hold(q_pick, DWELL))
        line_out = _line(arm, T_pick, T_above, q_pick, f"case {case}: back out", checker)
        add("line", f"case {case}: back out", line_out)
        joint_move(line_out.q_end, q_station_above, f"case {case}: to the station")
        line_down = _line(
            arm, T_station_above, T_station, q_station_above, f"case {case}: down to the station", checker
        )
        add("line", f"case {case}: down to the station", line_down)
        add("dwell", f"case {case}: release the object", hold(line_down.q_end, DWELL))
        line_up = _line(arm, T_station, T_station_above, line_down.q_end, f"case {case}: up from the station", checker)
        add("line", f"case {case}: up from the station", line_up)
        q = line_up.q_end
    joint_move(q, home, "back home")

    trajectory = concatenate(*parts, tol=1e-6)
    metrics = compute_metrics(trajectory)
    _, Q = trajectory.resample(200.0)
    within_limits = bool(np.all(arm.within_limits(Q, tol=1e-9)))
    within_speeds = metrics.within(arm.velocity_limit, arm.acceleration_limit)
    collision = None
    if checker is not None:
        from ..collision import check_motion

        if progress:
            progress("continuous collision check of the whole motion")
        collision = check_motion(trajectory, checker)
    return PickAndPlacePlan(
        trajectory=trajectory,
        segments=segments,
        picks=picks,
        station=T_station,
        metrics=metrics,
        within_limits=within_limits,
        within_speeds=within_speeds,
        cases=cases,
        collision=collision,
        scene=scene,
        planned=planned,
    )
