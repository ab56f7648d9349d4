"""Inverse kinematics: damped least squares on Pinocchio, seeded by the closed form where it applies.

A 5-DOF arm cannot meet an arbitrary 6-D pose, so the task is chosen explicitly:

=================  ==========================================  ===================================
mode               what is matched                              residual (rows)
=================  ==========================================  ===================================
``position``       tool position (m)                            p* - p (3)
``position+axis``  position and the approach axis (the tool     p* - p (3), w (z* - z) (3);
                   frame's ``approach_axis``, default z);       with ``roll``: as ``pose``
                   with ``roll`` the full pose
``pose``           position and orientation (6-D)               p* - p (3), w log3(R* R^T) (3)
=================  ==========================================  ===================================

``w`` is ``orientation_weight`` (m/rad): it trades orientation against position when both
cannot be met. The solver minimises the weighted residual by Levenberg-Marquardt steps
(Sugihara's error-dependent damping, lambda = 0.1 * 0.5 |e|^2 + 1e-9)::

    dq = (J^T J + lambda I)^-1 J^T e,   J = [Jv; w Jlog3(R* R^T) Jw] (pose),  [Jv; -w [z]x Jw] (axis)

with Jv, Jw the rows of Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian of the arm's tool frame
(``tool0`` for the paper's arm). A step
that raises the cost is undone and retried from the best iterate (whose residual and Jacobian are
kept) with ten times the damping (Levenberg-Marquardt's acceptance test); an accepted one lowers
the damping again. Joints
that sit at a limit and would be pushed past it are frozen for that step, the rest projected,
so every iterate (and every answer) is within the limits. A run that stalls is restarted from
other seeds: the closed-form solutions (paper geometry), the caller's ``q0``, then random
configurations drawn from ``seed`` (deterministic). The solver keeps its own ``pinocchio.Data``
per arm (``arm.data`` is not touched); like :class:`~arm5_pin.Arm`, it is not thread-safe.

Success means position error <= ``tol_position`` (m) AND orientation error <= ``tol_orientation``
(rad; the angle of R* R^T in pose mode, the angle between the approach axes in axis mode) AND
within the joint limits. Otherwise the answer is the best one found and :class:`IKStatus` says
why: ``unreachable`` (the position is out of reach), ``orientation_unreachable`` (the position
can be met but not the orientation; the answer is the weighted least-squares compromise),
``joint_limits`` (reachable only outside the limits), ``max_iterations``.

With ``checker=`` (a :class:`~arm5_pin.collision.CollisionChecker`, or anything with its
``in_collision(q)`` and ``check(q)``), only collision-free answers count: when the first answer
collides, every closed-form branch and DLS runs from further seeds are tried
(:func:`ik_candidates`) and the free one nearest ``q0`` is returned; a target reachable only in
collision gets status ``collision`` with ``contact`` naming the pair.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> T = arm.fk(np.radians([30.0, 60.0, 40.0, -20.0, 90.0]))
    >>> r = solve_ik(arm, T, mode="pose")
    >>> r.success, r.status.value, bool(r.position_error < 1e-9)
    (True, 'converged', True)
    >>> solve_ik(arm, [1.0, 0.0, 0.1], mode="position").status.value
    'unreachable'
"""

from __future__ import annotations

import logging
import math
import weakref
from collections.abc import Iterator, Sequence

import numpy as np
import pinocchio as pin

from .._validate import integer
from ..exceptions import ParamsError
from ..kinematics.model import Arm
from ._kernel import RunResult, errors, run, run_state, spec_template, task_spec
from .analytic import AnalyticIK, approach_frame
from .result import IKInputError, IKResult, IKStatus, Mode
from .targets import Task, parse_task, reference

log = logging.getLogger(__name__)

