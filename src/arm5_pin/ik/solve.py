"""Inverse kinematics: damped least squares on Pinocchio, seeded by the closed form where it applies.

A 5-DOF arm cannot meet an arbitrary 6-D pose, so the task is chosen explicitly:

=================  ==========================================  ===================================
mode               what is matched                              residual (rows)
=================  ==========================================  ===================================
``position``       tool position (m)                            p* - p (3)
``position+axis``  position and the approach axis (z of         p* - p (3), w (z* - z) (3);
                   ``tool0``); with ``roll`` the full pose      with ``roll``: as ``pose``
``pose``           position and orientation (6-D)               p* - p (3), w log3(R* R^T) (3)
=================  ==========================================  ===================================

``w`` is ``orientation_weight`` (m/rad): it trades orientation against position when both
cannot be met. The solver minimises the weighted residual by Levenberg-Marquardt steps
(Sugihara's error-dependent damping, lambda = 0.1 * 0.5 |e|^2 + 1e-9)::

    dq = (J^T J + lambda I)^-1 J^T e,   J = [Jv; w Jlog3(R* R^T) Jw] (pose),  [Jv; -w [z]x Jw] (axis)

with Jv, Jw the rows of Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian of ``tool0``. A step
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
from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

import numpy as np
import pinocchio as pin

from ..exceptions import InputError, ParamsError
from ..kinematics.model import Arm
from .analytic import AnalyticIK, roll_of, tool_x_from_roll

log = logging.getLogger(__name__)

Mode = Literal["position", "position+axis", "pose"]
MODES: tuple[str, ...] = ("position", "position+axis", "pose")

#: Fractions of each joint range that make the default seed: generic, far from q = 0 (singular).
DEFAULT_SEED_FRACTIONS = (0.5, 0.6, 0.7, 0.35, 0.5)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_fk = pin.forwardKinematics
_update = pin.updateFramePlacement
_jac = pin.computeFrameJacobian
_log3 = pin.log3
_jlog3 = pin.Jlog3
_I3 = np.eye(3)
#: A run ends after this many iterations without progress.
_STALL = 6
_Z3 = np.zeros(3)
#: Error-dependent damping lambda = _DAMP_GAIN * 0.5 |e|^2 + _DAMP_MIN (Sugihara's, m^2).
_DAMP_GAIN = 0.1
_DAMP_MIN = 1e-9
#: Approach elevations tried (rad, relative to the reference's theta_234) to seed position mode.
_ELEVATION_STEPS = (0.0,) + tuple(s * 0.15 * k for k in range(1, 22) for s in (1.0, -1.0))


class IKInputError(InputError):
    """A bad argument to the IK (non-finite target, non-unit approach, unknown mode, ...).

    Attributes:
        field: Name of the argument, e.g. ``target`` or ``approach``.
    """


class IKStatus(StrEnum):
    """Why an IK run ended."""

    CONVERGED = "converged"
    UNREACHABLE = "unreachable"
    ORIENTATION_UNREACHABLE = "orientation_unreachable"
    JOINT_LIMITS = "joint_limits"
    MAX_ITERATIONS = "max_iterations"


@dataclass
class IKResult:
    """The answer of :func:`solve_ik`.

    Attributes:
        q: Joint angles (rad), always within the joint limits.
        success: Errors within the caller's tolerances and ``q`` within limits.
        status: :class:`IKStatus`.
        iterations: Damped-least-squares iterations over all runs (0: the closed form was exact).
        restarts: Runs started after the first one.
        position_error: |p* - p| (m).
        orientation_error: Orientation error (rad): angle of R* R^T (pose), angle between the
            approach axes (position+axis), 0 in position mode.
        message: A sentence for a person.
        mode: The task that was solved.
        axis_error: For the paper's geometry, how far (rad) the wanted approach axis is from the
            nearest one the arm can have at that position (0 when reachable); NaN if unknown.
    """

    q: np.ndarray
    success: bool
    status: IKStatus
    iterations: int
    restarts: int
    position_error: float
    orientation_error: float
    message: str
    mode: str
    axis_error: float = math.nan

    def as_dict(self) -> dict:
        """Plain data for JSON."""
        return {
            "q_rad": self.q.tolist(),
            "success": self.success,
            "status": self.status.value,
            "iterations": self.iterations,
            "restarts": self.restarts,
            "position_error_m": self.position_error,
            "orientation_error_rad": self.orientation_error,
            "axis_error_rad": None if math.isnan(self.axis_error) else self.axis_error,
            "mode": self.mode,
            "message": self.message,
        }


# ------------------------------------------------------------------------------------------
# Per-arm context (cached)
# ------------------------------------------------------------------------------------------


class _Context:
    """What the solver needs of an arm, computed once per :class:`Arm`."""

    def __init__(self, arm: Arm) -> None:
        self.arm = arm
        self.model = arm.model
        self.data = arm.model.createData()  # the solver's own Data: arm.data stays untouched
        self.fid = arm.frame_id("tool0")
        self.lower = np.asarray(arm.lower, dtype=float).copy()
        self.upper = np.asarray(arm.upper, dtype=float).copy()
        self.default_seed = self.lower + (self.upper - self.lower) * np.asarray(DEFAULT_SEED_FRACTIONS)
        self.spec_template = _spec_template(self.lower, self.upper)
        self.restart_units: dict[int, np.ndarray] = {}  # seed -> draws, see _restart_units
        self.start_key = b""  # q.tobytes() of the last run's start, see _start_kinematics
        self.start_kinematics: tuple[np.ndarray, np.ndarray] = (np.empty((6, 0)), np.empty((4, 4)))
        try:
            self.analytic: AnalyticIK | None = AnalyticIK(arm)
            self.why_no_closed_form = ""
        except ParamsError as exc:
            self.analytic = None
            self.why_no_closed_form = str(exc)
        if self.analytic is not None:
            g = self.analytic.geometry
            self.centre = np.array([0.0, 0.0, g.d1])
            self.reach = g.a2 + g.a3 + g.d5
        else:
            self.centre = np.zeros(3)
            self.reach = arm.params.reach
        self.centre_xyz = tuple(self.centre.tolist())  # the same, as floats for math.dist


_CONTEXTS: weakref.WeakKeyDictionary[Arm, _Context] = weakref.WeakKeyDictionary()


def _context(arm: Arm) -> _Context:
    ctx = _CONTEXTS.get(arm)
    if ctx is None:
        ctx = _CONTEXTS[arm] = _Context(arm)
    return ctx


def closed_form_solver(arm: Arm) -> AnalyticIK | None:
    """The (cached) :class:`AnalyticIK` of ``arm``, or None if its DH table is not the paper's."""
    return _context(arm).analytic


