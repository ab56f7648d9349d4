"""`plan_path`: collision-free motion between configurations or to a tool target (OMPL, coal, the trajectory module).

How a plan is made:

1. The start is checked exactly (coal; closer than the contact tolerance of
   :func:`~arm5_pin.collision.check_motion`, 0.1 mm, counts as touching); a tool-target goal
   is solved through every closed-form branch and DLS runs, and the collision-free answers
   become the goal states (all of them: the planner reaches whichever it can); a configuration
   goal is checked exactly.
2. If the straight joint-space move is free, that is the path. Otherwise OMPL plans
   (RRT-Connect by default; ``planner=`` picks another) with the fast sphere model as its
   validity check: states are checked with spheres grown by ``inflate``, and a motion
   validator checks each whole edge in one compiled call by conservative advancement on the
   spheres, so that nothing can be tunnelled through (see
   :meth:`~arm5_pin.collision.spheres.SphereChecker.edge_free`).
3. The path is shortened by greedy shortcuts on the same edge check (from each kept waypoint, the
   farthest later one that a straight edge reaches; forwards, then backwards), then verified
   exactly and continuously with coal: first sampled finely enough with coal's security margin
   (:func:`~arm5_pin.collision.motion.sweep_free`), and where that finds it closer than the
   margin, by :func:`~arm5_pin.collision.check_motion`.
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
    >>> scene.add_box("crate", (0.06, 0.06, 0.5), (0.0, 0.12, 0.25))  # across the straight move
    >>> checker = CollisionChecker(arm, scene)
    >>> q0, q1 = np.radians([30, 90, 0, 0, 90]), np.radians([150, 90, 0, 0, 90])
    >>> result = plan_path(arm, q0, q1, checker, seed=1)
    >>> result.status, result.planner, result.report.free
    (<PlanStatus.SOLVED: 'solved'>, 'rrtconnect', True)
"""

from __future__ import annotations

import atexit
import logging
import math
import threading
import time
import weakref
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from .. import _validate as v
from ..collision import CollisionChecker, check_motion, filter_ik
from ..collision.checker import Contact
from ..collision.motion import TOLERANCE, MotionReport, sweep_free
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
        planning_time: Seconds spent finding and simplifying the path (start and goal checks, IK,
            the straight-move test, OMPL and the shortcuts).
        total_time: Seconds for everything: planning, the exact verification of the path, the
            timing and the continuous check of the timed trajectory.
        checks: Configurations checked by the sphere model (states and edge samples).
        exact_checks: Exact (coal) queries made (start, goal, path and trajectory checks).
        message: A sentence for a person.
        contact: For ``start_in_collision`` / ``goal_in_collision``, the pair that collides.
        report: The final continuous check of the trajectory (:class:`MotionReport`).
        goal: The goal configuration that was reached (rad), or None.
        planner: The planner that was used (``"straight"`` when the direct move was free).
        verify_time: Seconds of the exact (coal) verification of the path, or None.
        planning_cpu, verify_cpu: The same two as CPU time of the process (s).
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
    verify_time: float | None = None
    planning_cpu: float = math.nan
    verify_cpu: float | None = None

    @property
    def success(self) -> bool:
        return self.status == PlanStatus.SOLVED

    @property
    def length(self) -> float:
        """Joint-space length of the path (rad, Euclidean), NaN without one."""
        if self.path is None:
            return math.nan
        return float(np.sum(np.linalg.norm(np.diff(self.path, axis=0), axis=1)))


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