#: Fractions of a joint's range that make the default seed, by position in the chain: the first
#: joint (a yaw) at mid-range, the others cycling through these (generic angles, far from the
#: stretched q = 0, which is singular); a last joint that cannot move the tool's position (a roll)
#: at mid-range again.
SEED_FRACTIONS = (0.6, 0.7, 0.35)
#: Largest budgets accepted (a run state and the random restarts are allocated up front).
MAX_ITERATIONS = 100_000
MAX_RESTARTS = 10_000
#: Approach elevations tried (rad, relative to the reference's theta_234) to seed position mode.
_ELEVATION_STEPS = (0.0,) + tuple(s * 0.15 * k for k in range(1, 22) for s in (1.0, -1.0))


def seed_fractions(n: int, roll_last: bool = False) -> np.ndarray:
    """The fractions of each joint range that make the default seed of an ``n``-joint arm.

    Example:
        >>> seed_fractions(5, roll_last=True).tolist(), seed_fractions(3).tolist()
        ([0.5, 0.6, 0.7, 0.35, 0.5], [0.5, 0.6, 0.7])
    """
    out = np.array([0.5] + [SEED_FRACTIONS[k % len(SEED_FRACTIONS)] for k in range(n - 1)])[:n]
    if roll_last and n > 1:
        out[-1] = 0.5
    return out


def default_seed(arm: Arm) -> np.ndarray:
    """The default start of :func:`solve_ik` (rad): ``lower + fractions * (upper - lower)``."""
    return _context(arm).default_seed.copy()


# ------------------------------------------------------------------------------------------
# Per-arm context (cached)
# ------------------------------------------------------------------------------------------


class _Context:
    """What the solver needs of an arm, computed once per :class:`Arm` (also the kernel's ``chain``)."""

    def __init__(self, arm: Arm, approach: _Context | None = None) -> None:
        self.arm = arm
        #: The context whose frame is the approach frame (z = the tool's approach axis), for
        #: ``position+axis`` tasks; ``self`` when that axis is the tool's z.
        self.axis_context: _Context = self
        self.approach_rotation = approach_frame(arm.approach_axis)
        if approach is None:
            self.model = arm.model
            self.fid = arm.frame_id(arm.tool_frame)
        else:  # a copy of the model with the approach frame added at the tool frame
            self.model = pin.Model(arm.model)
            tool = self.model.frames[arm.frame_id(arm.tool_frame)]
            placement = tool.placement * pin.SE3(self.approach_rotation, np.zeros(3))
            tool_id = arm.frame_id(arm.tool_frame)
            name = f"{arm.tool_frame}_approach"
            frame = pin.Frame(name, tool.parentJoint, tool_id, placement, pin.FrameType.OP_FRAME)
            self.fid = self.model.addFrame(frame)
        self.data = self.model.createData()  # the solver's own Data: arm.data stays untouched
        self.n = arm.nq
        self.lower = np.asarray(arm.lower, dtype=float).copy()
        self.upper = np.asarray(arm.upper, dtype=float).copy()
        self.default_seed = self._seed(seed_fractions(self.n))
        self.spec_template = spec_template(self.lower, self.upper)
        # without limits: to tell "out of reach" from "reachable only outside the limits"
        self.free_template = spec_template(np.full(self.n, -1e9), np.full(self.n, 1e9))
        self.error_buffers = (np.zeros((6, self.n)), run_state(self.n))  # see _kernel.errors
        self.empty = np.empty((0, self.n))  # no configuration (never written into)
        self.restart_units: dict[int, np.ndarray] = {}  # seed -> draws, see _restart_units
        self.start_key = b""  # q.tobytes() of the last run's start, see _kernel.start_kinematics
        self.start_kinematics: tuple[np.ndarray, np.ndarray] = (np.empty((6, 0)), np.empty((4, 4)))
        if approach is not None:
            self.analytic, self.why_no_closed_form = approach.analytic, approach.why_no_closed_form
        else:
            try:
                self.analytic: AnalyticIK | None = AnalyticIK(arm)
                self.why_no_closed_form = ""
            except ParamsError as exc:
                self.analytic = None
                self.why_no_closed_form = str(exc)
        #: The closed form solves positions and approach axes too (not only poses).
        self.axis_closed_form = self.analytic is not None and self.analytic.axis_closed_form
        #: The arm is the paper's own form: a target beyond reach is answered by the stretched arm.
        self.stretch = self.analytic is not None and self.analytic.identity
        if self.stretch:
            g = self.analytic.geometry  # type: ignore[union-attr]
            self.centre = np.array([0.0, 0.0, g.d1])
            self.reach = g.a2 + g.a3 + g.d5
        elif self.analytic is not None:
            self.centre = self.analytic.centre.copy()
            self.reach = min(self.analytic.max_reach_bound, arm.reach + float(np.linalg.norm(self.centre)))
        else:
            self.centre = np.zeros(3)
            self.reach = arm.reach
        self.centre_xyz = tuple(self.centre.tolist())  # the same, as floats for math.dist
        if approach is None and not np.allclose(self.approach_rotation, np.eye(3), atol=1e-15):
            self.axis_context = _Context(arm, approach=self)

    def _seed(self, fractions: np.ndarray) -> np.ndarray:
        """The default seed: ``fractions`` of the ranges, the last joint mid-range if it is a roll."""
        q = self.lower + (self.upper - self.lower) * fractions
        Jv = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        if float(np.linalg.norm(Jv[:, -1])) < 1e-9:  # the last joint turns the tool about itself
            q = self.lower + (self.upper - self.lower) * seed_fractions(self.n, roll_last=True)
        return q

    def none(self) -> np.ndarray:
        """No configuration: ``(0, n)``."""
        return np.empty((0, self.n))

    def clip(self, q: np.ndarray) -> np.ndarray:
        """A copy of ``q`` (rad) clipped into the joint limits."""
        return np.minimum(np.maximum(q, self.lower), self.upper)

    def run(self, q: np.ndarray, task: Task, max_iterations: int, free: bool = False) -> RunResult:
        """One DLS run from a copy of ``q`` (within the limits, or without any with ``free``)."""
        template = self.free_template if free else self.spec_template
        return run(self, q.copy(), task_spec(template, task, max_iterations))

    def errors(self, q: np.ndarray, task: Task) -> tuple[float, float, float]:
        """(position error m, orientation error rad, cost) of ``q``."""
        return errors(self, q, task, self.error_buffers)


