"""Closed-form inverse kinematics of the paper's arm (yaw, three parallel pitch joints, roll).

A target "position + approach" is reachable only if the approach lies in the arm's vertical plane
through the tool position; up to four solutions (front/back reach x elbow up/down) follow from
the paper's forward kinematics, each brought into its joint range by multiples of 2 pi where
possible, ordered by distance to a reference configuration. The formulas, and the compiled
kernels that evaluate them on the canonical form, are in :mod:`.closed_form`.

The closed form applies to every chain with the paper's structure, from DH rows or a URDF
(checked by :func:`arm5_pin.kinematics.structure.paper_structure`, which also gives the joint
signs, theta offsets and the base and tool transforms that map the chain onto the canonical
form); :class:`AnalyticIK` raises :class:`~arm5_pin.exceptions.ParamsError` naming the
structural reason for any other chain, whose IK then goes through the damped-least-squares
solver (:mod:`arm5_pin.ik.solve`) alone.

**What is exact.** Where the chain *is* its canonical form (the paper's arm, DH rows, the
SO-100: the structure's residual below 1e-12 m / rad), the formulas are the answers. A CAD
export is that form only up to its rounding (axes parallel to ~1e-5 rad, a structure residual of
~1e-6 .. 1e-5): there every branch of the canonical form is a start for a few Gauss-Newton steps
on the real chain (Pinocchio's forward kinematics), and only the refined answers are returned:
each reaches a reachable target to 1e-9 m and 1e-9 rad (:data:`EXACT`); for an approach out of the
arm's plane, the position is met to 1e-9 m and the approach is the nearest the chain has there.
Near a stretched or folded elbow both elbow branches are started, so none is missed.

:meth:`AnalyticIK.starts` is the seam the damped-least-squares solver uses (a
:class:`~arm5_pin.ik.seeds.SeedStarts`, staged; :meth:`AnalyticIK.seeds` gives them at once): the canonical
branches of any task (pose, position + approach, position), unrefined and regardless of the
limits, also for a position and approach on a tool that sits off the roll axis (the roll is
then searched so that the roll axis lies in the arm's plane).

The parts: :mod:`.closed_form` (the kernels), :mod:`.batch` (many targets at once),
:mod:`.plane` (the arm's plane: the axis error, the roll search), :mod:`.refine` (the refinement
on the real chain), :mod:`.seeds` (the starts of the solver); :class:`AnalyticIK` finds the
structure and answers the calls.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> ik = AnalyticIK(arm)
    >>> q = np.radians([30.0, 60.0, 40.0, -20.0, 90.0])
    >>> T = arm.fk(q)
    >>> sols = ik.solve(T[:3, 3], T[:3, 2], x_axis=T[:3, 0], q0=q)
    >>> bool(np.allclose(sols[0], q))
    True
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .. import _validate
from .._deprecation import UNSET, renamed, renamed_value
from .._query import CollisionQuery, as_query, free_rows
from ..exceptions import ParamsError
from ..kinematics.dh import PaperGeometry
from . import batch as _batched
from . import seeds as _seeds
from .closed_form import AXIS_EPS as AXIS_EPS
from .closed_form import LATERAL_EPS as LATERAL_EPS
from .closed_form import LIMIT_TOL, _single
from .closed_form import NEAR_AXIS as NEAR_AXIS
from .frames import approach_frame, roll_of, roll_reference, tool_x_from_roll
from .plane import plane_error
from .refine import EXACT, ChainRefiner, exact_branches
from .refine import REFINE_STEPS as REFINE_STEPS
from .result import IKInputError, Mode
from .seeds import ELEVATION_STEPS

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import Arm
    from .targets import Task

_TWO_PI = 2.0 * math.pi
#: A structure residual (m, rad) below this: the canonical form is the chain, nothing to refine.
EXACT_STRUCTURE = 1e-12


def shift_into(
    Q: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float = 0.0, mask: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles ``(..., n)`` (rad) outside their limits moved by the fewest turns (2 pi) that
    bring them inside, where that is possible (angles within ``tol`` of a limit are clipped onto it;
    angles already inside are kept); ``mask`` (n,) selects the joints that may turn (the revolute
    ones). Returns (the angles, whether each row is then within the limits).

    Example:
        >>> q, ok = shift_into(np.array([[7.0, 0.5]]), np.array([-np.pi, 0.0]), np.array([np.pi, 1.0]))
        >>> np.round(q, 6).tolist(), ok.tolist()
        ([[0.716815, 0.5]], [True])
    """
    Q = np.asarray(Q, dtype=float)
    below, above = Q < lower - tol, Q > upper + tol
    up = np.ceil((lower - tol - Q) / _TWO_PI)  # turns up that bring a low angle to the lower limit
    down = np.ceil((Q - upper - tol) / _TWO_PI)  # turns down for a high one
    W = np.where(below, Q + _TWO_PI * up, np.where(above, Q - _TWO_PI * down, Q))
    if mask is not None:
        W = np.where(mask, W, Q)
    inside = (W >= lower - tol) & (W <= upper + tol)
    W = np.where(inside, np.clip(W, lower, upper), Q)
    return W, inside.all(axis=-1)