class _Space:
    """The OMPL state space and space information of one sphere model within given joint bounds.

    Kept between plans (making them costs more than a short plan takes); each plan makes its own
    problem definition and planner after seeding OMPL, so the answers do not depend on earlier plans.
    The validity and motion checks OMPL calls go to the current plan (:class:`_Edges`).
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        ob, _, _ = _ompl()
        n = len(lower)
        self.n = n
        self.current: _Edges | None = None
        self.space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        for i in range(n):
            bounds.setLow(i, float(lower[i]))
            bounds.setHigh(i, float(upper[i]))
        self.space.setBounds(bounds)
        self.si = ob.SpaceInformation(self.space)
        this = weakref.ref(self)  # no reference cycle through OMPL's callbacks
        idx = range(n)

        def valid(s) -> bool:
            return this().current.valid(tuple([s[i] for i in idx]))

        class Motion(ob.MotionValidator):
            def checkMotion(self, s1, s2, *rest):  # noqa: N802 (OMPL's name)
                return this().current.motion(tuple([s1[i] for i in idx]), tuple([s2[i] for i in idx]))

        self.si.setStateValidityChecker(valid)
        self.si.setMotionValidator(Motion(self.si))
        self.si.setup()

    def state(self, q: np.ndarray):
        s = self.space.allocState()
        for i in range(self.n):
            s[i] = float(q[i])
        return s


#: The spaces of the sphere models planned with, per joint bounds (dropped with the model).
_SPACES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: OMPL's random seed and log level are the process's: one plan at a time.
_OMPL_LOCK = threading.Lock()
atexit.register(_SPACES.clear)  # OMPL's objects go before the interpreter does


def _space_for(spheres, lower: np.ndarray, upper: np.ndarray) -> _Space:
    per_bounds = _SPACES.setdefault(spheres, {})
    key = (tuple(lower.tolist()), tuple(upper.tolist()))
    if key not in per_bounds:
        per_bounds[key] = _Space(lower, upper)
    return per_bounds[key]


class _Edges:
    """The validity and edge checks of one plan on the sphere model.

    The start and the goals were checked exactly: always valid. One that the grown spheres call
    blocked (free, but closer than the growth to something) gets its edges checked with less
    growth (finer samples), exactly if even that fails. ``checks`` counts sphere-model samples.
    """

    def __init__(self, spheres, ends: list[np.ndarray]) -> None:
        self.spheres = spheres
        self.checks = 0
        self.special: dict[tuple[float, ...], float] = {}
        for p in ends:
            infl = spheres.inflate
            while infl > spheres.inflate / 4 and not spheres.state_free(p, infl):
                infl /= 2
            self.special[tuple(p.tolist())] = infl if spheres.state_free(p, infl) else 0.0

    def valid(self, t: tuple) -> bool:
        self.checks += 1
        return t in self.special or self.spheres.state_free(np.array(t))

    def motion(self, ta: tuple, tb: tuple) -> bool:
        a, b = np.array(ta), np.array(tb)
        default = self.spheres.inflate
        infl = min(self.special.get(ta, default), self.special.get(tb, default))
        if infl > 0:
            free, samples = self.spheres.edge_free(a, b, infl)
            self.checks += samples
            return free
        # an edge out of a start or goal that even slightly grown spheres call blocked
        if self.special.get(tb) == 0.0:
            a, b = b, a
        free, c = _walk_out(self.spheres, self.spheres.exact_checker, a, b)
        self.checks += c
        return free


def _ompl_path(
    spheres, q_start: np.ndarray, goals: np.ndarray, lower, upper, planner: str, time_limit: float, seed: int, simplify
) -> tuple[np.ndarray | None, int]:
    ob, og, ou = _ompl()
    edges = _Edges(spheres, [q_start, *goals])
    with _OMPL_LOCK:
        space = _space_for(spheres, np.asarray(lower, dtype=float), np.asarray(upper, dtype=float))
        level = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_NONE)
        try:
            # seeded before OMPL makes any generator of this plan (0 is not a seed; OMPL's note that
            # generators of earlier plans exist is silenced: each plan's own are made after this)
            ou.RNG.setSeed(int(seed) + 1)
            space.current = edges
            problem = ob.ProblemDefinition(space.si)
            problem.addStartState(space.state(q_start))
            goal_states = ob.GoalStates(space.si)
            for g in goals:
                goal_states.addState(space.state(g))
            problem.setGoal(goal_states)
            solver = _planner(planner, space.si, og)
            solver.setProblemDefinition(problem)
            solver.setup()
            # a timed condition checked in the planner's loop (``solve(seconds)`` starts a thread)
            status = solver.solve(ob.timedPlannerTerminationCondition(float(time_limit)))
            if not problem.hasExactSolution():
                return None, edges.checks
            path = problem.getSolutionPath()
            n = space.n
            out = np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])
            if simplify:  # shortcut, drop needless vertices (the timing smooths the corners)
                out = _shortcut(out, edges.motion, spheres.state_free)
        finally:
            space.current = None
            ou.setLogLevel(level)
    log.debug("OMPL %s: %s, %d states", planner, status, len(out))
    return out, edges.checks


def _walk_out(spheres, checker: CollisionChecker, a: np.ndarray, b: np.ndarray) -> tuple[bool, int]:
    """Whether the straight move a -> b is free, for an ``a`` in a tight spot: exact conservative
    advancement (coal's distance, no point moving farther than :meth:`swept` allows) until the spheres
    grown by a quarter of the inflation are free, the rest of the edge on those spheres."""
    tiny = spheres.inflate / 4
    rate = float(spheres.swept(a, b))
    s_, checks = 0.0, 0
    while s_ < 1.0:
        q = a + s_ * (b - a)
        if spheres.state_free(q, tiny):
            free, c = spheres.edge_free(q, b, tiny)
            return free, checks + c
        d = checker.clearance(q)
        checks += 1
        if d <= 1e-4:
            return False, checks
        s_ += d / rate if rate > 0 else 1.0
    return not checker.in_collision(b), checks + 1


def _shortcut(path: np.ndarray, motion, state_free) -> np.ndarray:
    """Greedy shortcuts: from each kept waypoint, the farthest later one that the straight edge reaches
    (``motion(a, b)`` on tuples, the planner's own edge check), then the same from the end backwards.

    Deterministic, and each pass checks at most K^2 / 2 edges (K waypoints); the joints of the
    shortened path are the planner's own waypoints, so every kept edge has been checked. A
    candidate whose middle the grown spheres call blocked (``state_free``) is refused at once
    (most long shortcuts in clutter are blocked there).
    """

    def mid(a: tuple, b: tuple) -> np.ndarray:
        return (np.array(a) + np.array(b)) / 2.0

    def one_pass(P: list[tuple]) -> list[tuple]:
        out, i = [P[0]], 0
        while i < len(P) - 1:
            j = len(P) - 1
            while j > i + 1 and not (state_free(mid(P[i], P[j])) and motion(P[i], P[j])):
                j -= 1
            out.append(P[j])
            i = j
        return out

    P = [tuple(p.tolist()) for p in path]
    if len(P) <= 2:
        return path
    P = one_pass(P)
    if len(P) > 2:
        P = one_pass(P[::-1])[::-1]
    return np.array(P)


def _touching(checker: CollisionChecker, q: np.ndarray) -> Contact | None:
    """The colliding pair at ``q``, or the closest one if it is within the contact tolerance, else None.

    The sphere model grown by the tolerance answers first: spheres that cover every shape and are
    free by the tolerance prove the shapes are (a few microseconds); otherwise coal decides.
    """
    if checker.spheres.state_free(q, TOLERANCE):
        return None
    report = checker.check(q)
    if report.in_collision:
        return report.contacts[0]
    if sweep_free(q[None], checker, TOLERANCE)[0]:  # coal with the tolerance as security margin
        return None
    d = checker.distance(q)
    return d.closest if d.distance <= TOLERANCE else None


def _escape(spheres, checker, p: np.ndarray, lower, upper, rng: list) -> tuple[np.ndarray, int]:
    """``p`` itself if the grown spheres call it free, else a nearby configuration they call free that
    the straight move from ``p`` reaches without collision (exact check); ``p`` if none is found.
    ``rng``: ``[seed]``, replaced by its generator when first needed (most ends need none)."""
    if spheres.state_free(p):
        return p, 1
    if not isinstance(rng[0], np.random.Generator):
        rng[0] = np.random.default_rng(rng[0])
    checks = 1
    # the largest growth at which the spheres call p free: edges out of it are then checked on the
    # spheres grown that much (the same guarantee, finer samples), coal only where that fails
    infl = spheres.inflate / 2
    while infl > spheres.inflate / 16 and not spheres.state_free(p, infl):
        infl /= 2
        checks += 1
    if not spheres.state_free(p, infl):
        infl = 0.0
    candidates = []
    for radius in (0.03, 0.08, 0.2, 0.4):
        for _ in range(8):
            u = rng[0].normal(size=len(p))
            q = np.clip(p + radius * u / np.linalg.norm(u), lower, upper)
            checks += 1
            if not spheres.state_free(q):
                continue
            if infl > 0:  # the spheres first, for every candidate
                free, c = spheres.edge_free(p, q, infl)
                checks += c
                if free:
                    return q, checks
            candidates.append(q)
    for q in candidates:  # then coal
        free, c = _walk_out(spheres, checker, p, q)
        checks += c
        if free:
            return q, checks
    return p, checks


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
        time_limit: Seconds OMPL may search.
        seed: Seed of the planner's random numbers (same seed, same answer).
        simplify: Shorten the path (greedy shortcuts between its waypoints).
        velocity_limit, acceleration_limit, jerk_limit: Limits for the timing (default: the arm's).

    Returns:
        :class:`PlanResult`; statuses are values, not exceptions.

    Raises:
        PlanningInputError: Unknown planner, bad time limit, a start outside the joint limits.
        ConfigurationError / CollisionInputError: Malformed configurations.
    """
    t0, c0 = time.perf_counter(), time.process_time()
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
        return PlanResult(
            status,
            traj,
            path,
            t_plan or t,
            t,
            checks,
            exact,
            message,
            contact,
            report,
            goal_q,
            used,
            t_verify,
            cpu_plan or time.process_time() - c0,
            cpu_verify,
        )

    t_plan = t_verify = cpu_plan = cpu_verify = None
    contact = _touching(checker, q_start)
    if contact is not None:
        return done(PlanStatus.START_IN_COLLISION, f"the start is in collision: {contact}", contact)
    G = np.asarray(goal, dtype=float)
    if G.shape == (arm.nq,):
        goal_q = arm.check_q(G, field="goal")
        if not arm.within_limits(goal_q, tol=1e-9):
            raise PlanningInputError("goal", f"outside the joint limits: {np.round(goal_q, 4).tolist()}")
        goal_q = arm.clip_to_limits(goal_q)
        exact += 1
        contact = _touching(checker, goal_q)
        if contact is not None:
            return done(PlanStatus.GOAL_IN_COLLISION, f"the goal is in collision: {contact}", contact)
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
        free, k = spheres.edge_free(q_start, g)
        checks += k
        if free:
            path, used = np.stack([q_start, g]), "straight"
            break
    if path is None:
        # starts and goals that the grown spheres call blocked (free, but close to something) are
        # left along a short, exactly checked move first, so the planner never starts in a tight spot
        rng = [seed]
        start_e, c = _escape(spheres, checker, q_start, arm.lower, arm.upper, rng)
        checks += c
        goals_e = []
        for g in goals:
            g_e, c = _escape(spheres, checker, g, arm.lower, arm.upper, rng)
            goals_e.append(g_e)
            checks += c
        goals_e = np.array(goals_e)
        path, c = _ompl_path(spheres, start_e, goals_e, arm.lower, arm.upper, planner, time_limit, seed, simplify)
        checks += c
        used = planner
        if path is not None:
            reached = int(np.argmin(np.linalg.norm(goals_e - path[-1], axis=1)))
            head = [q_start] if not np.array_equal(start_e, q_start) else []
            tail = [goals[reached]] if not np.array_equal(goals_e[reached], goals[reached]) else []
            path = np.array([*head, *path, *tail])
    if path is None:
        t_plan = time.perf_counter() - t0
        return done(PlanStatus.NO_PATH, f"{planner} found no path within {time_limit:g} s", checks=checks, used=used)
    t_plan, cpu_plan = time.perf_counter() - t0, time.process_time() - c0
    quick, c = sweep_free(path, checker, spheres.inflate / 2)  # exact (coal), free by a margin
    exact += c
    path_report = check_motion(path, checker) if not quick else None  # close somewhere: decide exactly
    exact += path_report.checks if path_report else 0
    t_verify, cpu_verify = time.perf_counter() - t0 - t_plan, time.process_time() - c0 - cpu_plan
    if path_report is not None and not path_report.free:  # the sphere model is conservative: a bug
        log.error("the planned path collides exactly (%s); refusing it", path_report)
        return done(PlanStatus.NO_PATH, f"the planned path failed the exact check: {path_report}", checks=checks)
    traj, report, c = _time_path(arm, path, checker, limits)
    exact += c
    if not report.free:
        return done(PlanStatus.NO_PATH, f"the timed motion collides: {report}", path=path, checks=checks, used=used)
    goal_q = path[-1]
    clear = report.min_clearance * 1e3
    msg = f"solved with {used}: {len(path)} waypoints, {traj.duration:.2f} s, clearance {clear:.1f} mm"
    return done(PlanStatus.SOLVED, msg, None, path, traj, report, goal_q, checks, used)