_CONTEXTS: weakref.WeakKeyDictionary[Arm, _Context] = weakref.WeakKeyDictionary()


def _context(arm: Arm) -> _Context:
    ctx = _CONTEXTS.get(arm)
    if ctx is None:
        ctx = _CONTEXTS[arm] = _Context(arm)
    return ctx


def closed_form_solver(arm: Arm) -> AnalyticIK | None:
    """The (cached) :class:`AnalyticIK` of ``arm``, or None if its chain lacks the paper's structure."""
    return _context(arm).analytic


# ------------------------------------------------------------------------------------------
# solve_ik
# ------------------------------------------------------------------------------------------


def solve_ik(
    arm: Arm,
    target: object,
    mode: Mode | str = "pose",
    q0: Sequence[float] | np.ndarray | None = None,
    *,
    approach: Sequence[float] | np.ndarray | None = None,
    roll: float | None = None,
    tol_position: float = 1e-6,
    tol_orientation: float = 1e-6,
    orientation_weight: float = 0.1,
    max_iterations: int = 100,
    max_restarts: int = 20,
    seed: int = 0,
    closed_form: bool | None = None,
    checker: object = None,
) -> IKResult:
    """Inverse kinematics of the arm's tool frame (:attr:`~arm5_pin.Arm.tool_frame`).

    Args:
        arm: Any arm (DH rows or a URDF); the closed form seeds the search when the chain has the
            paper's structure (:class:`~arm5_pin.ik.analytic.AnalyticIK`).
        target: ``pose``: a 4x4 homogeneous matrix or ``pin.SE3`` of the tool frame in the base
            frame (m). ``position+axis``: the same (the tool's approach axis,
            :attr:`~arm5_pin.Arm.approach_axis`, turned by it is the approach), or a position
            with ``approach``. ``position``: 3 numbers (m), or a pose whose position is used.
        mode: ``"position"``, ``"position+axis"`` or ``"pose"`` (or a :class:`Mode`).
        q0: Starting/reference configuration (rad), one value per joint. Solutions nearest to it
            are preferred. Default: a fixed generic configuration (:func:`default_seed`).
        approach: Unit approach axis for ``position+axis`` (overrides the target's z column).
        roll: Roll about the approach (rad; see :func:`arm5_pin.ik.analytic.roll_reference`), for
            ``position+axis`` only: the task becomes the full pose it defines.
        tol_position: Position tolerance (m). tol_orientation: orientation tolerance (rad).
        orientation_weight: Weight w of orientation against position (m/rad, at most 1e6) in the
            residual.
        max_iterations: Iteration budget of each run (1 .. 100,000).
        max_restarts: Further runs when one stalls (0 .. 10,000).
        seed: Seed of the random restart configurations (same seed, same answer).
        closed_form: Use the closed-form solutions as seeds (and the exact answer when they
            are): None = when the geometry allows, False = never (pure DLS from ``q0``).
        checker: A collision checker of this arm (``in_collision(q)``, ``check(q)``): only
            collision-free answers succeed; status ``collision`` when every answer collides.

    Returns:
        :class:`IKResult`; never raises for an unreachable target.

    Raises:
        IKInputError: Unknown mode, non-finite or malformed target, zero or non-unit approach,
            bad tolerances, weight or budgets (the field is named).
        ConfigurationError: ``q0`` of the wrong length or not finite.
    """
    if checker is not None:
        kwargs = {
            "approach": approach,
            "roll": roll,
            "tol_position": tol_position,
            "tol_orientation": tol_orientation,
            "orientation_weight": orientation_weight,
            "max_iterations": max_iterations,
            "max_restarts": max_restarts,
            "seed": seed,
            "closed_form": closed_form,
        }
        return _solve_free(arm, target, mode, q0, checker, kwargs)
    ctx = _CONTEXTS.get(arm) or _context(arm)
    mode = Mode.parse(mode)
    task = parse_task(
        mode,
        target,
        approach=approach,
        roll=roll,
        orientation_weight=orientation_weight,
        tol_position=tol_position,
        tol_orientation=tol_orientation,
        approach_frame=None if ctx.axis_context is ctx else ctx.approach_rotation,
    )
    if task.mode is Mode.AXIS:
        ctx = ctx.axis_context
    if not (type(max_iterations) is int and 1 <= max_iterations <= MAX_ITERATIONS):  # (the quick pass)
        max_iterations = _count(max_iterations, "max_iterations", 1, MAX_ITERATIONS)
    if not (type(max_restarts) is int and 0 <= max_restarts <= MAX_RESTARTS):
        max_restarts = _count(max_restarts, "max_restarts", 0, MAX_RESTARTS)
    if not (type(seed) is int and seed >= 0):
        seed = _count(seed, "seed", 0, None)
    use_cf = ctx.analytic is not None if closed_form is None else _use_closed_form(ctx, closed_form)
    if use_cf and task.mode is not Mode.POSE and not ctx.axis_closed_form:
        use_cf = False  # (the roll moves the tool or turns its approach: only poses have a closed form)
    ref = ctx.default_seed if q0 is None else reference(arm, q0)

    if math.dist(task.p.tolist(), ctx.centre_xyz) > ctx.reach + task.tol_p:
        return _beyond_reach(ctx, task, ref, mode)
    axis_err, cf = _closed_form(ctx, task, ref) if use_cf else (math.nan, ctx.empty)
    if len(cf):
        pe, oe, _ = ctx.errors(cf[0], task)
        if pe <= task.tol_p and oe <= task.tol_o:
            return IKResult(
                cf[0].copy(), True, IKStatus.CONVERGED, 0, 0, pe, oe, "converged (closed form)", mode, axis_err
            )
    return _search(ctx, task, cf, ref, seed, max_iterations, max_restarts, axis_err, use_cf, mode)


