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
(Sugihara's error-dependent damping, lambda = 0.1 * 0.5 |e|^2 + 1e-15)::

    dq = (J^T J + lambda I)^-1 J^T e,   J = [Jv; w Jlog3(R* R^T) Jw] (pose),  [Jv; -w [z]x Jw] (axis)

with Jv, Jw the rows of Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian of the arm's tool frame
(``tool0`` for the paper's arm). A step
that raises the cost is undone and retried from the best iterate (whose residual and Jacobian are
kept) with four times the damping (Levenberg-Marquardt's acceptance test); an accepted one lowers
the damping again. Joints
that sit at a limit and would be pushed past it are frozen for that step, the rest projected,
so every iterate (and every answer) is within the limits; a joint whose range spans a full turn
has no limit a run could stop at (it is moved back into its range by multiples of 2 pi at the
end). A run that stops at a limit is run once more from the same seed without limits: if its
answer, wrapped by multiples of 2 pi, lies within the limits, it is the answer (a run cannot
cross the gap of a joint that turns almost a full turn; the unconstrained one can). Runs that
stall are restarted from other seeds: the closed form's branches (paper geometry, see
:meth:`AnalyticIK.seeds`), the caller's ``q0``, then random configurations drawn from ``seed``
(deterministic). When no run converges, the best compromise is polished once more with the
position and orientation weighed by their tolerances (``w = tol_position / tol_orientation``), so
an answer that meets both tolerances is found even where the weighted optimum misses one (a pose
a few microradians out of a 5-DOF arm's plane). The solver keeps its own ``pinocchio.Data`` per
arm (``arm.data`` is not touched); like :class:`~arm5_pin.Arm`, it is not thread-safe.

Success means position error <= ``tol_position`` (m) AND orientation error <= ``tol_orientation``
(rad; the angle of R* R^T in pose mode, the angle between the approach axes in axis mode) AND
within the joint limits. Otherwise the answer is the best one found and :class:`IKStatus` says
why, each status backed by what was measured: ``unreachable`` (the position is out of reach:
outside the reach sphere, or no run meets it even without the limits), ``joint_limits`` (an
answer outside the limits meets the target; the message names the joints, by the arm's own
names, and by how much they exceed), ``orientation_unreachable`` (a configuration within the
limits meets the position, none meets the orientation too; the answer is the weighted
least-squares compromise), ``max_iterations`` (the iteration budget ended a run that was still
improving, and nothing else explains the failure).

With ``checker=`` (a :class:`~arm5_pin.collision.CollisionQuery`, such as
:class:`~arm5_pin.collision.CollisionChecker`), only collision-free answers count: when the first answer
collides, every closed-form branch and DLS runs from further seeds are tried
(:func:`ik_candidates`) and the free one nearest ``q0`` is returned; a target reachable only in
collision gets status ``collision`` with ``contact`` naming the pair.

The parts: :mod:`.context` (what the solver keeps per arm), :mod:`._kernel` (one run),
:mod:`.seeds` (the closed form's starts, :class:`~.seeds.SeedStarts`), :mod:`.diagnosis` (the status of a failure),
:mod:`.candidates` (collision-free and holdable answers); this module is the search itself.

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

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .._query import CollisionQuery
from .._validate import integer
from ..kinematics.model import Arm
from ._kernel import RunResult, run, task_spec
from .candidates import _solve_free, _solve_holdable, ik_candidates
from .context import _CONTEXTS, _Context, _context, _Free, closed_form_solver, default_seed, seed_fractions
from .context import SEED_FRACTIONS as SEED_FRACTIONS
from .diagnosis import failure
from .result import IKInputError, IKResult, IKStatus, Mode
from .seeds import SeedStarts
from .targets import MAX_WEIGHT, Task, parse_task, reference

#: Largest budgets accepted (a run state and the random restarts are allocated up front).
MAX_ITERATIONS = 100_000
MAX_RESTARTS = 10_000
#: Bisection steps of the weight search that polishes a near miss (see _Search._polish).
_POLISH_STEPS = 8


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
    max_restarts: int = 100,
    seed: int = 0,
    closed_form: bool | None = None,
    checker: CollisionQuery | None = None,
    ignore_torque: bool = False,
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
            are preferred; a ``q0`` that already meets the target is the answer. Default: a fixed
            generic configuration (:func:`default_seed`).
        approach: Unit approach axis for ``position+axis`` (overrides the target's z column).
        roll: Roll about the approach (rad; see :func:`arm5_pin.ik.frames.roll_reference`), for
            ``position+axis`` only: the task becomes the full pose it defines.
        tol_position: Position tolerance (m). tol_orientation: orientation tolerance (rad).
        orientation_weight: Weight w of orientation against position (m/rad, at most 1e6) in the
            residual.
        max_iterations: Iteration budget of each run (1 .. 100,000).
        max_restarts: Further runs from random seeds when one stalls (0 .. 10,000; the closed
            form's branches and ``q0`` are always tried).
        seed: Seed of the random restart configurations (same seed, same answer).
        closed_form: Use the closed-form solutions as seeds (and the exact answer when they
            are): None = when the geometry allows, False = never (pure DLS from ``q0``).
        checker: A :class:`~arm5_pin.collision.CollisionQuery` of this arm: only
            collision-free answers succeed; status ``collision`` when every answer collides.
        ignore_torque: When the arm's description has servo models, only answers the servos can
            hold against gravity (with the payload) succeed; status ``torque_limit`` when the
            target is reachable but no answer found is holdable. ``True`` skips that check.

    Returns:
        :class:`IKResult`; never raises for an unreachable target.

    Raises:
        IKInputError: Unknown mode, non-finite or malformed target (strings and booleans are no
            numbers), zero or non-unit approach, bad tolerances, weight or budgets (the field is
            named).
        ConfigurationError: ``q0`` of the wrong length, not finite, or not numbers.
    """
    if checker is not None or (not ignore_torque and arm.params.has_servo_models):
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
        if not ignore_torque and arm.params.has_servo_models:
            return _solve_holdable(arm, target, mode, q0, checker, kwargs)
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
    given = q0 is not None
    ref = ctx.default_seed if q0 is None else reference(arm, q0)

    if math.dist(task.p.tolist(), ctx.centre_xyz) > ctx.reach + task.tol_p:
        return _beyond_reach(ctx, task, ref, mode)
    if given and np.all(ref >= ctx.lower) and np.all(ref <= ctx.upper):
        ok, pe, oe = ctx.meets(ref, task)
        if ok:  # q0 itself meets the target: nothing to move
            return IKResult(
                q=ref.copy(),
                status=IKStatus.CONVERGED,
                iterations=0,
                restarts=0,
                position_error=pe,
                orientation_error=oe,
                message="q0 meets the target",
                mode=mode,
            )
    return _Search(ctx, task, ref, mode, use_cf, max_iterations, max_restarts, seed).solve()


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
        sols = ctx.analytic.solve(ctx.centre + ctx.reach * u, u, None, q0=ref)
        if len(sols):
            qb = sols[0]
        else:  # the stretched pose is beyond a limit: start from it, clipped
            raw = ctx.analytic.solve(ctx.centre + ctx.reach * u, u, None, q0=ref, within_limits=False)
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
    return IKResult(
        q=qb,
        status=IKStatus.UNREACHABLE,
        iterations=0,
        restarts=0,
        position_error=pe,
        orientation_error=oe,
        message=msg,
        mode=mode,
    )


@dataclass
class _Evidence:
    """What the runs of one solve have shown (for the diagnosis of a failure)."""

    best: RunResult | None = None  # the best compromise within the limits (``exhausted``: cut short)
    position_q: np.ndarray | None = None  # within the limits, meets the position
    outside: list[np.ndarray] = field(default_factory=list)  # meet the whole task, outside the limits


class _Search:
    """One :func:`solve_ik` call past its quick answers: seeds, runs, the polish, the diagnosis."""

    def __init__(
        self,
        ctx: _Context,
        task: Task,
        ref: np.ndarray,
        mode: Mode,
        use_cf: bool,
        max_iterations: int,
        max_restarts: int,
        seed: int,
    ) -> None:
        self.ctx, self.task, self.ref, self.mode = ctx, task, ref, mode
        self.use_cf = use_cf
        self.max_iterations, self.max_restarts, self.seed = max_iterations, max_restarts, seed
        self.ev = _Evidence()
        self.iterations = 0
        self.runs = 0
        self.axis_err = math.nan
        self.starts: SeedStarts | None = None  # the closed form's starts (AnalyticIK.starts)
        self.cf_in = self.cf_out = ctx.empty  # the closed form's starts tried, within and outside the limits

    # -- the search ----------------------------------------------------------------------
    def solve(self) -> IKResult:
        ctx, task = self.ctx, self.task
        if self.use_cf:
            starts = self.starts = ctx.analytic.starts(task, self.ref)
            self.axis_err = starts.axis_error
            self.cf_in = starts.inside
            for q in self.cf_in:
                ok, pe, oe = ctx.meets(q, task)
                if ok:
                    msg = "converged (closed form)"
                    return IKResult(
                        q=q.copy(),
                        status=IKStatus.CONVERGED,
                        iterations=0,
                        restarts=0,
                        position_error=pe,
                        orientation_error=oe,
                        message=msg,
                        mode=self.mode,
                        axis_error=self.axis_err,
                    )
            self.cf_out = starts.outside()
        spec = task_spec(ctx.spec_template, task, self.max_iterations)
        free_spec = None
        for qs in self._seeds():
            r = run(ctx, qs.copy(), spec)  # (spec is read-only in a run)
            self._note(r)
            if r.converged:
                return self._converged(r.q, r.position_error, r.orientation_error)
            if ctx.free_retry and ctx.at_limit(r.q):  # stopped at a limit: the seed without limits, wrapped
                if free_spec is None:
                    free_spec = task_spec(ctx.free_template, task, self.max_iterations)
                done = self._free_run(qs, free_spec)
                if done is not None:
                    return done
        done = self._polish()
        if done is not None:
            return done
        return failure(self)

    def _seeds(self) -> Iterator[np.ndarray]:
        """Seeds in order: the closed form's branches (within the limits, then clipped), ``ref``,
        then random ones (deterministic), unless the closed form has settled the question."""
        ctx = self.ctx
        n = 0
        for q in self.cf_in:
            n += 1
            yield q
        for q in self.cf_out:
            n += 1
            yield ctx.clip(q)
        start = ctx.clip(self.ref)
        yield start
        n += 1
        Q, inside = self.starts.sweep() if self.starts is not None else (ctx.empty, None)
        if len(Q):  # the roll searched: pose branches as starts
            self.cf_in, self.cf_out = np.vstack((self.cf_in, Q[inside])), np.vstack((self.cf_out, Q[~inside]))
            for q in Q[inside]:
                n += 1
                yield q
            for q in Q[~inside]:
                n += 1
                yield ctx.clip(q)
        if self._settled():
            return
        count = max(0, self.max_restarts + 1 - n)
        if count == 0:
            return
        units = _restart_units(ctx, self.seed, count)
        span = ctx.upper - ctx.lower
        # joints that cannot move the task (the roll, in position mode) keep the reference's value
        Jr = pin.computeFrameJacobian(ctx.model, ctx.data, start, ctx.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        Jr = (Jr if Jr.ndim == 2 else Jr[:, None])[: 3 if self.task.mode is Mode.POSITION else 6]
        idle = np.einsum("ij,ij->j", Jr, Jr) < 1e-24  # column norm < 1e-12
        for u in units[:count]:
            q = ctx.lower + span * u  # = default_rng(seed).uniform(lower, upper), draw after draw
            q[idle] = start[idle]
            yield q

    def _settled(self) -> bool:
        """Whether the closed form has settled the question, so that random seeds cannot find
        another answer (:meth:`~arm5_pin.ik.seeds.SeedStarts.settles`)."""
        return self.starts is not None and self.starts.settles(self.ctx.centre)

    def _note(self, r: RunResult) -> None:
        self.iterations += r.iterations
        self.runs += 1
        ev = self.ev
        if r.position_error <= self.task.tol_p and ev.position_q is None:
            ev.position_q = r.q
        # a compromise only replaces an earlier one (nearer q0) if it is clearly better
        if ev.best is None or r.cost < ev.best.cost * (1.0 - 1e-6) - 1e-15:
            ev.best = r

    def _free_run(self, qs: np.ndarray, free_spec: np.ndarray) -> IKResult | None:
        """A run without limits from ``qs``: the answer if it wraps into the limits (else noted)."""
        ctx = self.ctx
        rf = run(_Free(ctx), qs.copy(), free_spec)
        self.iterations += rf.iterations
        if not rf.converged:
            return None
        q, inside = ctx.wrap_all(rf.q)
        if inside:
            ok, pe, oe = ctx.meets(q, self.task)
            if ok:
                return self._converged(q, pe, oe)
        self.ev.outside.append(q)
        return None

    def _converged(self, q: np.ndarray, pe: float, oe: float, how: str = "") -> IKResult:
        it, runs = self.iterations, self.runs
        msg = f"converged in {it} iterations" + (f" after {runs - 1} restarts" if runs > 1 else "") + how
        return IKResult(
            q=q,
            status=IKStatus.CONVERGED,
            iterations=it,
            restarts=max(runs - 1, 0),
            position_error=pe,
            orientation_error=oe,
            message=msg,
            mode=self.mode,
            axis_error=self.axis_err,
        )

    def _polish(self) -> IKResult | None:
        """The best compromise once more, with the weight of the orientation searched so that the
        position and orientation errors are in the ratio of their tolerances: an answer that meets
        both may exist where the caller's weight traded one for the other (bisection on log w
        around tol_position / tol_orientation, each run started from the last)."""
        task, best = self.task, self.ev.best
        if task.mode is Mode.POSITION or best is None:
            return None
        if best.position_error > 100.0 * task.tol_p or best.orientation_error > 100.0 * task.tol_o:
            return None
        centre = math.log10(task.tol_p / task.tol_o)
        lo, hi = centre - 2.0, centre + 2.0
        q = best.q
        for _ in range(_POLISH_STEPS):
            mid = 0.5 * (lo + hi)
            w = min(max(10.0**mid, 1e-9), MAX_WEIGHT)
            r = self.ctx.run(q, Task(task.mode, task.p, task.R, task.z, w, task.tol_p, task.tol_o), 30)
            self.iterations += r.iterations
            if r.converged:
                return self._converged(r.q, r.position_error, r.orientation_error, " (orientation weight balanced)")
            if r.position_error * task.tol_o > r.orientation_error * task.tol_p:
                hi = mid  # the position is the larger error: weigh the orientation less
            else:
                lo = mid
            q = r.q
        return None


def _restart_units(ctx: _Context, seed: int, count: int) -> np.ndarray:
    """The first ``count`` draws (count, n) in [0, 1) of ``np.random.default_rng(seed)``, cached per arm."""
    units = ctx.restart_units.get(seed)
    if units is None or len(units) < count:
        units = np.random.default_rng(seed).random((max(count, 20), ctx.n))
        if len(ctx.restart_units) >= 64:
            ctx.restart_units.clear()
        ctx.restart_units[seed] = units
    return units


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