# ------------------------------------------------------------------------------------------
# Input parsing
# ------------------------------------------------------------------------------------------


def _finite(x: np.ndarray, name: str) -> None:
    if not np.isfinite(x).all():
        raise IKInputError(name, f"must be finite, got {np.array2string(x, precision=6)}")


def _pose_defects_py(T: np.ndarray) -> tuple[float, float, float]:
    """How far a 4x4 matrix (array, or nested lists) is from a homogeneous transform.

    Returns (0 if every entry is finite else NaN, sum of |last row - (0, 0, 0, 1)|, largest
    deviation of the rotation columns from orthonormal and right-handed: x . x = 1, x . y = 0,
    x cross y = z, ...). Written on scalars so that numba can compile it.
    """
    (r00, r01, r02, px), (r10, r11, r12, py), (r20, r21, r22, pz), (l0, l1, l2, l3) = T
    probe = (r00 + r01 + r02 + px + r10 + r11 + r12 + py + r20 + r21 + r22 + pz + l0 + l1 + l2 + l3) * 0.0
    last_dev = abs(l0) + abs(l1) + abs(l2) + abs(l3 - 1.0)
    dev = max(
        abs(r00 * r00 + r10 * r10 + r20 * r20 - 1.0),
        abs(r01 * r01 + r11 * r11 + r21 * r21 - 1.0),
        abs(r02 * r02 + r12 * r12 + r22 * r22 - 1.0),
        abs(r00 * r01 + r10 * r11 + r20 * r21),
        abs(r00 * r02 + r10 * r12 + r20 * r22),
        abs(r01 * r02 + r11 * r12 + r21 * r22),
        abs(r10 * r21 - r20 * r11 - r02),
        abs(r20 * r01 - r00 * r21 - r12),
        abs(r00 * r11 - r10 * r01 - r22),
    )
    return probe, last_dev, dev


def _parse_pose(target: object, name: str = "target") -> tuple[np.ndarray, np.ndarray]:
    """A 4x4 homogeneous matrix or pin.SE3 -> (p (3,), R (3, 3)), checked."""
    if isinstance(target, pin.SE3):
        T = target.homogeneous
    else:
        try:
            T = np.asarray(target, dtype=float)
        except (TypeError, ValueError) as exc:
            raise IKInputError(name, f"expected a 4x4 matrix, a pin.SE3 or 3 numbers, got {target!r}") from exc
        if T.shape != (4, 4):
            raise IKInputError(name, f"expected a 4x4 homogeneous matrix or a pin.SE3, got shape {T.shape}")
    probe, last_dev, dev = _pose_defects(T)
    if probe != 0.0:
        _finite(T, name)  # NaN or inf somewhere: name it
    if last_dev > 1e-9:
        raise IKInputError(name, f"last row must be (0, 0, 0, 1), got {T[3].tolist()}")
    if dev > 1e-6:
        raise IKInputError(name, f"rotation part is not a proper rotation matrix (deviation {dev:.2e})")
    return T[:3, 3].copy(), T[:3, :3].copy()


def _parse_position(target: object) -> np.ndarray:
    if isinstance(target, pin.SE3) or np.shape(target) == (4, 4):
        return _parse_pose(target)[0]
    try:
        p = np.asarray(target, dtype=float)
    except (TypeError, ValueError) as exc:
        raise IKInputError("target", f"expected 3 numbers (m), got {target!r}") from exc
    if p.shape != (3,):
        raise IKInputError("target", f"expected a position (3,), a 4x4 matrix or a pin.SE3, got shape {p.shape}")
    _finite(p, "target")
    return p


def _parse_axis(approach: object) -> np.ndarray:
    try:
        a = np.asarray(approach, dtype=float)
    except (TypeError, ValueError) as exc:
        raise IKInputError("approach", f"expected 3 numbers, got {approach!r}") from exc
    if a.shape != (3,):
        raise IKInputError("approach", f"expected 3 numbers, got shape {a.shape}")
    _finite(a, "approach")
    n = float(np.linalg.norm(a))
    if n == 0.0:
        raise IKInputError("approach", "is the zero vector; give a unit direction")
    if abs(n - 1.0) > 1e-6:
        raise IKInputError("approach", f"must be a unit vector, its norm is {n:.9g}")
    return a


def _reference(arm: Arm, q0: object) -> np.ndarray:
    """``q0`` checked as by :meth:`Arm.check_q` (field ``q0``), with a quick pass for a finite float array."""
    if type(q0) is np.ndarray and q0.dtype == np.float64 and q0.shape == (arm.nq,) and math.isfinite(q0.dot(q0)):
        return q0
    return arm.check_q(q0, field="q0")


def _clip(ctx: _Context, q: np.ndarray) -> np.ndarray:
    """A copy of ``q`` (rad) clipped into the joint limits."""
    return np.minimum(np.maximum(q, ctx.lower), ctx.upper)


def _positive(value: float, name: str) -> float:
    v = float(value)
    if not (v > 0.0 and math.isfinite(v)):
        raise IKInputError(name, f"must be a positive finite number, got {value!r}")
    return v