def _count(value: object, field: str, minimum: int, maximum: int | None) -> int:
    """An integer budget or seed within its bounds (a quick pass for an int)."""
    if type(value) is int and value >= minimum and (maximum is None or value <= maximum):
        return value
    return integer(value, field, error=IKInputError, minimum=minimum, maximum=maximum)


def _use_closed_form(ctx: _Context, closed_form: object) -> bool:
    """Whether to seed from the closed form (``closed_form``: None, True or False)."""
    if closed_form is not None and not isinstance(closed_form, bool):
        raise IKInputError("closed_form", f"expected None, True or False, got {closed_form!r}")
    if closed_form and ctx.analytic is None:
        raise IKInputError("closed_form", f"no closed form for this arm: {ctx.why_no_closed_form}")
    return ctx.analytic is not None and closed_form is not False


def _beyond_reach(ctx: _Context, task: Task, ref: np.ndarray, mode: Mode) -> IKResult:
    """The answer for a target outside the reachable sphere: the closest configuration."""
    dist = math.dist(task.p.tolist(), ctx.centre_xyz)
    qb = None
    if ctx.stretch and dist > 0.0:  # stretched towards the target: the closest point
        u = (task.p - ctx.centre) / dist
        sols = ctx.analytic.solve(ctx.centre + ctx.reach * u, u, None, q_ref=ref)
        if len(sols):
            qb = sols[0]
        else:  # the stretched pose is beyond a limit: start from it, clipped
            raw = ctx.analytic.solve(ctx.centre + ctx.reach * u, u, None, q_ref=ref, within_limits=False)
            if len(raw):
                ref = raw[0]
    if qb is None:  # nearest point within the limits: the better of two short runs
        runs = [ctx.run(ctx.clip(s), task.position_only(), 60) for s in (ref, ctx.default_seed)]
        qb = min(runs, key=lambda r: r.cost).q
    pe, oe, _ = ctx.errors(qb, task)
    msg = (
        f"target position is {dist - ctx.reach:.6g} m beyond the arm's reach "
        f"({ctx.reach:.6g} m from {ctx.centre.tolist()}); closest configuration returned"
    )
    return IKResult(qb, False, IKStatus.UNREACHABLE, 0, 0, pe, oe, msg, mode)


