"""`plan_path`: collision-free motion between configurations or to a tool target (OMPL, the sphere cover, coal).

How a plan is made:

1. The start is checked (closer than the contact tolerance of
   :func:`~arm5_pin.collision.check_motion`, 0.1 mm, counts as touching): the sphere cover grown by
   the tolerance settles it when it is free, the URDF's meshes (coal) otherwise; a tool-target goal
   is solved through every closed-form branch and DLS runs, and the collision-free answers become
   the goal states (all of them: the planner reaches whichever it can); a configuration goal is
   checked like the start.
2. If the straight joint-space move is free on the sphere cover, that is the path. Otherwise OMPL
   plans (RRT-Connect by default; ``planner=`` picks another) on the cover: states are checked
   with the spheres grown by ``clearance`` (default 2 mm), and a motion validator checks each
   whole edge in one compiled call by conservative advancement with a speed bound per shape
   (:meth:`~arm5_pin.collision.spheres.SphereChecker.edge_free`), so that nothing can be tunnelled
   through. A start or goal that the grown cover calls blocked (free, but closer to something than
   the cover reaches beyond the meshes) is left by a short move checked exactly on the meshes.
3. The path is shortened by greedy shortcuts on the same edge check (from each kept waypoint, the
   farthest later one that a straight edge reaches; forwards, then backwards).
4. The final check: every segment of the path must hold a proof that it is free: the edge check on
   the cover (which contains every mesh, so free there is free for the meshes), or the exact walk
   on the meshes out of a tight spot. A segment without one is checked now, on the cover and, near
   contact, exactly (:func:`~arm5_pin.collision.check_motion`); a path that touches is never
   reported solved.
5. It is timed along its own straight segments: each a rest-to-rest S-curve move with one time
   scaling for all joints (within the speed, acceleration and jerk limits), so the motion stays on
   the proven path.

``PlanResult.total_time`` is what the call took (planning, the final check and the timing).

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
    >>> result.status, result.planner, result.report.success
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
from .._deprecation import renamed, renamed_attribute
from ..collision import CollisionChecker, check_motion, filter_ik
from ..collision.checker import Contact
from ..collision.motion import TOLERANCE, IKFilterStatus, MotionReport, sweep_free
from ..collision.query import CollisionStatus
from ..dynamics.topp import TimingError
from ..exceptions import InputError

log = logging.getLogger(__name__)

#: Default clearance (m) the planner keeps on the sphere cover (see ``plan_path(clearance=...)``).
CLEARANCE = 0.002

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
    TORQUE_LIMIT = "torque_limit"


@dataclass(kw_only=True)
class PlanResult:
    """The answer of :func:`plan_path` (built by keyword).

    Attributes:
        status: :class:`PlanStatus`.
        trajectory: The timed motion (trajectory protocol), or None unless solved.
        path: ``(K, n)`` waypoints (rad) joined by straight joint-space segments, or None.
        total_time: Seconds the call took, what the caller waits for (wall clock): planning,
            the final check and the timing. The headline figure.
        planning_time: The part of it spent finding and simplifying the path (start and goal
            checks, IK, the straight-move test, OMPL and the shortcuts).
        checks: Configurations checked on the sphere cover (states and edge samples).
        exact_checks: Exact queries on the URDF's meshes (coal): the start and goal where the cover
            is not enough, the IK answers, the walks out of tight spots.
        message: A sentence for a person.
        contact: For ``start_in_collision`` / ``goal_in_collision``, the pair that collides.
        report: The final check of the path (:class:`MotionReport`): ``free`` when every segment
            is proven free; ``min_clearance`` is what is proven, a lower bound: 0.0 (no contact)
            on the cover, which only proves that the meshes do not touch; for a path refused by
            the final check, the exact report of the segment that touches.
        qf: The goal configuration that was reached (rad), or None (``goal`` is its old name).
        planner: The planner that was used (``"straight"`` when the direct move was free).
        verify_time: Seconds of the final check, or None.
        planning_cpu, verify_cpu, total_cpu: The same three as CPU time of the process (s).
        torque: With servo models in the arm's description, the torque check of the timed motion
            (:class:`~arm5_pin.dynamics.check.TorqueReport`), else None.
        success: ``status`` is ``solved`` (derived).
    """

    status: PlanStatus
    trajectory: object | None = None
    path: np.ndarray | None = None
    planning_time: float
    total_time: float
    checks: int = 0
    exact_checks: int = 0
    message: str
    contact: Contact | None = None
    report: MotionReport | None = None
    qf: np.ndarray | None = None
    planner: str = ""
    verify_time: float | None = None
    planning_cpu: float = math.nan
    verify_cpu: float | None = None
    total_cpu: float = math.nan
    torque: object | None = None

    @property
    def success(self) -> bool:
        """A collision-free timed motion was found (``status`` is ``solved``)."""
        return self.status is PlanStatus.SOLVED

    goal = renamed_attribute("qf")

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

    def __init__(self, spheres, checker, ends: list[np.ndarray], clearance: float) -> None:
        self.spheres = spheres
        self.checker = checker
        self.clearance = clearance
        self.checks = 0
        self.exact = 0
        #: segments proven free, (a, b) as tuples: on the cover ("cover") or on the meshes ("meshes")
        self.certified: dict[tuple[tuple, tuple], str] = {}
        self.special: dict[tuple[float, ...], float] = {}
        for p in ends:
            self.special[tuple(p.tolist())], c = _end_inflation(spheres, p, clearance, clearance / 4)
            self.checks += c

    def valid(self, t: tuple) -> bool:
        self.checks += 1
        return t in self.special or self.spheres.state_free(np.array(t), self.clearance)

    def state_free(self, q: np.ndarray) -> bool:
        return self.spheres.state_free(q, self.clearance)

    def motion(self, ta: tuple, tb: tuple) -> bool:
        a, b = np.array(ta), np.array(tb)
        default = self.clearance
        infl = min(self.special.get(ta, default), self.special.get(tb, default))
        if infl > 0:
            free, samples = self.spheres.edge_free(a, b, infl)
            self.checks += samples
            if free:
                self.certified[ta, tb] = "cover"
            return free
        # an edge out of a start or goal that even slightly grown spheres call blocked
        if self.special.get(tb) == 0.0:
            a, b = b, a
        free, c, e = _walk_out(self.spheres, self.checker, a, b, self.clearance)
        self.checks += c
        self.exact += e
        if free:
            self.certified[ta, tb] = "meshes"
        return free


def _ompl_path(
    edges: _Edges,
    q_start: np.ndarray,
    goals: np.ndarray,
    lower,
    upper,
    planner: str,
    time_limit: float,
    seed: int,
    simplify: bool,
) -> np.ndarray | None:
    ob, og, ou = _ompl()
    spheres = edges.spheres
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
                return None
            path = problem.getSolutionPath()
            n = space.n
            out = np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])
            if simplify:  # shortcut, drop needless vertices (the timing smooths the corners)
                out = _shortcut(out, edges.motion, edges.state_free)
        finally:
            space.current = None
            ou.setLogLevel(level)
    log.debug("OMPL %s: %s, %d states", planner, status, len(out))
    return out


def _end_inflation(spheres, p: np.ndarray, clearance: float, lowest: float) -> tuple[float, int]:
    """The largest of ``clearance``, ``clearance / 2``, ... down to ``lowest`` (m) at which the grown
    spheres call ``p`` free, or 0.0 if none; and the state checks made."""
    infl, checks = clearance, 1
    while not spheres.state_free(p, infl):
        infl /= 2
        checks += 1
        if infl < lowest * (1 - 1e-9):
            return 0.0, checks
    return infl, checks


def _walk_out(
    spheres, checker: CollisionChecker, a: np.ndarray, b: np.ndarray, clearance: float
) -> tuple[bool, int, int]:
    """Whether the straight move a -> b is free, for an ``a`` in a tight spot (free on the meshes, but
    closer to something than the sphere cover reaches beyond them).

    Exact conservative advancement on the meshes (coal's distance d; no point moves farther than
    :meth:`~arm5_pin.collision.spheres.SphereChecker.swept` allows, so a step of d / rate cannot
    reach anything) until the spheres grown by a quarter of ``clearance`` are free, the rest of the
    edge on those spheres (:meth:`~arm5_pin.collision.spheres.SphereChecker.edge_free`). Returns
    ``(free, sphere samples, exact queries)``.
    """
    tiny = clearance / 4
    rate = float(spheres.swept(a, b))
    s_, exact = 0.0, 0
    while s_ < 1.0:
        q = a + s_ * (b - a)
        if spheres.state_free(q, tiny):
            free, c = spheres.edge_free(q, b, tiny)
            return free, c, exact
        d = checker.clearance(q)
        exact += 1
        if d <= TOLERANCE:
            return False, 0, exact
        s_ += d / rate if rate > 0 else 1.0
    return not checker.in_collision(b), 0, exact + 1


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

    The sphere cover grown by the tolerance answers first: spheres that cover every shape and are
    free by the tolerance prove the shapes are (a few microseconds); otherwise coal decides on the
    meshes.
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


def _escape(
    spheres, checker, p: np.ndarray, lower, upper, rng: list, clearance: float, certified: dict
) -> tuple[np.ndarray, int, int]:
    """``p`` itself if the grown spheres call it free, else a nearby configuration they call free that
    the straight move from ``p`` reaches without collision; ``p`` if none is found.

    ``rng``: ``[seed]``, replaced by its generator when first needed (most ends need none); the
    segment found goes into ``certified`` (as in :class:`_Edges`). Returns ``(configuration, sphere
    samples, exact queries)``.
    """
    if spheres.state_free(p, clearance):
        return p, 1, 0
    if not isinstance(rng[0], np.random.Generator):
        rng[0] = np.random.default_rng(rng[0])
    # the largest growth at which the spheres call p free: edges out of it are then checked on the
    # spheres grown that much (the same guarantee, finer samples), the meshes only where that fails
    infl, checks = _end_inflation(spheres, p, clearance / 2, clearance / 16)
    checks, exact = checks + 1, 0
    tp = tuple(p.tolist())
    candidates = []
    for radius in (0.03, 0.08, 0.2, 0.4):
        for _ in range(8):
            u = rng[0].normal(size=len(p))
            q = np.clip(p + radius * u / np.linalg.norm(u), lower, upper)
            checks += 1
            if not spheres.state_free(q, clearance):
                continue
            if infl > 0:  # the spheres first, for every candidate
                free, c = spheres.edge_free(p, q, infl)
                checks += c
                if free:
                    certified[tp, tuple(q.tolist())] = "cover"
                    return q, checks, exact
            candidates.append(q)
    for q in candidates:  # then the meshes
        free, c, e = _walk_out(spheres, checker, p, q, clearance)
        checks, exact = checks + c, exact + e
        if free:
            certified[tp, tuple(q.tolist())] = "meshes"
            return q, checks, exact
    return p, checks, exact


@dataclass
class _Certificate:
    """What :func:`_certify` proved about a path."""

    free: bool
    samples: int  # sphere-cover samples
    exact: int  # exact (coal) queries on the meshes
    report: MotionReport | None  # the exact report of a segment that touches, else None


def _certify(spheres, checker: CollisionChecker, path: np.ndarray, clearance: float, certified: dict) -> _Certificate:
    """Proves that every straight segment of ``path`` is free on the URDF's meshes, or finds the contact.

    A segment that the plan proved free when it accepted it (``certified``: the edge check on the
    sphere cover, or the exact walk out of a tight spot) keeps that proof. Any other is checked on
    the sphere cover (which contains every shape of the arm) by
    :meth:`~arm5_pin.collision.spheres.SphereChecker.edge_free`: free there means free for the
    meshes along the whole segment. A segment the cover calls blocked is near contact: it is walked
    exactly from each end that the cover blocks (coal's distance on the meshes, :func:`_walk_out`)
    and, if that does not settle it, checked exactly by :func:`~arm5_pin.collision.check_motion`.
    """
    samples = exact = 0
    tiny = clearance / 4
    for a, b in zip(path[:-1], path[1:], strict=True):
        ta, tb = tuple(a.tolist()), tuple(b.tolist())
        if (ta, tb) in certified or (tb, ta) in certified:
            continue
        free, c = spheres.edge_free(a, b, tiny)
        samples += c
        if free:
            continue
        ok = False
        for x, y in ((a, b), (b, a)):  # out of a tight end, on the meshes
            if not spheres.state_free(x, tiny):
                ok, c, e = _walk_out(spheres, checker, x, y, clearance)
                samples, exact = samples + c, exact + e
                if ok:
                    break
        if ok:
            continue
        report = check_motion(np.stack([a, b]), checker)  # the meshes decide
        exact += report.checks
        if not report.success:
            return _Certificate(False, samples, exact, report)
    return _Certificate(True, samples, exact, None)


def _time_path(arm, path: np.ndarray, limits: dict, torque_limited: bool = False) -> object:
    """The path timed along its own segments, so the motion stays on the certified straight segments.

    Each segment is a rest-to-rest move: an S-curve with one time scaling for every joint
    (``sync="phase"``), or with ``torque_limited`` the time-optimal motion along the segment within
    the velocity, acceleration and servo torque limits (TOPP-RA, :func:`~arm5_pin.motion.timing.time_optimal`).
    """
    if torque_limited:
        from ..motion.timing import time_optimal

        kept = {k: val for k, val in limits.items() if k != "jerk_limit" and val is not None}
        return time_optimal(arm, path, corners="stop", **kept)
    from ..trajectory import concatenate, plan_move

    moves = [
        plan_move(a, b, arm=arm, sync="phase", torque_check=False, **limits)
        for a, b in zip(path[:-1], path[1:], strict=True)
    ]
    return moves[0] if len(moves) == 1 else concatenate(*moves)


def _goal_array(arm, goal: object) -> np.ndarray:
    """``goal`` as a float array of a configuration ``(n,)``, a 4x4 pose or a 3-vector (typed errors)."""
    want = f"expected a configuration ({arm.nq} numbers, rad) or a tool target (4x4 pose, 3-vector)"
    if isinstance(goal, str | bytes | bool):
        raise PlanningInputError("goal", f"{want}, got {goal!r:.80} (plan_path knows no named poses)")
    try:
        G = np.asarray(goal, dtype=float)
    except (TypeError, ValueError):
        raise PlanningInputError("goal", f"{want}, got {goal!r:.80}") from None
    if G.shape not in ((arm.nq,), (4, 4), (3,)):
        raise PlanningInputError(
            "goal", f"expected shape ({arm.nq},) (a configuration), (4, 4) or (3,) (a tool target), got {G.shape}"
        )
    if not np.isfinite(G).all():
        raise PlanningInputError("goal", f"entries must be finite, got {np.round(G, 4).tolist()}")
    return G


@renamed(q_start="q0")
def plan_path(
    arm,
    q0: object,
    goal: object,
    checker: CollisionChecker,
    *,
    mode: str = "pose",
    planner: str = "rrtconnect",
    time_limit: float = 1.0,
    seed: int = 0,
    simplify: bool = True,
    clearance: float | None = None,
    velocity_limit: object = None,
    acceleration_limit: object = None,
    jerk_limit: object = None,
    torque_check: bool = True,
    torque_limited: bool = False,
) -> PlanResult:
    """A collision-free, timed motion from ``q0`` to ``goal`` (see the module docstring).

    Args:
        arm: The arm.
        q0: Start configuration (rad), ``(n,)``, within the joint limits (``q_start`` is its
            deprecated name).
        goal: What to reach: a configuration ``(n,)`` (rad), or a tool target for ``solve_ik``
            (a 4x4 pose; a position for ``mode="position"``); the configuration reached is
            ``result.qf``.
        checker: The :class:`~arm5_pin.collision.CollisionChecker` of the arm in its scene.
        mode: IK mode for a tool target (``"pose"``, ``"position+axis"``, ``"position"``).
        planner: One of :data:`PLANNERS` (OMPL), default RRT-Connect.
        time_limit: Seconds OMPL may search.
        seed: Seed of the planner's random numbers (same seed, same answer).
        simplify: Shorten the path (greedy shortcuts between its waypoints).
        clearance: Growth (m) of the sphere cover for the planner's state and edge checks
            (default :data:`CLEARANCE`, 2 mm): the planner's states keep at least this much
            clearance on the cover.
        velocity_limit, acceleration_limit, jerk_limit: Limits for the timing (default: the arm's).
        torque_check: When the arm's description has servo models, the timed motion is checked for
            torque (:func:`~arm5_pin.dynamics.check.check_torque`): a servo that would stall or a
            supply over its rating ends in ``torque_limit`` (the joint named); ``False`` skips it.
        torque_limited: Time each segment as fast as the velocity, acceleration and servo torque
            limits allow (TOPP-RA) instead of the S-curve; the jerk limit does not apply then.

    Returns:
        :class:`PlanResult`; statuses are values, not exceptions.

    Raises:
        PlanningInputError: Unknown planner, bad time limit, seed or clearance, a start or goal
            outside the joint limits, a goal that is neither a configuration nor a tool target
            (a string such as ``"home"``, a wrong shape, NaN), a checker of another arm.
        ConfigurationError: A malformed start (the field ``q0`` named).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    if planner not in PLANNERS:
        raise PlanningInputError("planner", f"expected one of {', '.join(PLANNERS)}, got {planner!r}")
    time_limit = v.positive(time_limit, "time_limit", error=PlanningInputError, unit="s")
    seed = v.integer(seed, "seed", error=PlanningInputError, minimum=0)
    for name, flag in (("torque_check", torque_check), ("torque_limited", torque_limited)):
        if not isinstance(flag, bool):
            raise PlanningInputError(name, f"expected True or False, got {flag!r}")
    if clearance is None:
        clearance = CLEARANCE
    clearance = v.positive(clearance, "clearance", error=PlanningInputError, unit="m")
    if getattr(checker, "arm", None) is not arm:
        raise PlanningInputError("checker", "was built for another arm")
    q_start = arm.check_q(q0, field="q0")
    if not arm.within_limits(q_start, tol=1e-9):
        raise PlanningInputError("q0", f"outside the joint limits: {np.round(q_start, 4).tolist()}")
    q_start = arm.clip_to_limits(q_start)
    G = _goal_array(arm, goal)
    spheres = checker.spheres
    limits = {"velocity_limit": velocity_limit, "acceleration_limit": acceleration_limit, "jerk_limit": jerk_limit}
    exact = 1

    def done(
        status, message, contact=None, path=None, traj=None, report=None, goal_q=None, checks=0, used="", torque=None
    ):
        t = time.perf_counter() - t0
        return PlanResult(
            status=status,
            trajectory=traj,
            path=path,
            planning_time=t_plan or t,
            total_time=t,
            checks=checks,
            exact_checks=exact,
            message=message,
            contact=contact,
            report=report,
            qf=goal_q,
            planner=used,
            verify_time=t_verify,
            planning_cpu=cpu_plan or time.process_time() - c0,
            verify_cpu=cpu_verify,
            total_cpu=time.process_time() - c0,
            torque=torque,
        )

    t_plan = t_verify = cpu_plan = cpu_verify = None
    if G.shape == (arm.nq,):
        if not arm.within_limits(G, tol=1e-9):
            raise PlanningInputError("goal", f"outside the joint limits: {np.round(G, 4).tolist()}")
    contact = _touching(checker, q_start)
    if contact is not None:
        return done(PlanStatus.START_IN_COLLISION, f"the start is in collision: {contact}", contact)
    if G.shape == (arm.nq,):
        goal_q = arm.clip_to_limits(G)
        exact += 1
        contact = _touching(checker, goal_q)
        if contact is not None:
            return done(PlanStatus.GOAL_IN_COLLISION, f"the goal is in collision: {contact}", contact)
        goals = goal_q[None]
    else:
        res = filter_ik(arm, G, checker, mode=mode, q0=q_start)
        exact += max(1, res.candidates)
        if res.status is IKFilterStatus.UNREACHABLE:
            return done(PlanStatus.GOAL_UNREACHABLE, "no IK answer reaches the tool target within the joint limits")
        if res.status is IKFilterStatus.COLLISION:
            msg = f"every IK answer for the target is in collision ({res.candidates} tried): {res.contact}"
            return done(PlanStatus.GOAL_IN_COLLISION, msg, res.contact)
        goals = res.solutions

    # the straight move first
    checks = 0
    path, used = None, ""
    certified: dict[tuple[tuple, tuple], str] = {}
    for g in goals:
        free, k = spheres.edge_free(q_start, g, clearance)
        checks += k
        if free:
            path, used = np.stack([q_start, g]), "straight"
            certified[tuple(q_start.tolist()), tuple(g.tolist())] = "cover"
            break
    if path is None:
        # starts and goals that the grown spheres call blocked (free, but close to something) are
        # left along a short, exactly checked move first, so the planner never starts in a tight spot
        rng = [seed]
        start_e, c, e = _escape(spheres, checker, q_start, arm.lower, arm.upper, rng, clearance, certified)
        checks, exact = checks + c, exact + e
        goals_e = []
        for g in goals:
            g_e, c, e = _escape(spheres, checker, g, arm.lower, arm.upper, rng, clearance, certified)
            goals_e.append(g_e)
            checks, exact = checks + c, exact + e
        goals_e = np.array(goals_e)
        edges = _Edges(spheres, checker, [start_e, *goals_e], clearance)
        path = _ompl_path(edges, start_e, goals_e, arm.lower, arm.upper, planner, time_limit, seed, simplify)
        checks, exact = checks + edges.checks, exact + edges.exact
        certified.update(edges.certified)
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
    cert = _certify(spheres, checker, path, clearance, certified)
    checks, exact = checks + cert.samples, exact + cert.exact
    t_verify, cpu_verify = time.perf_counter() - t0 - t_plan, time.process_time() - c0 - cpu_plan
    if not cert.free:  # the cover contains the meshes, so this is a bug: never report it free
        log.error("the planned path touches the meshes (%s); refusing it", cert.report)
        msg = f"the planned path failed the final check on the meshes: {cert.report}"
        return done(PlanStatus.NO_PATH, msg, path=None, report=cert.report, checks=checks, used=used)
    goal_q = path[-1]
    report = MotionReport(status=CollisionStatus.FREE, min_clearance=0.0, checks=cert.samples + cert.exact)
    try:
        traj = _time_path(arm, path, limits, torque_limited)
    except TimingError as exc:  # torque-limited timing of a path the servos cannot hold
        if exc.field != "path":  # a bad limit: the caller's input
            raise PlanningInputError(exc.field, str(exc).split(": ", 1)[-1]) from exc
        msg = f"the path is free but cannot be timed within the servos' torque: {exc}"
        return done(PlanStatus.TORQUE_LIMIT, msg, None, path, None, report, goal_q, checks, used)
    torque = None
    if torque_check:
        from ..dynamics.check import check_torque, has_servo_models

        if has_servo_models(arm):
            torque = check_torque(arm, traj)
            if not torque.success:
                hint = "" if torque_limited else "; torque_limited=True times it within the servos' torque"
                msg = f"the path is free but the servos cannot carry the motion: {torque.summary()}{hint}"
                return done(PlanStatus.TORQUE_LIMIT, msg, None, path, traj, report, goal_q, checks, used, torque)
    msg = (
        f"solved with {used}: {len(path)} waypoints, {traj.duration:.2f} s; certified free on the sphere cover "
        f"(which contains the meshes){' and exactly near contact' if cert.exact else ''}"
    )
    return done(PlanStatus.SOLVED, msg, None, path, traj, report, goal_q, checks, used, torque)