def _arg(value: object, field: str, n: int) -> np.ndarray:
    """``value`` as ``(n,)`` floats (a quick pass for such an array; the kernel checks finiteness)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,):
        return value
    return _validate.vector(value, field, n, error=IKInputError)


def _pose_arg(value: object, field: str) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value
    return _validate.array(value, field, error=IKInputError)


#: Tolerances (rad, m) within which the tool's approach axis and the tool point count as lying on
#: the roll axis (then ``position+axis`` and ``position`` have a closed form too).
_ON_ROLL_ANGLE = 1e-4
_ON_ROLL_LENGTH = 1e-6


def free_branches(solutions: np.ndarray, checker: CollisionQuery | None) -> np.ndarray:
    """The rows of ``solutions`` ``(k, n)`` that ``checker`` (a :class:`~arm5_pin.collision.CollisionQuery`) calls free.

    ``checker=None`` keeps them all. The order (nearest the reference first) is kept.
    """
    if checker is None or len(solutions) == 0:
        return solutions
    return free_rows(as_query(checker, "checker", IKInputError), solutions)[0]


class AnalyticIK(_seeds.ClosedFormStarts):
    """Closed-form IK of an arm with the paper's structure, from a DH table or a URDF.

    The structure (a base yaw, three parallel pitch axes, a roll; any lengths, a shoulder offset
    a1, a lateral offset d4 along the pitch axes, a wrist offset a4, joint signs and theta
    offsets, base and tool transforms) comes from
    :func:`~arm5_pin.kinematics.structure.paper_structure`. Targets are turned into the
    canonical DH frames, solved there and the angles mapped back to the arm's joints
    (q = sign (theta - offset)). Where the canonical form is the chain only up to the
    structure's tolerance (a CAD export), every branch is refined on the real chain (see the
    module docstring: answers exact to :data:`EXACT`); :attr:`exact` says whether the chain is
    its canonical form.

    Poses (:meth:`solve_pose`, or :meth:`solve` with ``x_axis``) have a closed form for every
    such arm. A position with an approach axis (``x_axis=None``) has one when the tool's
    approach axis (the description's ``approach_axis``) lies on the roll axis and the tool point
    on it (:attr:`axis_closed_form`); otherwise the roll moves the tool or turns the approach,
    and :meth:`solve` without ``x_axis`` raises a :class:`~arm5_pin.exceptions.ParamsError`
    naming that reason (:attr:`why_no_axis_closed_form`); :meth:`seeds` still gives starts for it.
    The refinement runs on a ``pinocchio.Data`` of its own (``arm.data`` is not touched); like
    :class:`~arm5_pin.Arm`, an instance is not thread-safe.

    Args:
        arm: The arm.

    Raises:
        ParamsError: The chain does not have the paper's structure (field ``structure``; the
            message names the joints that break it).
    """

    def __init__(self, arm: Arm) -> None:
        from ..kinematics.structure import paper_structure

        s = paper_structure(arm)
        self.structure = s
        self.geometry: PaperGeometry = s.geometry
        g = self.geometry
        self.joint_names: list[str] = list(arm.joint_names)
        self.lower = np.asarray(arm.lower, dtype=float).copy()
        self.upper = np.asarray(arm.upper, dtype=float).copy()
        self._signs = s.joint_signs.astype(float).copy()
        self._off = s.theta_offsets
        t_lo, t_hi = self._signs * self.lower + self._off, self._signs * self.upper + self._off
        self._tlo, self._thi = np.minimum(t_lo, t_hi), np.maximum(t_lo, t_hi)
        self._garr = np.array((g.d1, g.a2, g.a3, g.d5, s.a1, s.a4, s.d4))
        self._mid_arr = 0.5 * (self.lower + self.upper)
        #: The arm is exactly the paper's form: targets and angles need no transformation.
        self.identity = s.paper_form and bool(np.allclose(arm.approach_axis, (0.0, 0.0, 1.0), atol=1e-15))
        self._lat = 0.0 if self.identity else float(s.d4)
        #: The chain is its canonical form (structure residual <= EXACT_STRUCTURE): the formulas are
        #: the answers; otherwise (a CAD export) every branch is refined on the real chain.
        self.exact: bool = bool(self.identity or max(s.residual_position, s.residual_rotation) <= EXACT_STRUCTURE)
        self._approach = np.asarray(arm.approach_axis, dtype=float).copy()
        self._Ra = approach_frame(arm.approach_axis)
        self._base = s.base
        self._base_inv = np.linalg.inv(s.base)
        self._tool_inv = np.linalg.inv(s.tool)
        # the real chain, for the refinement (a Data of its own: arm.data stays untouched)
        self._refiner = ChainRefiner(arm.model, arm.frame_id(arm.tool_frame), self._approach)
        self._model, self._data, self._fid = arm.model, self._refiner.data, self._refiner.fid
        w = s.tool[:3, :3] @ self._approach
        t = s.tool[:3, 3]
        on_axis = math.acos(min(1.0, abs(float(w[2])))) <= _ON_ROLL_ANGLE
        self.axis_closed_form: bool = bool(on_axis and math.hypot(t[0], t[1]) <= _ON_ROLL_LENGTH)
        self._sigma = 1.0 if w[2] >= 0.0 else -1.0
        self._tz = float(t[2])
        roll = self.joint_names[4]
        if self.axis_closed_form:
            self.why_no_axis_closed_form = ""
        elif not on_axis:
            self.why_no_axis_closed_form = (
                f"the tool's approach axis {np.round(arm.approach_axis, 6).tolist()} is "
                f"{math.degrees(math.acos(min(1.0, abs(float(w[2]))))):.4g} deg off the roll axis of "
                f"{roll!r}, so the roll turns it: a position and approach have no closed form"
            )
        else:
            self.why_no_axis_closed_form = (
                f"the tool point is {math.hypot(t[0], t[1]):.4g} m off the roll axis of {roll!r}, "
                "so the roll moves it: a position and approach have no closed form"
            )
        #: Centre (base frame) and radius (m) of a sphere that holds every tool position (with the
        #: structure's residual added, so that it bounds the real chain too).
        c = self._base @ np.array([0.0, 0.0, g.d1, 1.0])
        self.centre = c[:3].copy()
        self.max_reach_bound = (
            abs(s.a1)
            + abs(s.d4)
            + g.a2
            + g.a3
            + math.hypot(s.a4, g.d5)
            + float(np.linalg.norm(s.tool[:3, 3]))
            + 2.0 * s.residual_position
        )

    # -- reach ---------------------------------------------------------------------------
    @property
    def max_reach(self) -> float:
        """Largest distance from the shoulder (0, 0, d1) to the tool (m): a2 + a3 + d5 (paper form)."""
        g = self.geometry
        return g.a2 + g.a3 + g.d5

    # -- canonical frames ------------------------------------------------------------------
    def _canonical_pose(self, p: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, z, x) of canonical DH frame 5 for a tool pose (position ``p``, rotation ``R``)."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        C = self._base_inv @ T @ self._tool_inv
        return np.ascontiguousarray(C[:3, 3]), np.ascontiguousarray(C[:3, 2]), np.ascontiguousarray(C[:3, 0])

    def _canonical_axis(self, p: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position, z) of canonical DH frame 5 for a tool position and approach (on the roll axis)."""
        Bi = self._base_inv
        z = self._sigma * (Bi[:3, :3] @ a)
        return Bi[:3, :3] @ p + Bi[:3, 3] - self._tz * z, z

    def _tool_rotation(self, a: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The tool rotation whose approach is ``a`` and whose approach-frame x is (projected) ``x``."""
        xp = x - float(x @ a) * a
        n = float(np.linalg.norm(xp))
        if n < 1e-12:
            xp = roll_reference(a)
        else:
            xp = xp / n
        return np.column_stack((xp, np.cross(a, xp), a)) @ self._Ra.T

    def _to_q(self, theta: np.ndarray) -> np.ndarray:
        return self._signs * (theta - self._off)

    def _to_theta(self, q: np.ndarray) -> np.ndarray:
        return self._signs * q + self._off

    def _need_axis(self) -> None:
        if not self.axis_closed_form:
            raise ParamsError("structure", self.why_no_axis_closed_form)

    def axis_error(self, position: np.ndarray, approach: np.ndarray) -> float:
        """Angle (rad) between ``approach`` and the nearest approach the arm can have at ``position``.

        That nearest approach lies in the arm's vertical plane through the position (through the
        base axis unless the pitch axes have a lateral offset; any approach is possible for a
        position on the base axis, or within :data:`NEAR_AXIS` of it, where the plane is the
        approach's and the position moves by less than that). 0 means the axis is reachable as
        far as its direction is concerned (the position must still be). Measured on the canonical
        form: on a CAD arm it is exact up to the structure's deviation.

        Raises:
            ParamsError: The approach axis has no closed form on this arm (see the class).
        """
        if self.identity:
            return plane_error(position, approach, 0.0)
        self._need_axis()
        p, z = self._canonical_axis(np.asarray(position, dtype=float), np.asarray(approach, dtype=float))
        return plane_error(p, z, self.structure.d4)

    def axis_error_pose(self, position: np.ndarray, R: np.ndarray) -> float:
        """:meth:`axis_error` of the roll axis for a tool pose (position ``position``, rotation ``R``)."""
        if self.identity:
            return plane_error(position, R[:, 2], 0.0)
        p, z, _ = self._canonical_pose(np.asarray(position, dtype=float), np.asarray(R, dtype=float))
        return plane_error(p, z, self.structure.d4)

    def task_axis_error(self, task: Task) -> float:
        """:meth:`axis_error` of an IK task (an :class:`~arm5_pin.ik.targets.Task`; rad): the
        roll axis's for a pose, 0 in position mode, NaN where it is unknown (a position and
        approach on a tool off the roll axis)."""
        if task.mode is Mode.POSE:
            return self.axis_error_pose(task.p, task.R)
        if task.mode is Mode.AXIS:
            return self.axis_error(task.p, task.z) if self.axis_closed_form else math.nan
        return 0.0

    def approach_at(self, c1: float, s1: float, t: float) -> np.ndarray:
        """The tool approach (base frame) at elevation ``t`` (rad) in the plane of yaw (c1, s1)."""
        a = np.array([c1 * math.sin(t), s1 * math.sin(t), -math.cos(t)])
        if self.identity:
            return a
        return self._sigma * (self._base[:3, :3] @ a)

    # -- the canonical form (raw branches) ----------------------------------------------
    def _kernel(
        self, p: np.ndarray, a: np.ndarray, x: np.ndarray | None, ref: np.ndarray, within: bool, clamp: bool = False
    ) -> np.ndarray:
        """The canonical kernel on canonical inputs (``ref`` in canonical angles): ``(k, 5)`` thetas."""
        out = np.empty((4, 5))
        has_x = x is not None
        k = _single(self._garr, self._tlo, self._thi, p, a, x if has_x else a, has_x, ref, within, clamp, out)
        if k < 0:  # the kernel found a NaN or infinity: name it (a NaN stays one through the frames)
            for value, name in ((p, "position"), (a, "approach"), (x, "x_axis"), (ref, "q0")):
                if value is not None:
                    _validate.vector(value, name, error=IKInputError)
        return out[:k]

    def _to_q_rows(self, theta: np.ndarray) -> np.ndarray:
        return self._signs * (theta - self._off) if len(theta) else theta

    def _raw_pose(self, p: np.ndarray, R: np.ndarray, ref: np.ndarray, within: bool, clamp: bool) -> np.ndarray:
        """Canonical branches (joint angles, rad) for a tool pose."""
        if self.identity:
            return self._kernel(p, R[:, 2], R[:, 0], ref, within, clamp)
        pc, zc, xc = self._canonical_pose(p, R)
        return self._to_q_rows(self._kernel(pc, zc, xc, self._to_theta(ref), within, clamp))

    def _raw_axis(self, p: np.ndarray, a: np.ndarray, ref: np.ndarray, within: bool, clamp: bool) -> np.ndarray:
        """Canonical branches for a position and approach, the roll from ``ref`` (axis closed form)."""
        if self.identity:
            return self._kernel(p, a, None, ref, within, clamp)
        pc, zc = self._canonical_axis(p, a)
        return self._to_q_rows(self._kernel(pc, zc, None, self._to_theta(ref), within, clamp))

    # -- refinement on the real chain ------------------------------------------------------
    def refine(
        self,
        q: np.ndarray,
        position: np.ndarray,
        rotation: np.ndarray | None = None,
        approach: np.ndarray | None = None,
    ) -> tuple[np.ndarray, float, float]:
        """Gauss-Newton steps on the real chain from ``q`` towards a pose (``rotation``) or a position
        and ``approach`` (the tool's approach axis, then the roll is moved only as far as the
        approach needs it): the position first, the orientation as well as it can be met
        (:class:`~arm5_pin.ik.refine.ChainRefiner`).

        Returns:
            (q rad, position error m, orientation error rad), the errors measured on the chain.
        """
        return self._refiner.refine(q, position, rotation, approach)

    def _wrap_rows(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows moved by multiples of 2 pi into the limits where they fit (:func:`shift_into`, clipped
        within :data:`LIMIT_TOL`), and which rows are then within the limits."""
        return shift_into(Q, self.lower, self.upper, LIMIT_TOL)

    # -- single target -------------------------------------------------------------------
    def solve(
        self,
        position: np.ndarray,
        approach: np.ndarray,
        x_axis: np.ndarray | None = None,
        q0: np.ndarray | None = None,
        within_limits: bool = True,
        checker: CollisionQuery | None = None,
        *,
        q_ref: object = UNSET,
    ) -> np.ndarray:
        """All joint solutions for a tool position and approach axis (and optionally its x axis).

        Args:
            position: Tool position (m), 3 numbers, in the base frame.
            approach: Unit approach axis (the tool frame's ``approach_axis``, z of ``tool0`` for
                the paper's arm); if it is not in the arm's vertical plane through the position,
                it is first turned into it (see :meth:`axis_error`).
            x_axis: Wanted x axis of the approach frame (:func:`approach_frame`; the tool's x
                for an approach along z). It sets the roll; projected onto the plane
                perpendicular to the approach. ``None``: the roll is taken from ``q0`` (on a
                CAD arm, whose roll axis is the approach only to ~1e-5 rad, the roll nearest
                ``q0``'s that meets the approach).
            q0: Reference configuration (rad), as ``solve_ik``'s: solutions are ordered by
                Euclidean distance to it, and it supplies the free angles (the roll without
                ``x_axis``, the yaw for a position and approach both on the base axis,
                theta_234 for an approach perpendicular to the arm's plane). Default: the middle
                of the joint ranges. ``q_ref`` is its deprecated name.
            within_limits: Drop solutions outside the joint limits (default). With False every
                solution of the geometry is returned, wrapped into the ranges where possible.
            checker: A :class:`~arm5_pin.collision.CollisionQuery`: only the collision-free branches
                are returned (see :func:`free_branches`).

        Returns:
            ``(k, 5)`` array (rad), k in 0..4, nearest to ``q0`` first; k = 0 when the target
            is out of reach (or only reachable outside the limits).

        Raises:
            IKInputError: An argument of the wrong length, with complex, NaN or infinite entries.
            ParamsError: ``x_axis=None`` on an arm without a closed form for an approach axis.
        """
        if q_ref is not UNSET:
            q0 = renamed_value("AnalyticIK.solve", "q_ref", "q0", q_ref, q0 is not None)
        p = _arg(position, "position", 3)
        a = _arg(approach, "approach", 3)
        x = None if x_axis is None else _arg(x_axis, "x_axis", 3)
        ref = self._mid_arr if q0 is None else _arg(q0, "q0", 5)
        return free_branches(self._solve_checked(p, a, x, ref, bool(within_limits)), checker)

    def _solve_checked(
        self, p: np.ndarray, a: np.ndarray, x: np.ndarray | None, ref: np.ndarray, within: bool
    ) -> np.ndarray:
        """:meth:`solve` of float64 arrays of the right shapes (``(3,)``, ``ref`` ``(5,)``), as the
        IK solver passes them; finiteness is still checked (in the kernel)."""
        if self.identity:
            return self._kernel(p, a, x, ref, within)
        if x is not None:
            if not (np.all(np.isfinite(a)) and np.all(np.isfinite(x))):
                return self._kernel(p, a, x, ref, within)  # names the bad input
            return self._solve_rotation_checked(p, self._tool_rotation(a, x), ref, within)
        self._need_axis()
        if self.exact:
            return self._raw_axis(p, a, ref, within, False)
        # the roll of q_ref meets the approach only up to the rounding: the rolls that meet it exactly
        raw = np.vstack((self._raw_axis(p, a, ref, False, True), _seeds.sweep_seeds(self, p, a, ref)))
        return exact_branches(self, raw, p, None, a, ref, within)

    def _solve_rotation_checked(self, p: np.ndarray, R: np.ndarray, ref: np.ndarray, within: bool) -> np.ndarray:
        """The solutions for a full tool pose (position ``p`` (3,), rotation ``R`` (3, 3)), checked arrays."""
        if self.exact:
            return self._raw_pose(p, R, ref, within, False)
        raw = self._raw_pose(p, R, ref, False, True)
        return exact_branches(self, raw, p, R, None, ref, within)

    def solve_pose(
        self,
        T: np.ndarray,
        q0: np.ndarray | None = None,
        within_limits: bool = True,
        checker: CollisionQuery | None = None,
        *,
        q_ref: object = UNSET,
    ) -> np.ndarray:
        """:meth:`solve` for a 4x4 pose of the tool frame; with ``checker`` only the collision-free branches
        (``q_ref`` is the deprecated name of ``q0``)."""
        if q_ref is not UNSET:
            q0 = renamed_value("AnalyticIK.solve_pose", "q_ref", "q0", q_ref, q0 is not None)
        T = _pose_arg(T, "T")
        if T.shape != (4, 4):
            raise IKInputError("T", f"expected a 4x4 pose, got shape {T.shape}")
        ref = self._mid_arr if q0 is None else _arg(q0, "q0", 5)
        within = within_limits is not False
        if self.identity:
            return free_branches(self._kernel(T[:3, 3], T[:3, 2], T[:3, 0], ref, within), checker)
        p, R = np.ascontiguousarray(T[:3, 3]), np.ascontiguousarray(T[:3, :3])
        return free_branches(self._solve_rotation_checked(p, R, ref, within), checker)

    # -- seeds: the canonical branches of any IK task (the seam of the DLS solver) ----------
    def starts(self, task: Task, q0: np.ndarray) -> _seeds.AnalyticStarts:
        """The solver's starts for an IK task (an :class:`~arm5_pin.ik.targets.Task`), staged:
        a :class:`~arm5_pin.ik.seeds.SeedStarts` whose rows within the limits are computed at
        once, those outside them and the roll search on first use (see :meth:`seeds` for what
        the branches are). ``q0`` ``(5,)`` rad is the reference configuration (not copied)."""
        return _seeds.AnalyticStarts(self, task, q0)

    @renamed(q_ref="q0")
    def seeds(self, task: Task, q0: np.ndarray, sweep: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Starts for an IK task (an :class:`~arm5_pin.ik.targets.Task`): the canonical branches.

        Pose: the closed form's branches. Position and approach: the closed form with the roll of
        ``q0`` where the tool's approach axis and point lie on the roll axis; otherwise (and
        also on a CAD arm, whose roll turns the approach slightly) the roll angles about the
        approach at which the roll axis lies in the arm's plane are searched, and the pose closed
        form is solved at each. Position: the approach elevation of ``q0`` (or the nearest one
        with branches within the limits, see :func:`~arm5_pin.ik.seeds.elevation_seeds`). A wrist point just out of
        reach gives the stretched elbow (the nearest configuration), not nothing.

        These are starts, not answers: unrefined on a CAD arm, and regardless of the limits.
        ``sweep=False`` leaves the roll search out (:func:`~arm5_pin.ik.seeds.needs_sweep` says when
        it would run). All of :meth:`starts` at once (:meth:`~arm5_pin.ik.seeds.SeedStarts.rows`):
        the solver asks for the stages one by one, the rows outside the limits and the roll
        search only when the first ones fail.

        Returns:
            ``(Q, inside)``: ``(k, 5)`` joint angles (rad), wrapped into the ranges where they
            fit, those within the limits first (nearest ``q0`` first), then the others (least
            excess first); ``inside`` ``(k,)`` says which rows are within the limits. ``q0`` is
            the reference configuration (rad) as in :meth:`solve` (``q_ref`` its deprecated name).
        """
        return _seeds.AnalyticStarts(self, task, q0).rows(sweep)

    # -- batched -------------------------------------------------------------------------
    def solve_batch(
        self,
        positions: np.ndarray,
        approaches: np.ndarray,
        x_axes: np.ndarray | None = None,
        q0: np.ndarray | None = None,
        *,
        q_ref: object = UNSET,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solve` over many targets at once (one compiled loop over the targets with numba;
        on a CAD arm, whose branches are refined on the real chain, one target after the other).

        Args:
            positions: ``(..., 3)`` tool positions (m).
            approaches: ``(..., 3)`` unit approach axes.
            x_axes: ``(..., 3)`` wanted x axes of the approach frame, or ``None`` (the roll from
                ``q0``).
            q0: ``(5,)`` or ``(..., 5)`` reference configuration(s) (rad); default: middle of
                the ranges (``q_ref`` is its deprecated name).

        Returns:
            ``(q, valid)``: ``q`` is ``(..., 4, 5)`` (rad), the four branches of each target ordered
            by distance to ``q0`` with the valid ones first; ``valid`` is ``(..., 4)`` bool,
            True where the branch exists and lies within the joint limits. Invalid rows hold NaN.

        Raises:
            IKInputError: Wrong shapes, complex, NaN or infinite entries (the field is named).
            ParamsError: ``x_axes=None`` on an arm without a closed form for an approach axis.
        """
        if q_ref is not UNSET:
            q0 = renamed_value("AnalyticIK.solve_batch", "q_ref", "q0", q_ref, q0 is not None)
        P = _validate.batch(positions, "positions", 3, error=IKInputError)
        A = _validate.batch(approaches, "approaches", 3, error=IKInputError)
        X = None if x_axes is None else _validate.batch(x_axes, "x_axes", 3, error=IKInputError)
        return self._solve_batch(P, A, X, q0)

    _solve_batch = _batched.solve_batch  # (the batch module's function, this instance first)

    def solve_pose_batch(
        self, T: np.ndarray, q0: np.ndarray | None = None, *, q_ref: object = UNSET
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solve_batch` for ``(..., 4, 4)`` poses of the tool frame (``q_ref``: ``q0``'s deprecated name)."""
        if q_ref is not UNSET:
            q0 = renamed_value("AnalyticIK.solve_pose_batch", "q_ref", "q0", q_ref, q0 is not None)
        T = _validate.array(T, "T", error=IKInputError)
        if T.ndim < 2 or T.shape[-2:] != (4, 4):
            raise IKInputError("T", f"expected (..., 4, 4) poses, got shape {T.shape}")
        Rs = None if self.identity else T[..., :3, :3].reshape(-1, 3, 3)
        return self._solve_batch(T[..., :3, 3], T[..., :3, 2], T[..., :3, 0], q0, Rs)


__all__ = [
    "ELEVATION_STEPS",
    "EXACT",
    "AnalyticIK",
    "approach_frame",
    "free_branches",
    "shift_into",
    "roll_of",
    "roll_reference",
    "tool_x_from_roll",
]