def _closed_form(ctx: _Context, task: Task, ref: np.ndarray) -> tuple[float, np.ndarray]:
    """(axis error rad, closed-form solutions within the limits nearest ``ref`` first)."""
    an = ctx.analytic
    assert an is not None
    if task.mode is Mode.POSE:
        axis_err = an.axis_error_pose(task.p, task.R)
    elif task.mode is Mode.AXIS:
        axis_err = an.axis_error(task.p, task.z)
    else:
        axis_err = 0.0
    return axis_err, _closed_form_seeds(ctx, task, ref)


def _closed_form_seeds(ctx: _Context, task: Task, ref: np.ndarray, within: bool = True) -> np.ndarray:
    """Closed-form solutions for the task (nearest to ``ref`` first); ``(0, n)`` without a closed form."""
    an = ctx.analytic
    if an is None:
        return ctx.none()
    if task.mode is Mode.POSE:
        return an.solve_rotation_checked(task.p, task.R, ref, within)
    if not ctx.axis_closed_form:
        return ctx.none()
    if task.mode is Mode.AXIS:
        return an.solve_checked(task.p, task.z, None, ref, within)
    # position: choose the approach elevation theta_234, starting from the reference's. The
    # approach is written in the vertical plane of the reference's yaw: in front of the base axis
    # (yaw = atan2(py, px)) or behind it (that + pi), whichever the reference faces, so that the
    # reference's own theta_234 reproduces its approach (and a reference that solves is returned).
    c1, s1, t0 = an.elevation_plane(task.p, ref)

    def solve_at(t: float, within: bool) -> np.ndarray:
        return an.solve_checked(task.p, an.approach_at(c1, s1, t), None, ref, within)

    for dt in _ELEVATION_STEPS:
        sols = solve_at(t0 + dt, within)
        if len(sols):
            return sols
    if within:  # the in-limit elevations may be a sliver between two limits: minimise the excess
        t = _least_excess_elevation(ctx, lambda t: solve_at(t, False), t0)
        if t is not None:
            return solve_at(t, True)
    return ctx.none()


