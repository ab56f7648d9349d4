"""`plan_path`: collision-free motion between configurations or to a tool target (OMPL, coal, the trajectory module).

How a plan is made:

1. The start is checked exactly (coal); a tool-target goal is solved through every closed-form
   branch and DLS runs, and the collision-free answers become the goal states (all of them:
   the planner reaches whichever it can); a configuration goal is checked exactly.
2. If the straight joint-space move is free, that is the path. Otherwise OMPL plans
   (RRT-Connect by default; ``planner=`` picks another) with the fast sphere model as its
   validity check: states are checked with spheres grown by ``inflate``, and a motion
   validator checks each whole edge in one compiled call, sampled finely enough that nothing
   can be tunnelled through (see :meth:`~arm5_pin.collision.spheres.SphereChecker.motion_free`).
3. The path is shortened and smoothed by OMPL's simplifier (the same checks), then verified
   exactly and continuously with coal (:func:`~arm5_pin.collision.check_motion`).
4. It is timed as a rest-to-rest spline through the waypoints within the speed, acceleration and
   jerk limits (:func:`~arm5_pin.trajectory.plan_via`); if that spline leaves the verified path
   into a collision, each segment becomes a synchronised S-curve move
   (:func:`~arm5_pin.trajectory.plan_move`), which follows the path exactly. The timed
   trajectory is checked continuously once more.

Same arguments and ``seed``, same result.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> from arm5_pin.collision import CollisionChecker, Scene
    >>> arm = Arm.default()
    >>> scene = Scene.paper()
    >>> scene.add_box("crate", (0.06, 0.06, 0.5), (0.0, 0.2, 0.25))
    >>> checker = CollisionChecker(arm, scene)
    >>> q0, q1 = np.radians([30, 90, 0, 0, 90]), np.radians([150, 90, 0, 0, 90])
    >>> result = plan_path(arm, q0, q1, checker, seed=1)
    >>> result.status, result.report.free
    (<PlanStatus.SOLVED: 'solved'>, True)
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from .. import _validate as v
from ..collision import CollisionChecker, check_motion, filter_ik
from ..collision.checker import Contact
from ..collision.motion import MotionReport
from ..exceptions import InputError

log = logging.getLogger(__name__)

#: Planners by name (OMPL geometric planners).
PLANNERS = ("rrtconnect", "rrt", "rrtstar", "aorrtc", "informedrrtstar", "prm", "kpiece", "bitstar")


class PlanningInputError(InputError):
    """A bad argument of :func:`plan_path` (the message names it)."""


class PlanStatus(StrEnum):
    """How a plan ended."""

    SOLVED = "solved"
    START_IN_COLLISION = "start_in_collision"
    GOAL_IN_COLLISION = "goal_in_collision"
    GOAL_UNREACHABLE = "goal_unreachable"
    NO_PATH = "no_path"


@dataclass
class PlanResult:
    """The answer of :func:`plan_path`.

    Attributes:
        status: :class:`PlanStatus`.
        trajectory: The timed motion (trajectory protocol), or None unless solved.
        path: ``(K, n)`` waypoints (rad) joined by straight joint-space segments, or None.
        planning_time: Seconds spent finding and simplifying the path (IK and checks included).
        total_time: Seconds for everything, timing and final checks included.
        checks: Configurations checked by the sphere model (states and edge samples).
        exact_checks: Exact (coal) queries made (start, goal, path and trajectory checks).
        message: A sentence for a person.
        contact: For ``start_in_collision`` / ``goal_in_collision``, the pair that collides.
        report: The final continuous check of the trajectory (:class:`MotionReport`).
        goal: The goal configuration that was reached (rad), or None.
        planner: The planner that was used (``"straight"`` when the direct move was free).
    """

    status: PlanStatus
    trajectory: object | None
    path: np.ndarray | None
    planning_time: float
    total_time: float
    checks: int
    exact_checks: int
    message: str
    contact: Contact | None = None
    report: MotionReport | None = None
    goal: np.ndarray | None = None
    planner: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == PlanStatus.SOLVED

    @property
    def length(self) -> float:
        """Joint-space length of the path (rad, Euclidean), NaN without one."""
        if self.path is None:
            return math.nan
        return float(np.sum(np.linalg.norm(np.diff(self.path, axis=0), axis=1)))


class _Counter:
    def __init__(self) -> None:
        self.checks = 0


def _ompl():
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    return ob, og, ou


def _planner(name: str, si, og):
    classes = {
        "rrtconnect": "RRTConnect",
        "rrt": "RRT",
        "rrtstar": "RRTstar",
        "aorrtc": "AORRTC",
        "informedrrtstar": "InformedRRTstar",
        "prm": "PRM",
        "kpiece": "KPIECE1",
        "bitstar": "BITstar",
    }
    cls = getattr(og, classes[name], None)
    if cls is None:
        raise PlanningInputError("planner", f"{name!r} is not in this OMPL build")
    return cls(si)


def _ompl_path(
    spheres, q_start: np.ndarray, goals: np.ndarray, lower, upper, planner: str, time_limit: float, seed: int, simplify
) -> tuple[np.ndarray | None, int]:
    ob, og, ou = _ompl()
    n = len(q_start)
    counter = _Counter()
    special = [q_start, *goals]  # exactly checked already: always valid
    # a start or goal that the grown spheres call blocked gets its edges checked exactly
    blocked = [p for p in special if spheres.in_collision(p)]
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()
    buf = np.empty(n)
    nq = n

    def values(s) -> np.ndarray:
        for i in range(nq):
            buf[i] = s[i]
        return buf.copy()

    def is_special(q: np.ndarray) -> bool:
        return any(np.array_equal(q, p) for p in special)

    def is_blocked(q: np.ndarray) -> bool:
        return any(np.array_equal(q, p) for p in blocked)

    def valid(s) -> bool:
        q = values(s)
        counter.checks += 1
        return is_special(q) or not spheres.in_collision(q)

    class Edges(ob.MotionValidator):
        def checkMotion(self, s1, s2, *rest):  # noqa: N802 (OMPL's name)
            a, b = values(s1), values(s2)
            k = max(1, math.ceil(float(spheres.swept(a, b)) / (2.0 * spheres.inflate)))
            counter.checks += k + 1
            if blocked and (is_blocked(a) or is_blocked(b)):
                return spheres.motion_free(a, b) or _edge_exact(a, b)
            return spheres.motion_free(a, b)

    def _edge_exact(a: np.ndarray, b: np.ndarray) -> bool:
        # an edge out of a start or goal that the grown spheres call blocked: the exact continuous check
        counter.checks += 1
        return check_motion(np.stack([a, b]), _edge_exact.checker).free

    _edge_exact.checker = spheres.exact_checker
    ss.setStateValidityChecker(valid)
    mv = Edges(si)
    si.setMotionValidator(mv)
    start = space.allocState()
    for i in range(n):
        start[i] = float(q_start[i])
    ss.setStartState(start)
    goal_states = ob.GoalStates(si)
    for g in goals:
        st = space.allocState()
        for i in range(n):
            st[i] = float(g[i])
        goal_states.addState(st)
    ss.setGoal(goal_states)
    ss.setPlanner(_planner(planner, si, og))
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed))
        ss.setup()
        status = ss.solve(float(time_limit))
        if not ss.haveExactSolutionPath():
            return None, counter.checks
        if simplify:
            ss.simplifySolution(float(time_limit))
        path = ss.getSolutionPath()
        out = np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])
    finally:
        ou.setLogLevel(level)
    log.debug("OMPL %s: %s, %d states", planner, status, len(out))
    return out, counter.checks


def _time_path(arm, path: np.ndarray, checker: CollisionChecker, limits: dict) -> tuple[object, MotionReport, int]:
    from ..trajectory import TrajectoryError, concatenate, plan_move, plan_via

    tries = []
    if len(path) > 2:
        try:
            tries.append(plan_via(path, kind="quintic", arm=arm, **limits))
        except (TrajectoryError, ValueError) as exc:
            log.debug("spline through the path refused: %s", exc)
    tries.append(concatenate(*[plan_move(a, b, arm=arm, **limits) for a, b in zip(path[:-1], path[1:], strict=True)]))
    checks = 0
    for traj in tries:
        report = check_motion(traj, checker)
        checks += report.checks
        if report.free:
            return traj, report, checks
    return tries[-1], report, checks


def plan_path(
    arm,
    q_start: object,
    goal: object,
    checker: CollisionChecker,
    *,
    mode: str = "pose",
    planner: str = "rrtconnect",
    time_limit: float = 1.0,
    seed: int = 0,
    simplify: bool = True,
    velocity_limit: object = None,
    acceleration_limit: object = None,
    jerk_limit: object = None,
) -> PlanResult:
    """A collision-free, timed motion from ``q_start`` to ``goal`` (see the module docstring).

    Args:
        arm: The arm.
        q_start: Start configuration (rad), ``(n,)``, within the joint limits.
        goal: A configuration ``(n,)`` (rad), or a tool target for ``solve_ik`` (a 4x4 pose; a
            position for ``mode="position"``).
        checker: The :class:`~arm5_pin.collision.CollisionChecker` of the arm in its scene; its
            ``inflate`` (m) is the clearance the planner keeps on the sphere model.
        mode: IK mode for a tool target (``"pose"``, ``"position+axis"``, ``"position"``).
        planner: One of :data:`PLANNERS` (OMPL), default RRT-Connect.
        time_limit: Seconds OMPL may search (and again simplify).
        seed: Seed of the planner's random numbers (same seed, same answer).
        simplify: Shorten and smooth the path (OMPL's simplifier).
        velocity_limit, acceleration_limit, jerk_limit: Limits for the timing (default: the arm's).

    Returns:
        :class:`PlanResult`; statuses are values, not exceptions.

    Raises:
        PlanningInputError: Unknown planner, bad time limit, a start outside the joint limits.
        ConfigurationError / CollisionInputError: Malformed configurations.
    """
    t0 = time.perf_counter()
    if planner not in PLANNERS:
        raise PlanningInputError("planner", f"expected one of {', '.join(PLANNERS)}, got {planner!r}")
    time_limit = v.positive(time_limit, "time_limit", error=PlanningInputError, unit="s")
    seed = v.integer(seed, "seed", error=PlanningInputError, minimum=0)
    if checker.arm is not arm:
        raise PlanningInputError("checker", "was built for another arm")
    q_start = arm.check_q(q_start, field="q_start")
    if not arm.within_limits(q_start, tol=1e-9):
        raise PlanningInputError("q_start", f"outside the joint limits: {np.round(q_start, 4).tolist()}")
    q_start = arm.clip_to_limits(q_start)
    spheres = checker.spheres
    spheres.exact_checker = checker
    if spheres.inflate <= 0:
        raise PlanningInputError("checker", "plan_path needs a checker with inflate > 0 m")
    limits = {"velocity_limit": velocity_limit, "acceleration_limit": acceleration_limit, "jerk_limit": jerk_limit}
    exact = 1

    def done(status, message, contact=None, path=None, traj=None, report=None, goal_q=None, checks=0, used=""):
        t = time.perf_counter() - t0
        return PlanResult(status, traj, path, t_plan or t, t, checks, exact, message, contact, report, goal_q, used)

    t_plan = None
    start_report = checker.check(q_start)
    if start_report.in_collision:
        return done(
            PlanStatus.START_IN_COLLISION, f"the start is in collision: {start_report}", start_report.contacts[0]
        )
    G = np.asarray(goal, dtype=float)
    if G.shape == (arm.nq,):
        goal_q = arm.check_q(G, field="goal")
        if not arm.within_limits(goal_q, tol=1e-9):
            raise PlanningInputError("goal", f"outside the joint limits: {np.round(goal_q, 4).tolist()}")
        goal_q = arm.clip_to_limits(goal_q)
        exact += 1
        rep = checker.check(goal_q)
        if rep.in_collision:
            return done(PlanStatus.GOAL_IN_COLLISION, f"the goal is in collision: {rep}", rep.contacts[0])
        goals = goal_q[None]
    else:
        res = filter_ik(arm, goal, checker, mode=mode, q_ref=q_start)
        exact += max(1, res.candidates)
        if res.status == "unreachable":
            return done(PlanStatus.GOAL_UNREACHABLE, "no IK answer reaches the tool target within the joint limits")
        if res.status == "collision":
            msg = f"every IK answer for the target is in collision ({res.candidates} tried): {res.contact}"
            return done(PlanStatus.GOAL_IN_COLLISION, msg, res.contact)
        goals = res.solutions

    # the straight move first
    checks = 0
    path, used = None, ""
    for g in goals:
        k = max(1, math.ceil(float(spheres.swept(q_start, g)) / (2.0 * spheres.inflate)))
        checks += k + 1
        if spheres.motion_free(q_start, g):
            path, used = np.stack([q_start, g]), "straight"
            break
    if path is None:
        path, c = _ompl_path(spheres, q_start, goals, arm.lower, arm.upper, planner, time_limit, seed, simplify)
        checks += c
        used = planner
    if path is None:
        t_plan = time.perf_counter() - t0
        return done(PlanStatus.NO_PATH, f"{planner} found no path within {time_limit:g} s", checks=checks, used=used)
    path_report = check_motion(path, checker)
    exact += path_report.checks
    if not path_report.free:  # the sphere model is conservative: this means a bug, say so loudly
        log.error("the planned path collides exactly (%s); refusing it", path_report)
        t_plan = time.perf_counter() - t0
        return done(PlanStatus.NO_PATH, f"the planned path failed the exact check: {path_report}", checks=checks)
    t_plan = time.perf_counter() - t0
    traj, report, c = _time_path(arm, path, checker, limits)
    exact += c
    if not report.free:
        return done(PlanStatus.NO_PATH, f"the timed motion collides: {report}", path=path, checks=checks, used=used)
    goal_q = path[-1]
    clear = report.min_clearance * 1e3
    msg = f"solved with {used}: {len(path)} waypoints, {traj.duration:.2f} s, clearance {clear:.1f} mm"
    return done(PlanStatus.SOLVED, msg, None, path, traj, report, goal_q, checks, used)