# ------------------------------------------------------------------------------------------
# The damped-least-squares loop
# ------------------------------------------------------------------------------------------


@dataclass
class _Task:
    kind: int  # 0 position, 1 axis, 2 pose
    p: np.ndarray  # (3,) m
    R: np.ndarray | None  # (3, 3) for pose
    z: np.ndarray | None  # (3,) for axis
    w: float  # orientation weight (m/rad)
    tol_p: float
    tol_o: float


def _errors(ctx: _Context, q: np.ndarray, task: _Task) -> tuple[float, float, float]:
    """(position error m, orientation error rad, weighted cost 0.5 |e_w|^2) at q."""
    _fk(ctx.model, ctx.data, q)
    M = _update(ctx.model, ctx.data, ctx.fid)
    ep = task.p - M.translation
    pe = math.sqrt(ep.dot(ep))
    if task.kind == 0:
        return pe, 0.0, 0.5 * pe * pe
    if task.kind == 2:
        eo = _log3(task.R @ M.rotation.T)
        oe = math.sqrt(eo.dot(eo))
        return pe, oe, 0.5 * (pe * pe + (task.w * oe) ** 2)
    c = task.z - M.rotation[:, 2]
    chord = math.sqrt(c.dot(c))
    oe = 2.0 * math.asin(min(1.0, 0.5 * chord))
    return pe, oe, 0.5 * (pe * pe + (task.w * chord) ** 2)


def _run(
    ctx: _Context, q: np.ndarray, task: _Task, max_iterations: int
) -> tuple[np.ndarray, int, bool, float, float, float]:
    """One DLS run from ``q`` (within limits). Returns (q, iterations, converged, pe, oe, cost)."""
    if _lm_iteration is not None:
        return _run_compiled(ctx, q, task, max_iterations)
    return _run_numpy(ctx, q, task, max_iterations)