def _least_excess_elevation(ctx: _Context, raw: object, t0: float) -> float | None:
    """The approach elevation (rad) whose closed-form solutions exceed the joint limits least.

    A grid over the whole turn, then golden-section search around its best point. ``raw(t)``
    gives the solutions at elevation t regardless of the limits. None if no elevation reaches.
    """

    def excess(t: float) -> float:
        sols = raw(t)  # type: ignore[operator]
        if not len(sols):
            return math.inf
        over = np.maximum(ctx.lower - sols, 0.0) + np.maximum(sols - ctx.upper, 0.0)
        return float(over.sum(axis=1).min())

    grid = t0 + np.linspace(-math.pi, math.pi, 721)
    values = [excess(t) for t in grid]
    k = int(np.argmin(values))
    if not math.isfinite(values[k]):
        return None
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = excess(c), excess(d)
    for _ in range(60):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = excess(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = excess(d)
    return c if fc <= fd else d


def _search(
    ctx: _Context,
    task: Task,
    cf: np.ndarray,
    ref: np.ndarray,
    seed: int,
    max_iterations: int,
    max_restarts: int,
    axis_err: float,
    use_cf: bool,
    mode: Mode,
) -> IKResult:
    """Damped least squares from each seed in turn; the first converged run, or the best compromise."""
    best: RunResult | None = None
    total_it = 0
    runs = 0
    spec = task_spec(ctx.spec_template, task, max_iterations)
    for qs in _seeds(ctx, cf, ref, seed, max_restarts, axis_err, task):
        r = run(ctx, qs.copy(), spec)  # (spec is read-only in a run)
        total_it += r.iterations
        runs += 1
        if r.converged:
            msg = f"converged in {total_it} iterations" + (f" after {runs - 1} restarts" if runs > 1 else "")
            return IKResult(
                r.q,
                True,
                IKStatus.CONVERGED,
                total_it,
                runs - 1,
                r.position_error,
                r.orientation_error,
                msg,
                mode,
                axis_err,
            )
        # a compromise only replaces an earlier one (nearer q0) if it is clearly better
        if best is None or r.cost < best.cost * (1.0 - 1e-6) - 1e-15:
            best = r
    assert best is not None
    q, pe, oe = best.q, best.position_error, best.orientation_error
    status, why = _diagnose(ctx, task, q, pe, oe, axis_err, use_cf, ref, max_iterations)
    msg = (
        f"{why}; best answer: position error {pe:.3g} m, orientation error {oe:.3g} rad "
        f"({math.degrees(oe):.3g} deg) after {runs} runs, {total_it} iterations"
    )
    log.debug("solve_ik: %s", msg)
    return IKResult(q, False, status, total_it, runs - 1, pe, oe, msg, mode, axis_err)


def _seeds(
    ctx: _Context, cf: np.ndarray, ref: np.ndarray, seed: int, max_restarts: int, axis_err: float, task: Task
) -> Iterator[np.ndarray]:
    """Seeds in order: closed-form solutions, ``ref``, then random ones (deterministic)."""
    n = len(cf)
    if n:
        yield from cf
    if task.mode is not Mode.POSITION and not math.isnan(axis_err):
        # the closed form is complete for position+axis and pose: no exact answer exists, so
        # only the best compromise is wanted; seed from each branch (limits clipped) and q0
        if len(cf) == 0:
            for q in _closed_form_seeds(ctx, task, ref, within=False):
                yield ctx.clip(q)
        if axis_err <= task.tol_o or len(cf) == 0:
            yield ctx.clip(ref)
        return
    start = ctx.clip(ref)
    yield start
    n += 1
    count = max(0, max_restarts + 1 - n)
    if count == 0:
        return
    units = _restart_units(ctx, seed, count)
    span = ctx.upper - ctx.lower
    # joints that cannot move the task (the roll, in position mode) keep the reference's value
    Jr = pin.computeFrameJacobian(ctx.model, ctx.data, start, ctx.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[
        : 3 if task.mode is Mode.POSITION else 6
    ]
    idle = np.einsum("ij,ij->j", Jr, Jr) < 1e-24  # column norm < 1e-12
    for u in units[:count]:
        q = ctx.lower + span * u  # = default_rng(seed).uniform(lower, upper), draw after draw
        q[idle] = start[idle]
        yield q


def _restart_units(ctx: _Context, seed: int, count: int) -> np.ndarray:
    """The first ``count`` draws (count, n) in [0, 1) of ``np.random.default_rng(seed)``, cached per arm."""
    units = ctx.restart_units.get(seed)
    if units is None or len(units) < count:
        units = np.random.default_rng(seed).random((max(count, 20), ctx.n))
        if len(ctx.restart_units) >= 64:
            ctx.restart_units.clear()
        ctx.restart_units[seed] = units
    return units


def _diagnose(
    ctx: _Context,
    task: Task,
    q: np.ndarray,
    pe: float,
    oe: float,
    axis_err: float,
    use_cf: bool,
    ref: np.ndarray,
    max_iterations: int,
) -> tuple[IKStatus, str]:
    """Say why no run converged."""
    if use_cf and task.mode is not Mode.POSITION:
        if axis_err > task.tol_o:
            return (
                IKStatus.ORIENTATION_UNREACHABLE,
                f"orientation out of reach: the approach axis is {axis_err:.6g} rad "
                f"({math.degrees(axis_err):.4g} deg) out of the vertical plane through the base axis and "
                "the tool position, the only approaches this arm can have there",
            )
        raw = _closed_form_seeds(ctx, task, ref, within=False)
        if len(raw):
            over = np.maximum(ctx.lower - raw, 0.0) + np.maximum(raw - ctx.upper, 0.0)
            k = int(np.argmin(over.sum(axis=1)))
            parts = [f"joint{j + 1} by {math.degrees(over[k, j]):.3g} deg" for j in np.flatnonzero(over[k] > 1e-9)]
            return (
                IKStatus.JOINT_LIMITS,
                f"reachable only outside the joint limits ({len(raw)} exact "
                f"solution(s); the nearest exceeds {', '.join(parts)})",
            )
        return IKStatus.UNREACHABLE, "the tool position is out of reach with this orientation"
    # generic geometry, or position mode
    pos_task = task.position_only()
    if pe > task.tol_p and not ctx.run(q, pos_task, max_iterations).converged:
        # is the position reachable if the limits were ignored?
        for qs in (q, ctx.default_seed, ctx.lower + 0.25 * (ctx.upper - ctx.lower)):
            if ctx.run(qs, pos_task, max_iterations, free=True).converged:
                return IKStatus.JOINT_LIMITS, "the position is reachable only outside the joint limits"
        return IKStatus.UNREACHABLE, "the tool position is out of reach"
    if task.mode is Mode.POSITION:
        return IKStatus.MAX_ITERATIONS, "no run converged within the iteration budget"
    return (
        IKStatus.ORIENTATION_UNREACHABLE,
        "the position is reachable but not with this orientation (weighted least-squares answer)",
    )


# ------------------------------------------------------------------------------------------
# collision-free answers (the checker is duck-typed: ik does not import collision)
# ------------------------------------------------------------------------------------------


def _check_checker(arm: Arm, checker: object) -> None:
    if not (hasattr(checker, "in_collision") and hasattr(checker, "check")):
        raise IKInputError("checker", f"expected a CollisionChecker, got {type(checker).__name__}")
    if getattr(checker, "arm", arm) is not arm:
        raise IKInputError("checker", "was built for another arm")


def ik_candidates(
    arm: Arm, target: object, mode: Mode | str = "pose", q_ref: object = None, seeds: int = 4, **kwargs: object
) -> np.ndarray:
    """Every IK answer for ``target`` found by the closed form's branches and DLS runs from several seeds.

    The closed-form branches (when the arm has the paper's structure, in ``pose`` and
    ``position+axis`` modes) are each refined by DLS; then DLS runs start from ``q_ref`` and from
    ``seeds`` further configurations drawn deterministically within the limits. Answers are
    within the joint limits, deduplicated (1e-6 rad) and sorted by distance to ``q_ref``.

    Returns:
        ``(k, n)`` joint angles (rad), k >= 0.
    """
    mode = Mode.parse(mode)
    ref = arm.neutral() if q_ref is None else arm.check_q(q_ref, field="q_ref")
    kwargs = {k: v for k, v in kwargs.items() if k not in ("closed_form", "seed")}
    found: list[np.ndarray] = []
    solver = closed_form_solver(arm)
    T = None if isinstance(target, pin.SE3) else np.asarray(target, dtype=float)
    if isinstance(target, pin.SE3):
        T = target.homogeneous
    closed = solver is not None and (mode is Mode.POSE or (mode is Mode.AXIS and solver.axis_closed_form))
    if closed and T.shape == (4, 4) and kwargs.get("roll") is None:
        if mode is Mode.POSE:
            sols = solver.solve_pose(T, q_ref=ref)
        else:
            a = T[:3, :3] @ arm.approach_axis if kwargs.get("approach") is None else kwargs["approach"]
            sols = solver.solve(T[:3, 3], np.asarray(a, dtype=float), q_ref=ref)
        for q in sols:
            r = solve_ik(arm, target, mode, q, **{**kwargs, "max_restarts": 0})
            if r.success and np.allclose(r.q, q, atol=1e-6):
                found.append(r.q)
    starts = [ref, *(arm.lower + (arm.upper - arm.lower) * np.random.default_rng(0).random((int(seeds), arm.nq)))]
    for k, q0 in enumerate(starts):
        r = solve_ik(arm, target, mode, q0, seed=k, **kwargs)
        if r.success:
            found.append(r.q)
    out: list[np.ndarray] = []
    for q in found:
        if not any(np.allclose(q, p, atol=1e-6) for p in out):
            out.append(q)
    out.sort(key=lambda q: float(np.linalg.norm(q - ref)))
    return np.array(out).reshape(-1, arm.nq)


def _solve_free(arm: Arm, target: object, mode: Mode | str, q0: object, checker: object, kwargs: dict) -> IKResult:
    """:func:`solve_ik` whose answer must also be collision-free in ``checker``."""
    _check_checker(arm, checker)
    r = solve_ik(arm, target, mode, q0, **kwargs)
    if not r.success:
        return r
    if not checker.in_collision(r.q):
        return r
    ref = r.q if q0 is None else arm.check_q(q0, field="q0")
    cands = ik_candidates(arm, target, mode, ref, **kwargs)
    if len(cands) == 0:
        cands = r.q[None]
    hit = np.atleast_1d(np.asarray(checker.in_collision(cands), dtype=bool))
    free = cands[~hit]
    if len(free):
        msg = f"{r.message}; collision-free answer ({int(hit.sum())} of {len(cands)} answers collide)"
        pe, oe = r.position_error, r.orientation_error
        return IKResult(free[0], True, IKStatus.CONVERGED, r.iterations, r.restarts, pe, oe, msg, r.mode, r.axis_error)
    report = checker.check(cands[0])
    contact = report.contacts[0] if report.contacts else None
    msg = f"the target is reachable only in collision ({len(cands)} answers tried): {contact}"
    return IKResult(
        cands[0],
        False,
        IKStatus.COLLISION,
        r.iterations,
        r.restarts,
        r.position_error,
        r.orientation_error,
        msg,
        r.mode,
        r.axis_error,
        contact,
    )


def ik(
    arm: Arm,
    target: object,
    mode: Mode | str = "pose",
    q0: Sequence[float] | np.ndarray | None = None,
    **kwargs: object,
) -> IKResult:
    """Alias of :func:`solve_ik`."""
    return solve_ik(arm, target, mode, q0, **kwargs)  # type: ignore[arg-type]


__all__ = [
    "MAX_ITERATIONS",
    "MAX_RESTARTS",
    "closed_form_solver",
    "default_seed",
    "ik",
    "ik_candidates",
    "seed_fractions",
    "solve_ik",
]
