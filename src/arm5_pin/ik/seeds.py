"""The closed form's starts for the damped-least-squares solver: the canonical branches of any IK task.

**The seam.** :func:`~arm5_pin.ik.solve_ik` asks a closed form one thing:
``starts(task, q0)``, a :class:`SeedStarts` of that task (its axis error, the starts within the
limits, then on demand the starts outside them, the roll-searched branches, and whether the
closed form has settled the task). It touches nothing else of the closed form while searching.
The stages are lazy because most tasks converge from the first: the starts within the limits
are computed at once, the others only when those fail.

**Another arm family.** A closed form of another arm family subclasses :class:`ClosedFormStarts`
and implements two methods: ``seeds(task, q0) -> (Q, inside)`` (every start, eagerly) and
``task_axis_error(task) -> float``; the default :meth:`ClosedFormStarts.starts` wraps them with
:meth:`SeedStarts.from_seeds` (no roll search, never settled: the random restarts always run when
the starts fail). A family that can stage its work, or prove that its branches are every
answer, overrides ``starts()`` and returns its own :class:`SeedStarts` subclass, as
:class:`~arm5_pin.ik.analytic.AnalyticIK` does (:class:`AnalyticStarts`).

**The paper's family** (the functions below, each taking the
:class:`~arm5_pin.ik.analytic.AnalyticIK` of the arm). Pose: the closed form's branches. Position
and approach: the closed form with the roll of ``q0`` where the tool's approach axis and point lie
on the roll axis; otherwise (and on a CAD arm, whose roll turns the approach slightly) the roll
angles about the approach at which the roll axis lies in the arm's plane (:mod:`.plane`), with the
pose closed form solved at each. Position: the approach elevation of ``q0``, or the nearest one
with branches within the limits (:func:`elevation_seeds`). Starts, not answers: unrefined on a CAD
arm, and regardless of the limits (those within them first).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .closed_form import LATERAL_EPS, _scan_elevations
from .frames import frames_about
from .plane import roll_angles, sweep_basis
from .result import Mode

if TYPE_CHECKING:  # pragma: no cover
    from .analytic import AnalyticIK
    from .targets import Task

#: Approach elevations tried (rad, relative to the reference's theta_234) in position mode.
ELEVATION_STEPS = (0.0,) + tuple(s * 0.15 * k for k in range(1, 22) for s in (1.0, -1.0))
_STEPS = np.array(ELEVATION_STEPS)
#: No start (read-only: shared by every task that has none), and no roll search.
_NONE = np.empty((0, 5))
_NONE.flags.writeable = False
_NO_SWEEP = (_NONE, np.empty(0, dtype=bool))
_NO_SWEEP[1].flags.writeable = False


class SeedStarts:
    """The closed form's starts for one IK task, in the order the solver tries them.

    Joint angles are rad (m for a prismatic joint), one row per start, ``n`` columns (the arm's
    joints). The base class holds its stages as given (:meth:`from_seeds`); a subclass may
    compute :meth:`outside` and :meth:`sweep` on first use (:class:`AnalyticStarts`).

    Attributes:
        axis_error: Angle (rad) between the task's approach and the nearest approach the arm can
            have at the task's position (0 in position mode; NaN where the closed form cannot
            tell). The solver reports it, and names it when the orientation is out of reach.
        inside: ``(k, n)`` starts within the joint limits, nearest ``q0`` first, computed at
            once (the solver tries these first: most tasks converge from one of them).

    Args:
        axis_error, inside: As the attributes. outside: ``(k, n)`` rad, the rows of
            :meth:`outside` (default none). sweep: ``(Q, inside)``, the answer of :meth:`sweep`
            (default none). settled: the answer of :meth:`settles`.
    """

    __slots__ = ("_outside", "_settled", "_sweep", "axis_error", "inside")

    def __init__(
        self,
        axis_error: float,
        inside: np.ndarray,
        outside: np.ndarray | None = None,
        sweep: tuple[np.ndarray, np.ndarray] | None = None,
        settled: bool = False,
    ) -> None:
        self.axis_error = float(axis_error)
        self.inside = inside
        n = inside.shape[1]
        self._outside = np.empty((0, n)) if outside is None else outside
        self._sweep = (np.empty((0, n)), np.empty(0, dtype=bool)) if sweep is None else sweep
        self._settled = bool(settled)

    @classmethod
    def from_seeds(cls, Q: object, inside: object, axis_error: float, settled: bool = False) -> SeedStarts:
        """The starts of an eager closed form: ``Q`` ``(k, n)`` joint angles (rad) ordered as the
        solver should try them, ``inside`` ``(k,)`` which of them are within the limits (those
        are tried first), ``axis_error`` (rad, see the class). No roll search; ``settled``: the
        rows are every answer there is (or the task is out of reach), so that the solver tries
        no random start after them (False: it does, the safe answer)."""
        Q = np.asarray(Q, dtype=float)
        mask = np.asarray(inside, dtype=bool)
        if Q.ndim != 2 or mask.shape != (len(Q),):
            raise ValueError(f"expected (k, n) starts and (k,) flags, got {Q.shape} and {mask.shape}")
        return cls(axis_error, Q[mask], Q[~mask], settled=settled)

    def outside(self) -> np.ndarray:
        """``(k, n)`` starts outside the joint limits (rad), least excess first; the solver clips
        them into the limits and asks for them only when none of :attr:`inside` converged."""
        return self._outside

    def sweep(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Q, inside)``: the roll-searched branches (``(k, n)`` rad, those within the limits
        first) and which of them are within the limits; empty where the task needs no roll
        search. Asked for after :meth:`outside` and the caller's ``q0`` failed."""
        return self._sweep

    def settles(self, centre: np.ndarray) -> bool:
        """Whether the closed form has settled the task, so that no random start can find another
        answer: its starts are every answer there is, or the task is out of reach. ``centre``
        (3,) m is the solver's centre of reach (the shoulder), through whose vertical the
        arm's plane turns."""
        return self._settled

    def rows(self, sweep: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Every start at once as ``(Q, inside)``: :attr:`inside`, then :meth:`outside`, then
        (with ``sweep``) the roll-searched rows; ``inside`` ``(k,)`` flags the rows within the limits."""
        Q = np.vstack((self.inside, self.outside()))
        mask = np.arange(len(Q)) < len(self.inside)
        if sweep:
            S, s_in = self.sweep()
            if len(S):
                Q, mask = np.vstack((Q, S)), np.concatenate((mask, s_in))
        return Q, mask


class AnalyticStarts(SeedStarts):
    """:class:`SeedStarts` of the paper's family (:class:`~arm5_pin.ik.analytic.AnalyticIK`):
    :attr:`inside` at once (:func:`inside_seeds`), :meth:`outside` (:func:`outside_seeds`) and
    :meth:`sweep` (:func:`sweep`, where :func:`needs_sweep`) on first use, :meth:`settles` by
    :func:`settles`. Where the rows within the limits and those outside them come from one
    kernel call (a position and approach, a position), that call is made once. ``q0`` ``(5,)``
    rad is the reference configuration (not copied: not to be changed while the starts are in use)."""

    __slots__ = ("_ik", "_q0", "_rows", "_task")

    def __init__(self, ik: AnalyticIK, task: Task, q0: np.ndarray) -> None:
        self._ik, self._task, self._q0 = ik, task, q0
        self.axis_error = ik.task_axis_error(task)
        self._outside = self._sweep = self._rows = None  # (computed on first use)
        mode = task.mode
        if mode is Mode.POSE:  # the kernel's in-limit rows, sorted by distance (as inside_seeds)
            self.inside = ik._raw_pose(task.p, task.R, q0, True, True)
        elif mode is Mode.AXIS:
            Q, inside = self._rows = order(ik, axis_rows(ik, task, q0, False), q0)
            self.inside = Q[inside]
        elif not ik.axis_closed_form:
            self.inside = self._outside = _NONE
        else:
            Q, inside = elevation_seeds(ik, task.p, q0, flagged=True)
            if inside:  # the in-limit rows, sorted by distance already: nothing outside
                self.inside, self._outside = Q, _NONE
            else:
                Q, inside = self._rows = order(ik, Q, q0)
                self.inside = Q[inside]

    def outside(self) -> np.ndarray:
        if self._outside is None:
            if self._rows is None:
                self._outside = outside_seeds(self._ik, self._task, self._q0)
            else:
                Q, inside = self._rows
                self._outside = Q[~inside]
        return self._outside

    def sweep(self) -> tuple[np.ndarray, np.ndarray]:
        if self._sweep is None:
            needed = needs_sweep(self._ik, self._task)
            self._sweep = sweep(self._ik, self._task, self._q0) if needed else _NO_SWEEP
        return self._sweep

    def settles(self, centre: np.ndarray) -> bool:
        return settles(self._ik, self._task, self.axis_error, centre)

    def rows(self, sweep: bool = True) -> tuple[np.ndarray, np.ndarray]:
        if sweep and needs_sweep(self._ik, self._task):  # ordered as a whole, as :func:`seeds` orders
            return seeds(self._ik, self._task, self._q0, sweep=True)
        return super().rows(sweep=False)


class ClosedFormStarts:
    """What :func:`~arm5_pin.ik.solve_ik` needs of a closed form: :meth:`starts`.

    A closed form of another arm family subclasses this and implements :meth:`seeds` and
    :meth:`task_axis_error`; the default :meth:`starts` builds on them. One that stages its work
    overrides :meth:`starts` (and :meth:`seeds` then follows from it: :meth:`SeedStarts.rows`).
    """

    def seeds(self, task: Task, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(Q, inside)``: every start for ``task`` (an :class:`~arm5_pin.ik.targets.Task`), ``(k, n)``
        joint angles (rad) in the order to try them, and ``(k,)`` which are within the limits;
        ``q0`` ``(n,)`` rad is the reference configuration (starts nearest it first)."""
        raise NotImplementedError

    def task_axis_error(self, task: Task) -> float:
        """The angle (rad) between the task's approach and the nearest one the arm has at its
        position (0 in position mode, NaN where unknown); see :attr:`SeedStarts.axis_error`."""
        raise NotImplementedError

    def starts(self, task: Task, q0: np.ndarray) -> SeedStarts:
        """The :class:`SeedStarts` of ``task`` from ``q0`` (rad): by default :meth:`seeds` and
        :meth:`task_axis_error` wrapped by :meth:`SeedStarts.from_seeds`."""
        Q, inside = self.seeds(task, q0)
        return SeedStarts.from_seeds(Q, inside, self.task_axis_error(task))


def seeds(ik: AnalyticIK, task: Task, q0: np.ndarray, sweep: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`AnalyticIK.seeds <arm5_pin.ik.analytic.AnalyticIK.seeds>`: ``(Q, inside)``, the rows
    within the limits first (nearest ``q0`` first), then the others (least excess first)."""
    Q_in = inside_seeds(ik, task, q0, sweep)
    Q_out = outside_seeds(ik, task, q0, sweep)
    inside = np.concatenate((np.ones(len(Q_in), dtype=bool), np.zeros(len(Q_out), dtype=bool)))
    return np.vstack((Q_in, Q_out)), inside


def inside_seeds(ik: AnalyticIK, task: Task, q0: np.ndarray, sweep: bool = False) -> np.ndarray:
    """The rows of :func:`seeds` within the limits, nearest ``q0`` first (the kernel's own
    order: no roll search unless ``sweep``)."""
    if task.mode is Mode.POSE:
        return ik._raw_pose(task.p, task.R, q0, True, True)
    if task.mode is Mode.AXIS:
        Q, inside = order(ik, axis_rows(ik, task, q0, sweep), q0)
        return Q[inside]
    if not ik.axis_closed_form:
        return np.empty((0, 5))
    Q, inside = elevation_seeds(ik, task.p, q0, flagged=True)
    if inside:  # the kernel's in-limit rows come sorted by distance already
        return Q
    Q, inside = order(ik, Q, q0)
    return Q[inside]


def outside_seeds(ik: AnalyticIK, task: Task, q0: np.ndarray, sweep: bool = False) -> np.ndarray:
    """The rows of :func:`seeds` outside the limits, least excess first."""
    if task.mode is Mode.POSE:
        Q = ik._raw_pose(task.p, task.R, q0, False, True)
    elif task.mode is Mode.AXIS:
        Q = axis_rows(ik, task, q0, sweep)
    else:
        if not ik.axis_closed_form:
            return np.empty((0, 5))
        Q, inside = elevation_seeds(ik, task.p, q0, flagged=True)
        if inside:
            return np.empty((0, 5))
    Q, inside = order(ik, Q, q0)
    return Q[~inside]


def axis_rows(ik: AnalyticIK, task: Task, q0: np.ndarray, sweep: bool) -> np.ndarray:
    """The canonical branches of a position and approach (the roll searched with ``sweep``), unsorted."""
    parts = []
    if ik.axis_closed_form:
        parts.append(ik._raw_axis(task.p, task.z, q0, False, True))
    if sweep and needs_sweep(ik, task):
        parts.append(sweep_seeds(ik, task.p, task.z, q0))
    return np.vstack(parts) if parts else np.empty((0, 5))


def needs_sweep(ik: AnalyticIK, task: Task) -> bool:
    """Whether :func:`seeds` searches the roll for ``task``: a position and approach where the
    roll moves the tool or turns its approach (no axis closed form, or a CAD arm's rounding)."""
    return task.mode is Mode.AXIS and not (ik.axis_closed_form and ik.exact)


def sweep(ik: AnalyticIK, task: Task, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sweep_seeds` of a position-and-approach task, ordered as :func:`seeds` orders."""
    return order(ik, sweep_seeds(ik, task.p, task.z, q0), q0)


def order(ik: AnalyticIK, Q: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kernel rows (already wrapped into the ranges where they fit) ordered as :func:`seeds` says."""
    if len(Q) <= 1:
        inside = ((Q >= ik.lower) & (Q <= ik.upper)).all(axis=1)
        return Q, inside
    over = (np.maximum(ik.lower - Q, 0.0) + np.maximum(Q - ik.upper, 0.0)).sum(axis=1)
    inside = over == 0.0
    D = Q - q0
    d = (D * D).sum(axis=1)
    idx = np.lexsort((np.where(inside, d, over), ~inside))
    return Q[idx], inside[idx]


def sweep_seeds(ik: AnalyticIK, position: np.ndarray, approach: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """Pose branches for a position and approach on any tool: at the roll angles about the approach
    at which the chain's roll axis lies in the arm's plane through the wrist (:func:`~.plane.roll_angles`),
    the pose closed form is solved (clamped, regardless of the limits). Returns ``(k, 5)`` joint
    angles (rad), unsorted."""
    p = np.asarray(position, dtype=float)
    a = np.asarray(approach, dtype=float)
    starts = roll_angles(sweep_basis(p, a, ik._base_inv, ik._tool_inv, ik._Ra), ik._lat)
    if not starts:
        return np.empty((0, 5))
    rows = [ik._raw_pose(p, F @ ik._Ra.T, q0, False, True) for F in frames_about(a, np.array(starts))]
    return np.vstack(rows)


def settles(ik: AnalyticIK, task: Task, axis_error: float, centre: np.ndarray) -> bool:
    """Whether the closed form settles ``task``, so that no start elsewhere can find another answer:
    its branches are all the answers there are (the chain is its canonical form; a pose, or a
    position and approach on a tool on the roll axis), or the approach is so far out of the arm's
    plane (``axis_error``, rad) that no answer within the tolerances exists (beyond what the
    position tolerance can turn the plane by at the distance of the position from the vertical
    through ``centre``, m, and beyond a CAD export's rounding). Never in position mode."""
    if task.mode is Mode.POSITION:
        return False
    complete = task.mode is Mode.POSE or ik.axis_closed_form
    if ik.exact and complete:
        return True
    if math.isnan(axis_error):
        return False
    s = ik.structure
    rho = max(math.hypot(task.p[0] - centre[0], task.p[1] - centre[1]), 1e-3)
    margin = task.tol_o + task.tol_p / rho + 100.0 * (s.deviation + s.residual_rotation)
    return axis_error > margin


def elevation_plane(ik: AnalyticIK, position: np.ndarray, q0: np.ndarray) -> tuple[float, float, float]:
    """(cos yaw, sin yaw, elevation theta_234) of the arm's plane through ``position`` on ``q0``'s side.

    The yaw's plane is in front of the base axis or behind it, whichever ``q0`` faces, so
    that ``q0``'s own elevation reproduces its approach
    (:meth:`AnalyticIK.approach_at <arm5_pin.ik.analytic.AnalyticIK.approach_at>`).
    """
    th = q0 if ik.identity else ik._to_theta(q0)
    p = position if ik.identity else ik._base_inv[:3, :3] @ position + ik._base_inv[:3, 3]
    px, py = float(p[0]), float(p[1])
    rh = math.hypot(px, py)
    lat = float(ik.structure.d4) if not ik.identity else 0.0
    if abs(lat) > LATERAL_EPS and rh >= abs(lat):
        rho = math.sqrt(rh * rh - lat * lat)
        phi = math.atan2(py, px)
        cands = [phi + math.atan2(lat, rho), phi + math.atan2(lat, -rho)]
        yaw = min(cands, key=lambda t: -math.cos(th[0] - t))
    elif rh > 1e-12:
        yaw = math.atan2(py, px)
        if math.cos(th[0] - yaw) < 0.0:
            yaw += math.pi
    else:
        yaw = float(th[0])
    return math.cos(yaw), math.sin(yaw), float(th[1] + th[2] + th[3])


def elevation_seeds(ik: AnalyticIK, position: np.ndarray, q0: np.ndarray, flagged: bool = False) -> np.ndarray:
    """Branches for a position alone (axis closed form): at the approach elevation of ``q0``
    in the arm's plane on ``q0``'s side, else at the nearest of :data:`ELEVATION_STEPS` with
    branches within the limits (tried in order in one compiled call), else at the elevation that
    exceeds the limits least (a grid over the turn, then finer grids). ``(k, 5)``; with
    ``flagged``, ``(rows, whether they are the in-limit rows sorted by distance to q0)``."""
    p = np.asarray(position, dtype=float)
    c1, s1, t0 = elevation_plane(ik, p, q0)
    out, counts, hit = elevations(ik, p, c1, s1, t0 + _STEPS, q0, True, first=True)  # in order
    if hit >= 0:
        sols = out[hit, : counts[hit]]
        return (sols, True) if flagged else sols
    t = least_excess_elevation(ik, p, c1, s1, t0, q0)
    ts = np.array([t0 if t is None else t])
    out, counts, _ = elevations(ik, p, c1, s1, ts, q0, False, clamp=t is None)
    sols = out[0, : counts[0]]
    return (sols, False) if flagged else sols


def elevations(
    ik: AnalyticIK,
    p: np.ndarray,
    c1: float,
    s1: float,
    ts: np.ndarray,
    q0: np.ndarray,
    within: bool,
    clamp: bool = False,
    first: bool = False,
) -> tuple[np.ndarray, np.ndarray, int]:
    """The axis closed form at the elevations ``ts`` of the plane (c1, s1), in one compiled call:
    ``(len(ts), 4, 5)`` joint angles, the number of branches at each, and with ``first`` the
    index of the first elevation that has branches (the scan stops there; -1: none)."""
    n = len(ts)
    out = np.zeros((n, 4, 5))  # (rows past a count stay 0, never garbage)
    counts = np.zeros(n, dtype=np.int64)
    if ik.identity:
        P, R, tz = p, q0, 0.0
    else:
        Bi = ik._base_inv
        P, R, tz = Bi[:3, :3] @ p + Bi[:3, 3], ik._to_theta(q0), ik._tz
    hit = _scan_elevations(ik._garr, ik._tlo, ik._thi, P, c1, s1, tz, ts, R, within, clamp, first, out, counts)
    if not ik.identity:
        out = ik._signs * (out - ik._off)
    return out, counts, hit


def least_excess_elevation(
    ik: AnalyticIK, p: np.ndarray, c1: float, s1: float, t0: float, q0: np.ndarray
) -> float | None:
    """The approach elevation (rad) whose branches exceed the joint limits least: a grid over the
    whole turn, then finer grids around the best point (each one batched call; 4e-9 rad in the
    end, enough to land in a band of in-limit elevations a micro-radian wide). None if no
    elevation reaches."""

    def excess(ts: np.ndarray) -> np.ndarray:
        out, counts, _ = elevations(ik, p, c1, s1, ts, q0, False)
        over = np.maximum(ik.lower - out, 0.0) + np.maximum(out - ik.upper, 0.0)
        tot = over.sum(axis=2)
        tot[np.arange(4)[None, :] >= counts[:, None]] = np.inf
        return tot.min(axis=1)

    grid = t0 + np.linspace(-math.pi, math.pi, 721)
    values = excess(grid)
    k = int(np.argmin(values))
    if not math.isfinite(values[k]):
        return None
    best_t, best_v = float(grid[k]), float(values[k])
    step = float(grid[1] - grid[0])
    for _ in range(4):  # zoom: 201 points over the two cells around the best
        if best_v == 0.0:
            break
        grid = best_t + np.linspace(-step, step, 201)
        values = excess(grid)
        k = int(np.argmin(values))
        if values[k] < best_v:
            best_t, best_v = float(grid[k]), float(values[k])
        step = float(grid[1] - grid[0])
    return best_t