def _start_kinematics(ctx: _Context, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``LOCAL_WORLD_ALIGNED`` Jacobian (6, n) and 4x4 pose (m) of ``tool0`` at a run's first ``q``.

    Remembered for the last start, as runs often start from the same seed (the default one,
    a caller's fixed ``q0``). The arrays are Pinocchio's copies; nobody writes into them.
    """
    key = q.tobytes()
    if key != ctx.start_key:
        J6 = _jac(ctx.model, ctx.data, q, ctx.fid, _LWA)
        ctx.start_kinematics = (J6, _update(ctx.model, ctx.data, ctx.fid).homogeneous)
        ctx.start_key = key
    return ctx.start_kinematics


def _run_compiled(
    ctx: _Context, q: np.ndarray, task: _Task, max_iterations: int
) -> tuple[np.ndarray, int, bool, float, float, float]:
    """:func:`_run_numpy` with everything but Pinocchio's kinematics in one compiled kernel.

    Each pass is one Pinocchio evaluation (Jacobian and tool pose at ``q``) and one call of
    :func:`_lm_iteration_py`, which judges the evaluation and writes the next iterate into ``q``.
    """
    model, data, fid = ctx.model, ctx.data, ctx.fid
    spec = _task_spec(ctx, task, max_iterations)
    st = _run_state(q.shape[0])
    kernel = _lm_iteration
    flag = kernel(*_start_kinematics(ctx, q), spec, q, st)
    while not flag:
        J6 = _jac(model, data, q, fid, _LWA)  # also runs the forward kinematics
        flag = kernel(J6, _update(model, data, fid).homogeneous, spec, q, st)
    n = q.shape[0]
    if flag == 2:  # q itself converged
        return q, int(st[_S_IT]), True, st[_S_PE], st[_S_OE], st[_S_COST]
    best_q = st[_S_BEST : _S_BEST + n].copy()
    return best_q, int(st[_S_IT]), False, st[_S_BEST_PE], st[_S_BEST_OE], st[_S_BEST_COST]


#: Layout of the per-run task vector of :func:`_lm_iteration_py` (constants of one run).
_T_KIND, _T_W, _T_TOLP, _T_TOLO, _T_MAXIT, _T_PT, _T_RT, _T_ZT, _T_LIM = 0, 1, 2, 3, 4, 5, 8, 17, 20
#: Layout of its state vector: scalars, then the best iterate q (n), its residual e (6) and J (6 x n).
_S_IT, _S_MU, _S_STALL, _S_PE, _S_OE, _S_COST = 0, 1, 2, 3, 4, 5
_S_BEST_COST, _S_BEST_PE, _S_BEST_OE, _S_BEST = 6, 7, 8, 9


def _spec_template(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """A task vector for :func:`_task_spec` with only the joint limits (rad) filled in."""
    spec = np.zeros(_T_LIM + 2 * lower.shape[0])
    spec[_T_LIM:] = np.concatenate((lower, upper))
    return spec


def _task_spec(ctx: _Context, task: _Task, max_iterations: int) -> np.ndarray:
    """The task as one float vector: kind, weight (m/rad), tolerances (m, rad), budget, p*, R*, z*, limits."""
    spec = ctx.spec_template.copy()
    spec[:_T_PT] = (task.kind, task.w, task.tol_p, task.tol_o, max_iterations)
    spec[_T_PT:_T_RT] = task.p
    if task.R is not None:
        spec[_T_RT:_T_ZT] = task.R.ravel()
    if task.z is not None:
        spec[_T_ZT:_T_LIM] = task.z
    return spec


def _run_state(n: int) -> np.ndarray:
    """A fresh state vector for :func:`_lm_iteration_py`: no best iterate yet (cost inf), mu = 1."""
    template = _STATE_TEMPLATES.get(n)
    if template is None:
        template = np.zeros(_S_BEST + 7 * n + 6)
        template[_S_MU] = 1.0
        template[_S_BEST_COST] = template[_S_BEST_PE] = template[_S_BEST_OE] = math.inf
        _STATE_TEMPLATES[n] = template
    return template.copy()


_STATE_TEMPLATES: dict[int, np.ndarray] = {}


def _lm_iteration_py(J6: np.ndarray, M: np.ndarray, spec: np.ndarray, q: np.ndarray, st: np.ndarray) -> int:
    """Judge the evaluation at ``q`` and write the next Levenberg-Marquardt iterate into ``q``.

    ``M`` is the 4x4 tool pose at q, ``J6`` its ``LOCAL_WORLD_ALIGNED`` Jacobian; ``spec`` is
    :func:`_task_spec`, ``st`` :func:`_run_state` (updated: errors at q, best iterate, damping
    multiplier mu, stall count, iterations). A cost below the best one is accepted (mu lowered,
    the step taken from q); otherwise the step is retried from the best iterate with ten times
    the damping, without a new evaluation there. Returns 0 to go on (evaluate the new q), 2 when
    q is within tolerance, 3 when the run ends without convergence (the answer is the best
    iterate). Same steps, residuals and Jacobians as :func:`_run_numpy`.
    """
    n = q.shape[0]
    kind = int(spec[_T_KIND])
    w = spec[_T_W]
    m = 3 if kind == 0 else 6
    e = np.empty(m)
    J = np.empty((m, n))
    for i in range(3):
        e[i] = spec[_T_PT + i] - M[i, 3]
        for j in range(n):
            J[i, j] = J6[i, j]
    pe = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    oe = 0.0
    if kind == 2:
        Re = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                Re[i, j] = (
                    spec[_T_RT + 3 * i] * M[j, 0]
                    + spec[_T_RT + 3 * i + 1] * M[j, 1]
                    + spec[_T_RT + 3 * i + 2] * M[j, 2]
                )
        wv = np.empty(3)
        Jl = np.empty((3, 3))
        oe = _log3_jlog3(Re, wv, Jl)
        for i in range(3):
            e[3 + i] = w * wv[i]
            for j in range(n):
                J[3 + i, j] = w * (Jl[i, 0] * J6[3, j] + Jl[i, 1] * J6[4, j] + Jl[i, 2] * J6[5, j])
    elif kind == 1:
        z0, z1, z2 = M[0, 2], M[1, 2], M[2, 2]
        c0, c1, c2 = spec[_T_ZT] - z0, spec[_T_ZT + 1] - z1, spec[_T_ZT + 2] - z2
        chord = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        oe = 2.0 * math.asin(min(1.0, 0.5 * chord))
        e[3], e[4], e[5] = w * c0, w * c1, w * c2
        for j in range(n):
            a0, a1, a2 = J6[3, j], J6[4, j], J6[5, j]
            # dz/dq_j = Jw_j x z
            J[3, j] = w * (a1 * z2 - a2 * z1)
            J[4, j] = w * (a2 * z0 - a0 * z2)
            J[5, j] = w * (a0 * z1 - a1 * z0)
    cost = 0.0
    for i in range(m):
        cost += e[i] * e[i]
    cost *= 0.5
    st[_S_PE], st[_S_OE], st[_S_COST] = pe, oe, cost
    if pe <= spec[_T_TOLP] and oe <= spec[_T_TOLO]:
        return 2
    lo = spec[_T_LIM : _T_LIM + n]
    hi = spec[_T_LIM + n : _T_LIM + 2 * n]
    best_q = st[_S_BEST : _S_BEST + n]
    best_e = st[_S_BEST + n : _S_BEST + n + m]
    best_J = st[_S_BEST + n + 6 : _S_BEST + n + 6 + m * n].reshape((m, n))
    best_cost = st[_S_BEST_COST]
    last = st[_S_IT] >= spec[_T_MAXIT]
    if cost >= best_cost:  # the last step made things worse: retry it from the best, damped harder
        st[_S_STALL] += 1.0
        if st[_S_STALL] >= _STALL or last:
            return 3
        st[_S_MU] *= 10.0
        st[_S_IT] += 1.0
        if _lm_step(best_J, best_e, (_DAMP_GAIN * best_cost + _DAMP_MIN) * st[_S_MU], best_q, lo, hi, q):
            return 3
        return 0
    st[_S_STALL] = st[_S_STALL] + 1.0 if cost > best_cost * (1.0 - 1e-6) else 0.0
    for i in range(n):
        best_q[i] = q[i]
    for i in range(m):
        best_e[i] = e[i]
        for j in range(n):
            best_J[i, j] = J[i, j]
    st[_S_BEST_COST], st[_S_BEST_PE], st[_S_BEST_OE] = cost, pe, oe
    st[_S_MU] = max(1.0, 0.1 * st[_S_MU])
    if last or st[_S_STALL] >= _STALL:
        return 3
    st[_S_IT] += 1.0
    if _lm_step(J, e, (_DAMP_GAIN * cost + _DAMP_MIN) * st[_S_MU], best_q, lo, hi, q):
        return 3  # every joint blocked at a limit
    return 0


def _residual_numpy(ctx: _Context, q: np.ndarray, task: _Task) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """(e, J, position error m, orientation error rad, cost) at q, in numpy and Pinocchio."""
    J6 = _jac(ctx.model, ctx.data, q, ctx.fid, _LWA)  # also runs the forward kinematics
    M = _update(ctx.model, ctx.data, ctx.fid)
    w = task.w
    ep = task.p - M.translation
    pe = math.sqrt(ep.dot(ep))
    if task.kind == 0:
        return ep, J6[:3], pe, 0.0, 0.5 * pe * pe
    if task.kind == 2:
        Re = task.R @ M.rotation.T
        eo = _log3(Re)
        oe = math.sqrt(eo.dot(eo))
        e = np.concatenate((ep, w * eo))
        J = np.vstack((J6[:3], (w * _jlog3(Re)) @ J6[3:]))
        return e, J, pe, oe, 0.5 * e.dot(e)
    z = M.rotation[:, 2]
    c = task.z - z
    chord = math.sqrt(c.dot(c))
    oe = 2.0 * math.asin(min(1.0, 0.5 * chord))
    e = np.concatenate((ep, w * c))
    Jw = J6[3:]
    # dz/dq = Jw x z = -[z]x Jw
    Jz = np.vstack((z[1] * Jw[2] - z[2] * Jw[1], z[2] * Jw[0] - z[0] * Jw[2], z[0] * Jw[1] - z[1] * Jw[0]))
    J = np.vstack((J6[:3], (-w) * Jz))
    return e, J, pe, oe, 0.5 * e.dot(e)


def _run_numpy(
    ctx: _Context, q: np.ndarray, task: _Task, max_iterations: int
) -> tuple[np.ndarray, int, bool, float, float, float]:
    """One DLS run in numpy and Pinocchio's log3/Jlog3 (used without numba).

    Levenberg-Marquardt with a damping multiplier mu: a step that does not lower the cost is
    retried from the best iterate (whose residual and Jacobian are kept) with ten times the
    damping; an accepted one lowers mu again. Returns (q, iterations, converged, pe, oe, cost).
    """
    lo, hi = ctx.lower, ctx.upper
    tol_p, tol_o = task.tol_p, task.tol_o
    best_q, best_e, best_J = q, None, None
    best_cost, best_pe, best_oe = math.inf, math.inf, math.inf
    mu = 1.0
    stall = 0
    it = 0
    while True:
        e, J, pe, oe, cost = _residual_numpy(ctx, q, task)
        if pe <= tol_p and oe <= tol_o:
            return q, it, True, pe, oe, cost
        last = it >= max_iterations
        if cost >= best_cost:  # the last step made things worse: retry it from the best, damped harder
            stall += 1
            if stall >= _STALL or last:
                return best_q, it, False, best_pe, best_oe, best_cost
            mu *= 10.0
            it += 1
            q = np.empty(q.shape[0])
            if _lm_step(best_J, best_e, (_DAMP_GAIN * best_cost + _DAMP_MIN) * mu, best_q, lo, hi, q):
                return best_q, it, False, best_pe, best_oe, best_cost
            continue
        stall = stall + 1 if cost > best_cost * (1.0 - 1e-6) else 0
        best_q, best_e, best_J, best_cost, best_pe, best_oe = q, e, J, cost, pe, oe
        mu = max(1.0, 0.1 * mu)
        if last or stall >= _STALL:
            return q, it, False, pe, oe, cost
        it += 1
        q = np.empty(q.shape[0])
        if _lm_step(J, e, (_DAMP_GAIN * cost + _DAMP_MIN) * mu, best_q, lo, hi, q):
            return best_q, it, False, pe, oe, cost  # every joint blocked at a limit


def _lm_step_py(
    J: np.ndarray, e: np.ndarray, lam: float, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, out: np.ndarray
) -> bool:
    """One projected Levenberg-Marquardt step into ``out``: dq = (J^T J + lam I)^-1 J^T e.

    Joints at a limit that the step pushes outwards are frozen and the step re-solved for the
    others; the result is clipped into [lo, hi]. Returns True when every joint is frozen.
    Written on scalars so that numba can compile it (see :data:`arm5_pin.ik.analytic.ACCELERATED`).
    """
    n = q.shape[0]
    m = J.shape[0]
    H = np.empty((n, n))
    g = np.empty(n)
    for i in range(n):
        acc = 0.0
        for k in range(m):
            acc += J[k, i] * e[k]
        g[i] = acc
        for j in range(i + 1):
            acc = 0.0
            for k in range(m):
                acc += J[k, i] * J[k, j]
            H[i, j] = acc
            H[j, i] = acc
    free = np.ones(n, dtype=np.bool_)
    dq = np.zeros(n)
    for _ in range(n + 1):
        # Cholesky solve of the free block (H + lam I is symmetric positive definite)
        idx = np.empty(n, dtype=np.int64)
        nf = 0
        for i in range(n):
            if free[i]:
                idx[nf] = i
                nf += 1
        if nf == 0:
            return True
        L = np.zeros((nf, nf))
        for a in range(nf):
            for b in range(a + 1):
                acc = H[idx[a], idx[b]] + (lam if a == b else 0.0)
                for c in range(b):
                    acc -= L[a, c] * L[b, c]
                if a == b:
                    L[a, a] = math.sqrt(acc if acc > 1e-300 else 1e-300)
                else:
                    L[a, b] = acc / L[b, b]
        y = np.empty(nf)
        for a in range(nf):
            acc = g[idx[a]]
            for c in range(a):
                acc -= L[a, c] * y[c]
            y[a] = acc / L[a, a]
        x = np.empty(nf)
        for a in range(nf - 1, -1, -1):
            acc = y[a]
            for c in range(a + 1, nf):
                acc -= L[c, a] * x[c]
            x[a] = acc / L[a, a]
        for i in range(n):
            dq[i] = 0.0
        for a in range(nf):
            dq[idx[a]] = x[a]
        changed = False
        for i in range(n):
            if free[i] and ((q[i] <= lo[i] + 1e-12 and dq[i] < 0.0) or (q[i] >= hi[i] - 1e-12 and dq[i] > 0.0)):
                free[i] = False
                changed = True
        if not changed:
            break
    for i in range(n):
        v = q[i] + dq[i]
        out[i] = lo[i] if v < lo[i] else (hi[i] if v > hi[i] else v)
    return False


def _log3_jlog3(R: np.ndarray, w_out: np.ndarray, J_out: np.ndarray) -> float:
    """log3 of a rotation into ``w_out`` (rad) and its Jacobian Jlog3 (Pinocchio's) into ``J_out``.

    Jlog3 = I + 1/2 [w]x + (1/theta^2 - (1 + cos theta) / (2 theta sin theta)) [w]x^2. Returns theta.
    """
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = 1.0 if c > 1.0 else (-1.0 if c < -1.0 else c)
    v0 = R[2, 1] - R[1, 2]
    v1 = R[0, 2] - R[2, 0]
    v2 = R[1, 0] - R[0, 1]
    s2 = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)  # 2 sin(theta)
    theta = math.atan2(0.5 * s2, c)
    if theta < 1e-5:
        f = 0.5 * (1.0 + theta * theta / 6.0)
        w_out[0], w_out[1], w_out[2] = f * v0, f * v1, f * v2
    elif math.pi - theta < 1e-4:
        # near pi: the axis from the diagonal, its sign from the antisymmetric part
        k = 0
        if R[1, 1] > R[k, k]:
            k = 1
        if R[2, 2] > R[k, k]:
            k = 2
        a = np.empty(3)
        a[k] = math.sqrt(max((R[k, k] - c) / (1.0 - c), 0.0))
        for j in range(3):
            if j != k:
                a[j] = (R[j, k] + R[k, j]) / (2.0 * (1.0 - c) * a[k])
        if a[0] * v0 + a[1] * v1 + a[2] * v2 < 0.0:
            a = -a
        n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        w_out[0], w_out[1], w_out[2] = theta * a[0] / n, theta * a[1] / n, theta * a[2] / n
    else:
        f = theta / s2
        w_out[0], w_out[1], w_out[2] = f * v0, f * v1, f * v2
    x, y, z = w_out[0], w_out[1], w_out[2]
    if theta < 1e-5:
        b = 1.0 / 12.0 + theta * theta / 720.0
    else:
        b = 1.0 / (theta * theta) - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    # I + 1/2 [w]x + b [w]x^2, with [w]x^2 = w w^T - |w|^2 I
    t2 = x * x + y * y + z * z
    J_out[0, 0] = 1.0 + b * (x * x - t2)
    J_out[1, 1] = 1.0 + b * (y * y - t2)
    J_out[2, 2] = 1.0 + b * (z * z - t2)
    J_out[0, 1] = -0.5 * z + b * x * y
    J_out[1, 0] = 0.5 * z + b * x * y
    J_out[0, 2] = 0.5 * y + b * x * z
    J_out[2, 0] = -0.5 * y + b * x * z
    J_out[1, 2] = -0.5 * x + b * y * z
    J_out[2, 1] = 0.5 * x + b * y * z
    return theta


def _lm_step_np(
    J: np.ndarray, e: np.ndarray, lam: float, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, out: np.ndarray
) -> bool:
    """:func:`_lm_step_py` with numpy's solver (used without numba, where loops in Python are slow)."""
    H = J.T @ J
    g = J.T @ e
    free = np.ones(q.shape[0], dtype=bool)
    dq = np.zeros(q.shape[0])
    for _ in range(q.shape[0] + 1):
        if not free.any():
            return True
        dq[:] = 0.0
        dq[free] = np.linalg.solve(H[np.ix_(free, free)] + lam * np.eye(int(free.sum())), g[free])
        push = free & (((q <= lo + 1e-12) & (dq < 0.0)) | ((q >= hi - 1e-12) & (dq > 0.0)))
        if not push.any():
            break
        free &= ~push
    np.clip(q + dq, lo, hi, out=out)
    return False


try:
    import numba as _numba

    _lm_step = _numba.njit(cache=True, nogil=True)(_lm_step_py)
    _log3_jlog3 = _numba.njit(cache=True, nogil=True)(_log3_jlog3)
    _lm_iteration = _numba.njit(cache=True, nogil=True)(_lm_iteration_py)
    _pose_defects = _numba.njit(cache=True, nogil=True)(_pose_defects_py)
except ImportError:  # pragma: no cover - exercised only without numba
    _lm_step = _lm_step_np
    _lm_iteration = None

    def _pose_defects(T: np.ndarray) -> tuple[float, float, float]:
        """:func:`_pose_defects_py` on Python floats (indexing numpy scalars one by one is slow)."""
        return _pose_defects_py(T.tolist())


# ------------------------------------------------------------------------------------------
# Public API
# ------------------------------------------------------------------------------------------


def _closed_form_seeds(ctx: _Context, task: _Task, ref: np.ndarray, within: bool = True) -> np.ndarray:
    """Closed-form solutions for the task (nearest to ``ref`` first); (0, 5) without a closed form."""
    an = ctx.analytic
    if an is None:
        return np.empty((0, 5))
    if task.kind == 2:
        return an.solve(task.p, task.R[:, 2], task.R[:, 0], q_ref=ref, within_limits=within)
    if task.kind == 1:
        return an.solve(task.p, task.z, None, q_ref=ref, within_limits=within)
    # position: choose the approach elevation theta_234, starting from the reference's
    px, py = task.p[0], task.p[1]
    yaw = math.atan2(py, px) if math.hypot(px, py) > 1e-12 else ref[0]
    t0 = float(ref[1] + ref[2] + ref[3])
    c1, s1 = math.cos(yaw), math.sin(yaw)
    for dt in _ELEVATION_STEPS:
        t = t0 + dt
        a = np.array([c1 * math.sin(t), s1 * math.sin(t), -math.cos(t)])
        sols = an.solve(task.p, a, None, q_ref=ref, within_limits=within)
        if len(sols):
            return sols
    return np.empty((0, 5))


def solve_ik(
    arm: Arm,
    target: object,
    mode: Mode = "pose",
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
) -> IKResult:
    """Inverse kinematics of ``tool0``.

    Args:
        arm: The arm (any DH table; the closed form is used only for the paper's structure).
        target: ``pose``: a 4x4 homogeneous matrix or ``pin.SE3`` in ``base_link`` (m).
            ``position+axis``: the same (its z column is the approach), or a position with
            ``approach``. ``position``: 3 numbers (m), or a pose whose position is used.
        mode: ``"position"``, ``"position+axis"`` or ``"pose"``.
        q0: Starting/reference configuration (rad), 5 values. Solutions nearest to it are
            preferred. Default: a fixed generic configuration (never q = 0, which is singular).
        approach: Unit approach axis for ``position+axis`` (overrides the target's z column).
        roll: Roll about the approach (rad; see :func:`arm5_pin.ik.analytic.roll_reference`), for
            ``position+axis`` only: the task becomes the full pose it defines.
        tol_position: Position tolerance (m). tol_orientation: orientation tolerance (rad).
        orientation_weight: Weight w of orientation against position (m/rad) in the residual.
        max_iterations: Iteration budget of each run. max_restarts: further runs when one stalls.
        seed: Seed of the random restart configurations (same seed, same answer).
        closed_form: Use the closed-form solutions as seeds (and the exact answer when they
            are): None = when the geometry allows, False = never (pure DLS from ``q0``).

    Returns:
        :class:`IKResult`; never raises for an unreachable target.

    Raises:
        IKInputError: Unknown mode, non-finite or malformed target, zero or non-unit approach,
            bad tolerances (the field is named).
        ConfigurationError: ``q0`` of the wrong length or not finite.
    """
    if mode not in MODES:
        raise IKInputError("mode", f"expected one of {', '.join(MODES)}, got {mode!r}")
    ctx = _CONTEXTS.get(arm) or _context(arm)
    tol_p = tol_position if tol_position == 1e-6 else _positive(tol_position, "tol_position")
    tol_o = tol_orientation if tol_orientation == 1e-6 else _positive(tol_orientation, "tol_orientation")
    w = orientation_weight if orientation_weight == 0.1 else _positive(orientation_weight, "orientation_weight")
    if max_iterations < 1 or max_restarts < 0:
        raise IKInputError(
            "max_iterations" if max_iterations < 1 else "max_restarts",
            f"must be >= 1 / >= 0, got {max_iterations} / {max_restarts}",
        )
    if roll is not None:
        if mode != "position+axis":
            raise IKInputError("roll", f"only for mode 'position+axis', not {mode!r}")
        if not math.isfinite(float(roll)):
            raise IKInputError("roll", f"must be finite, got {roll!r}")
    if approach is not None and mode != "position+axis":
        raise IKInputError("approach", f"only for mode 'position+axis', not {mode!r}")

    # -- the task ----------------------------------------------------------------------
    if mode == "pose":
        p, R = _parse_pose(target)
        task = _Task(2, p, R, None, w, tol_p, tol_o)
    elif mode == "position":
        task = _Task(0, _parse_position(target), None, None, w, tol_p, tol_o)
    else:
        if approach is not None:
            p = _parse_position(target)
            a = _parse_axis(approach)
        else:
            if not (isinstance(target, pin.SE3) or np.shape(target) == (4, 4)):
                raise IKInputError("approach", "is required for 'position+axis' when the target is a position")
            p, R = _parse_pose(target)
            a = R[:, 2].copy()
        if roll is not None:
            x = tool_x_from_roll(a, float(roll))
            R = np.column_stack((x, np.cross(a, x), a))
            task = _Task(2, p, R, None, w, tol_p, tol_o)
        else:
            task = _Task(1, p, None, a, w, tol_p, tol_o)
    ref = ctx.default_seed if q0 is None else _reference(arm, q0)
    use_cf = ctx.analytic is not None and closed_form is not False
    if closed_form and ctx.analytic is None:
        raise IKInputError("closed_form", f"no closed form for this arm: {ctx.why_no_closed_form}")

    # -- quick exits: outside the reachable sphere -----------------------------------------
    dist = math.dist(task.p.tolist(), ctx.centre_xyz)
    if dist > ctx.reach + tol_p:
        qb = None
        if ctx.analytic is not None and dist > 0.0:  # stretched towards the target: the closest point
            u = (task.p - ctx.centre) / dist
            sols = ctx.analytic.solve(ctx.centre + ctx.reach * u, u, None, q_ref=ref)
            if len(sols):
                qb = sols[0]
            else:  # the stretched pose is beyond a limit: start from it, clipped
                raw = ctx.analytic.solve(ctx.centre + ctx.reach * u, u, None, q_ref=ref, within_limits=False)
                if len(raw):
                    ref = raw[0]
        if qb is None:  # nearest point within the limits: the better of two short runs
            pos_task = _Task(0, task.p, None, None, w, tol_p, tol_o)
            seeds = (ref, ctx.default_seed)
            runs = [_run(ctx, np.clip(s, ctx.lower, ctx.upper), pos_task, 60) for s in seeds]
            qb = min(runs, key=lambda r: r[5])[0]
        pe, oe, _ = _errors(ctx, qb, task)
        return IKResult(
            qb,
            False,
            IKStatus.UNREACHABLE,
            0,
            0,
            pe,
            oe,
            f"target position is {dist - ctx.reach:.6g} m beyond the arm's reach "
            f"({ctx.reach:.6g} m from {ctx.centre.tolist()}); closest configuration returned",
            mode,
        )

    # -- fast path: the closed form ----------------------------------------------------
    axis_err = math.nan
    cf: np.ndarray = np.empty((0, 5))
    if use_cf:
        if task.kind == 2:
            axis_err = ctx.analytic.axis_error(task.p, task.R[:, 2])
        elif task.kind == 1:
            axis_err = ctx.analytic.axis_error(task.p, task.z)
        else:
            axis_err = 0.0
        cf = _closed_form_seeds(ctx, task, ref)
        if len(cf):
            q = cf[0]
            pe, oe, cost = _errors(ctx, q, task)
            if pe <= tol_p and oe <= tol_o:
                return IKResult(
                    q.copy(),
                    True,
                    IKStatus.CONVERGED,
                    0,
                    0,
                    pe,
                    oe,
                    "converged (closed form)",
                    mode,
                    axis_err,
                )

    # -- damped least squares with restarts ---------------------------------------------
    best: tuple[float, np.ndarray, float, float] | None = None
    total_it = 0
    runs = 0
    for qs in _seeds(ctx, cf, ref, seed, max_restarts, axis_err, task):
        q, it, ok, pe, oe, cost = _run(ctx, qs.copy(), task, max_iterations)
        total_it += it
        runs += 1
        if ok:
            return IKResult(
                q,
                True,
                IKStatus.CONVERGED,
                total_it,
                runs - 1,
                pe,
                oe,
                f"converged in {total_it} iterations" + (f" after {runs - 1} restarts" if runs > 1 else ""),
                mode,
                axis_err,
            )
        # a compromise only replaces an earlier one (nearer q0) if it is clearly better
        if best is None or cost < best[0] * (1.0 - 1e-6) - 1e-15:
            best = (cost, q, pe, oe)
    assert best is not None
    _, q, pe, oe = best
    status, why = _diagnose(ctx, task, q, pe, oe, axis_err, use_cf, ref, max_iterations)
    msg = (
        f"{why}; best answer: position error {pe:.3g} m, orientation error {oe:.3g} rad "
        f"({math.degrees(oe):.3g} deg) after {runs} runs, {total_it} iterations"
    )
    log.debug("solve_ik: %s", msg)
    return IKResult(q, False, status, total_it, runs - 1, pe, oe, msg, mode, axis_err)


def _seeds(
    ctx: _Context, cf: np.ndarray, ref: np.ndarray, seed: int, max_restarts: int, axis_err: float, task: _Task
) -> Iterator[np.ndarray]:
    """Seeds in order: closed-form solutions, ``ref``, then random ones (deterministic)."""
    n = len(cf)
    if n:
        yield from cf
    if task.kind != 0 and not math.isnan(axis_err):
        # the closed form is complete for position+axis and pose: no exact answer exists, so
        # only the best compromise is wanted; seed from each branch (limits clipped) and q0
        if len(cf) == 0:
            for q in _closed_form_seeds(ctx, task, ref, within=False):
                yield _clip(ctx, q)
        if axis_err <= task.tol_o or len(cf) == 0:
            yield _clip(ctx, ref)
        return
    start = _clip(ctx, ref)
    yield start
    n += 1
    units = _restart_units(ctx, seed, max_restarts)
    span = ctx.upper - ctx.lower
    # joints that cannot move the task (the roll, in position mode) keep the reference's value
    Jr = _jac(ctx.model, ctx.data, start, ctx.fid, _LWA)[: 3 if task.kind == 0 else 6]
    idle = np.einsum("ij,ij->j", Jr, Jr) < 1e-24  # column norm < 1e-12
    for u in units[: max(0, max_restarts + 1 - n)]:
        q = ctx.lower + span * u  # = default_rng(seed).uniform(lower, upper), draw after draw
        q[idle] = start[idle]
        yield q


def _restart_units(ctx: _Context, seed: int, count: int) -> np.ndarray:
    """The first ``count`` draws (count, n) in [0, 1) of ``np.random.default_rng(seed)``, cached per arm."""
    units = ctx.restart_units.get(seed) if isinstance(seed, int) else None
    if units is None or len(units) < count:
        units = np.random.default_rng(seed).random((max(count, 20), ctx.lower.shape[0]))
        if isinstance(seed, int):
            if len(ctx.restart_units) >= 64:
                ctx.restart_units.clear()
            ctx.restart_units[seed] = units
    return units


def _diagnose(
    ctx: _Context,
    task: _Task,
    q: np.ndarray,
    pe: float,
    oe: float,
    axis_err: float,
    use_cf: bool,
    ref: np.ndarray,
    max_iterations: int,
) -> tuple[IKStatus, str]:
    """Say why no run converged."""
    if use_cf and task.kind != 0:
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
    pos_task = _Task(0, task.p, None, None, task.w, task.tol_p, task.tol_o)
    pos_ok = pe <= task.tol_p
    if not pos_ok:
        qp, _, pos_ok, _, _, _ = _run(ctx, q.copy(), pos_task, max_iterations)
        if not pos_ok:
            # unconstrained check: is the position reachable if the limits were ignored?
            wide = _Context.__new__(_Context)
            wide.__dict__.update(ctx.__dict__)
            wide.lower = np.full(5, -1e9)
            wide.upper = np.full(5, 1e9)
            wide.spec_template = _spec_template(wide.lower, wide.upper)
            for qs in (q, ctx.default_seed, ctx.lower + 0.25 * (ctx.upper - ctx.lower)):
                _, _, ok_free, _, _, _ = _run(wide, qs.copy(), pos_task, max_iterations)
                if ok_free:
                    return IKStatus.JOINT_LIMITS, "the position is reachable only outside the joint limits"
            return IKStatus.UNREACHABLE, "the tool position is out of reach"
    if task.kind == 0:
        return IKStatus.MAX_ITERATIONS, "no run converged within the iteration budget"
    return (
        IKStatus.ORIENTATION_UNREACHABLE,
        "the position is reachable but not with this orientation (weighted least-squares answer)",
    )


def ik(
    arm: Arm,
    target: object,
    mode: Mode = "pose",
    q0: Sequence[float] | np.ndarray | None = None,
    **kwargs: object,
) -> IKResult:
    """Alias of :func:`solve_ik`."""
    return solve_ik(arm, target, mode, q0, **kwargs)  # type: ignore[arg-type]


__all__ = ["IKInputError", "IKResult", "IKStatus", "MODES", "closed_form_solver", "ik", "roll_of", "solve_ik"]
