"""Closed-form inverse kinematics of the paper's arm (yaw, three parallel pitch joints, roll).

The paper's forward kinematics (the entries m13..m34 of A_5^0) give, with
theta_234 = theta2 + theta3 + theta4:

* approach axis (z of ``tool0``): a = (c1 s234, s1 s234, -c234);
* tool position: p = w + d5 a, where the wrist point w = (c1 r, s1 r, d1 + h) lies on the planar
  two-link arm r = a2 c2 + a3 c23, h = a2 s2 + a3 s23 in the vertical plane at yaw theta1;
* tool x axis: x = c5 u + s5 v with u = (c1 c234, s1 c234, s234) and v = (s1, -c1, 0).

So a target "position + approach" is reachable only if the approach lies in the vertical plane
through the base axis and the tool position. Solving:

1. yaw: theta1 = atan2(py, px) ("front" reach) or that + pi ("back" reach, r < 0); when the
   position is on the base axis the approach's horizontal direction decides;
2. the approach is projected into that plane (the angle it had to turn is reported as the
   *axis error*; 0 for a reachable target); theta_234 = atan2(s234, c234);
3. wrist point and the two-link arm: cos theta3 = (r^2 + h^2 - a2^2 - a3^2) / (2 a2 a3),
   theta3 = +-acos(...) (elbow up/down), theta2 = atan2(h, r) - atan2(a3 s3, a2 + a3 c3),
   theta4 = theta_234 - theta2 - theta3;
4. roll: theta5 = atan2(x . v, x . u) for a wanted tool x axis, otherwise the reference's.

Every angle is brought into its joint range by multiples of 2 pi where possible; solutions
outside the limits are dropped (or flagged, in the batched form). Up to four solutions
(front/back x elbow up/down), ordered by distance to a reference configuration.

With a shoulder offset a1, a wrist offset a4 and a lateral offset d4 of the pitch axes, the
wrist point is r = c1 px + s1 py - d5 s234 - a4 c234 - a1, h = pz - d1 + d5 c234 - a4 s234, and
the arm's plane runs at the distance d4 from the base axis: theta1 = atan2(py, px) +
atan2(d4, +-rho), rho = sqrt(px^2 + py^2 - d4^2).

The closed form applies to every chain with the paper's structure, from DH rows or a URDF
(checked by :func:`arm5_pin.kinematics.structure.paper_structure`, which also gives the joint
signs, theta offsets and the base and tool transforms that map the chain onto the canonical
form); :class:`AnalyticIK` raises :class:`~arm5_pin.exceptions.ParamsError` naming the
structural reason for any other chain, whose IK then goes through the damped-least-squares
solver (:mod:`arm5_pin.ik.solve`) alone.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> ik = AnalyticIK(arm)
    >>> q = np.radians([30.0, 60.0, 40.0, -20.0, 90.0])
    >>> T = arm.fk(q)
    >>> sols = ik.solve(T[:3, 3], T[:3, 2], x_axis=T[:3, 0], q_ref=q)
    >>> bool(np.allclose(sols[0], q))
    True
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .. import _validate
from .._numba import jit
from ..exceptions import ParamsError
from ..kinematics.dh import PaperGeometry
from .result import IKInputError

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import Arm

_TWO_PI = 2.0 * math.pi
#: Angles within this of a joint limit (rad) are clipped onto it rather than rejected (acos near a
#: stretched elbow loses half the digits; 1e-7 rad moves the tool by < 4e-8 m).
LIMIT_TOL = 1e-7
#: Below this (m), a position is treated as lying on the base axis.
AXIS_EPS = 1e-12
#: A lateral offset of the pitch axes below this (m) is taken as zero (a CAD export's rounding; the
#: damped least squares of :func:`~arm5_pin.ik.solve_ik` removes the error it leaves).
LATERAL_EPS = 1e-5
#: Below this (m) from the base axis, the arm's plane is taken from the approach axis where it
#: has a horizontal part (the position's direction is then dominated by rounding).
NEAR_AXIS = 1e-8


def roll_reference(approach: np.ndarray) -> np.ndarray:
    """The direction from which a tool roll is measured, for an approach axis ``a`` (unit).

    It is the unit vector perpendicular to ``a`` in the vertical plane through ``a``, pointing
    upwards: normalize(e_z - (e_z . a) a). For a vertical approach (|a_z| > 1 - 1e-9) that plane
    is undefined and base x projected perpendicular to ``a`` is used instead.
    """
    a = np.asarray(approach, dtype=float)
    ref = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 1.0 - 1e-9 else np.array([1.0, 0.0, 0.0])
    ref = ref - ref.dot(a) * a
    return ref / np.linalg.norm(ref)


def tool_x_from_roll(approach: np.ndarray, roll: float) -> np.ndarray:
    """Tool x axis for ``approach`` (unit) turned by ``roll`` (rad) about it from :func:`roll_reference`."""
    a = np.asarray(approach, dtype=float)
    ref = roll_reference(a)
    return math.cos(roll) * ref + math.sin(roll) * np.cross(a, ref)


def roll_of(rotation: np.ndarray) -> float:
    """The roll (rad, in (-pi, pi]) of a tool rotation about its approach axis, see :func:`roll_reference`."""
    R = np.asarray(rotation, dtype=float)
    a, x = R[:, 2], R[:, 0]
    ref = roll_reference(a)
    return math.atan2(float(np.cross(ref, x).dot(a)), float(ref.dot(x)))


@jit
def _wrap_k(t: float, lo: float, hi: float) -> float:
    """``t`` moved by a multiple of 2 pi into [lo, hi] (clipped within LIMIT_TOL), or NaN."""
    t = t - _TWO_PI * math.floor((t - lo + LIMIT_TOL) / _TWO_PI)
    if t <= hi + LIMIT_TOL:
        return min(max(t, lo), hi)
    return math.nan


@jit
def _free_yaw(x: np.ndarray, c234: float, lo: np.ndarray, hi: np.ndarray, ref: np.ndarray) -> float:
    """theta1 for a position and a vertical approach on the base axis, given the tool x axis.

    Any yaw reaches the position; the roll then follows it: theta5 = theta1 - psi (approach down,
    c234 = 1) or pi + psi - theta1 (up), psi the direction of x. Returns the yaw within joint 1's
    range whose roll is within joint 5's, nearest to ``ref`` (candidates: ``ref``'s own yaw, the
    yaws that put the roll at ``ref``'s, at its limits or at the unconstrained optimum, joint 1's
    limits); ``ref[0]`` if none is.
    """
    psi = math.atan2(x[1], x[0])
    sg = 1.0 if c234 > 0.0 else -1.0
    off = psi if sg > 0.0 else math.pi + psi  # theta1 = off + sg * theta5
    best = ref[0]
    best_d = math.inf
    cands = np.empty(7)
    cands[0] = ref[0]
    cands[1] = off + sg * ref[4]
    cands[2] = off + sg * lo[4]
    cands[3] = off + sg * hi[4]
    cands[4] = lo[0]
    cands[5] = hi[0]
    cands[6] = 0.5 * (ref[0] + off + sg * ref[4])
    for i in range(7):
        t1 = _wrap_k(cands[i], lo[0], hi[0])
        if math.isnan(t1):
            continue
        t5 = _wrap_k(sg * (t1 - off), lo[4], hi[4])
        if math.isnan(t5):
            continue
        d = (t1 - ref[0]) ** 2 + (t5 - ref[4]) ** 2
        if d < best_d:
            best, best_d = t1, d
    return best


@jit
def _single(
    g: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    p: np.ndarray,
    a: np.ndarray,
    x: np.ndarray,
    has_x: bool,
    ref: np.ndarray,
    within: bool,
    out: np.ndarray,
) -> int:
    """The closed form for one target; writes up to 4 rows into ``out``, returns how many.

    Plain Python on scalars: compiled when numba is installed (see :mod:`arm5_pin._numba`).
    """
    d1, a2, a3, d5, a1, a4, lat = g[0], g[1], g[2], g[3], g[4], g[5], g[6]
    px, py, pz = p[0], p[1], p[2]
    ax, ay, az = a[0], a[1], a[2]
    probe = px + py + pz + ax + ay + az + x[0] + x[1] + x[2]
    for m in range(5):
        probe += ref[m]
    if not math.isfinite(probe):
        return -1  # a NaN or an infinity among the inputs
    rh = math.hypot(px, py)
    ah = math.hypot(ax, ay)
    rho = 0.0
    lateral = abs(lat) > LATERAL_EPS
    if lateral:
        # the arm's plane runs at the distance lat from the base axis: p_xy = rho u1 + lat z1 with
        # u1 = (c1, s1), z1 = (s1, -c1), so theta1 = atan2(py, px) + atan2(lat, +-rho)
        if rh < abs(lat) - AXIS_EPS:
            return 0
        rho = math.sqrt(max(rh * rh - lat * lat, 0.0))
        phi = math.atan2(py, px)
    elif rh > NEAR_AXIS or (rh > AXIS_EPS and ah <= AXIS_EPS):
        phi = math.atan2(py, px)
    elif ah > AXIS_EPS:
        # on or near the base axis the position's direction is rounding noise: the arm's plane
        # is the approach's (on the side of the position, when it has one)
        phi = math.atan2(ay, ax)
        if rh > AXIS_EPS and ax * px + ay * py < 0.0:
            phi += math.pi
    elif has_x:  # position and approach on the base axis: the yaw is free, the roll follows it
        phi = _free_yaw(x, -az, lo, hi, ref)
    else:
        phi = ref[0]
    aa = 2.0 * a2 * a3
    bb = a2 * a2 + a3 * a3
    k = 0
    # with a lateral offset the two yaws give two different planes: only the one(s) that hold the
    # approach best are solutions (without it, both yaws share one plane)
    n_min = 0.0
    if lateral:
        n_min = math.inf
        for branch in range(2):
            t = phi + math.atan2(lat, rho if branch == 0 else -rho)
            n_min = min(n_min, abs(math.sin(t) * ax - math.cos(t) * ay))
    for branch in range(2):
        if lateral:
            t1raw = phi + math.atan2(lat, rho if branch == 0 else -rho)
            if abs(math.sin(t1raw) * ax - math.cos(t1raw) * ay) > n_min + 1e-9:
                continue
            if branch == 1 and rho <= AXIS_EPS:
                continue  # both yaws are the same one
        else:
            t1raw = phi + math.pi * branch
        t1 = _wrap_k(t1raw, lo[0], hi[0])
        if math.isnan(t1):
            if within:
                continue
            t1 = t1raw
        c1, s1 = math.cos(t1), math.sin(t1)
        a_r = c1 * ax + s1 * ay
        n = math.hypot(a_r, az)
        if n > 1e-12:
            s234, c234 = a_r / n, -az / n
        else:  # approach perpendicular to the arm's plane: keep the reference's elevation
            tr = ref[1] + ref[2] + ref[3]
            s234, c234 = math.sin(tr), math.cos(tr)
        r = c1 * px + s1 * py - d5 * s234 - a4 * c234 - a1
        h = pz - d1 + d5 * c234 - a4 * s234
        D = (r * r + h * h - bb) / aa
        if D > 1.0:
            if D > 1.0 + 1e-12:
                continue
            D = 1.0
        elif D < -1.0:
            if D < -1.0 - 1e-12:
                continue
            D = -1.0
        t3a = math.acos(D)
        t234 = math.atan2(s234, c234)
        if has_x:
            t5raw = math.atan2(x[0] * s1 - x[1] * c1, (x[0] * c1 + x[1] * s1) * c234 + x[2] * s234)
        else:
            t5raw = ref[4]
        t5 = _wrap_k(t5raw, lo[4], hi[4])
        if math.isnan(t5):
            if within:
                continue
            t5 = t5raw
        base = math.atan2(h, r)
        n_elbow = 2 if t3a > 1e-12 else 1
        for e in range(n_elbow):
            t3raw = t3a if e == 0 else -t3a
            t2raw = base - math.atan2(a3 * math.sin(t3raw), a2 + a3 * math.cos(t3raw))
            t4raw = t234 - t2raw - t3raw
            t2 = _wrap_k(t2raw, lo[1], hi[1])
            t3 = _wrap_k(t3raw, lo[2], hi[2])
            t4 = _wrap_k(t4raw, lo[3], hi[3])
            if math.isnan(t2) or math.isnan(t3) or math.isnan(t4):
                if within:
                    continue
                t2 = t2raw if math.isnan(t2) else t2
                t3 = t3raw if math.isnan(t3) else t3
                t4 = t4raw if math.isnan(t4) else t4
            out[k, 0] = t1
            out[k, 1] = t2
            out[k, 2] = t3
            out[k, 3] = t4
            out[k, 4] = t5
            k += 1
    # insertion sort by squared distance to ref (k <= 4)
    for i in range(1, k):
        j = i
        while j > 0:
            dj = 0.0
            dp = 0.0
            for m in range(5):
                dj += (out[j, m] - ref[m]) ** 2
                dp += (out[j - 1, m] - ref[m]) ** 2
            if dj >= dp:
                break
            for m in range(5):
                tmp = out[j, m]
                out[j, m] = out[j - 1, m]
                out[j - 1, m] = tmp
            j -= 1
    return k


@jit
def _batch(
    g: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    P: np.ndarray,
    A: np.ndarray,
    X: np.ndarray,
    has_x: bool,
    R: np.ndarray,
    out: np.ndarray,
    valid: np.ndarray,
) -> None:
    """:func:`_single` over ``(N, 3)`` targets into ``out`` ``(N, 4, 5)`` and ``valid`` ``(N, 4)``."""
    for i in range(P.shape[0]):
        k = max(_single(g, lo, hi, P[i], A[i], X[i], has_x, R[i], True, out[i]), 0)
        for j in range(4):
            valid[i, j] = j < k
        for j in range(k, 4):
            for m in range(5):
                out[i, j, m] = math.nan


def _arg(value: object, field: str, n: int) -> np.ndarray:
    """``value`` as ``(n,)`` floats (a quick pass for such an array; the kernel checks finiteness)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,):
        return value
    return _validate.vector(value, field, n, error=IKInputError)


def _pose_arg(value: object, field: str) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value
    return _validate.array(value, field, error=IKInputError)


def approach_frame(axis: np.ndarray) -> np.ndarray:
    """Rotation (3x3) of the *approach frame* in the tool frame: its z is the unit ``axis``.

    The identity for ``axis`` = z; otherwise the shortest rotation taking z onto ``axis``
    (about x for -z). :func:`~arm5_pin.ik.solve_ik`'s ``position+axis`` mode points this frame's
    z and measures a roll about it from its x.

    Example:
        >>> approach_frame(np.array([0.0, -1.0, 0.0])) @ np.array([0.0, 0.0, 1.0])
        array([ 0., -1.,  0.])
    """
    e = np.asarray(axis, dtype=float)
    e = e / np.linalg.norm(e)
    z = np.array([0.0, 0.0, 1.0])
    c = float(e @ z)
    if c > 1.0 - 1e-15:
        return np.eye(3)
    if c < -1.0 + 1e-15:
        return np.diag([1.0, -1.0, -1.0])
    w = np.cross(z, e)
    s = float(np.linalg.norm(w))
    k = w / s
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


#: Tolerances (rad, m) within which the tool's approach axis and the tool point count as lying on
#: the roll axis (then ``position+axis`` and ``position`` have a closed form too).
_ON_ROLL_ANGLE = 1e-4
_ON_ROLL_LENGTH = 1e-6


def free_branches(solutions: np.ndarray, checker: object) -> np.ndarray:
    """The rows of ``solutions`` ``(k, n)`` that ``checker`` (``in_collision(Q)``, batched) calls free.

    ``checker=None`` keeps them all. The order (nearest the reference first) is kept.
    """
    if checker is None or len(solutions) == 0:
        return solutions
    if not hasattr(checker, "in_collision"):
        raise IKInputError("checker", f"expected a CollisionChecker, got {type(checker).__name__}")
    hit = np.atleast_1d(np.asarray(checker.in_collision(solutions), dtype=bool))
    return solutions[~hit]


class AnalyticIK:
    """Closed-form IK of an arm with the paper's structure, from a DH table or a URDF.

    The structure (a base yaw, three parallel pitch axes, a roll; any lengths, a shoulder offset
    a1, a lateral offset d4 along the pitch axes, a wrist offset a4, joint signs and theta
    offsets, base and tool transforms) comes from
    :func:`~arm5_pin.kinematics.structure.paper_structure`. Targets are turned into the
    canonical DH frames, solved there and the angles mapped back to the arm's joints
    (q = sign (theta - offset)); for a CAD export whose axes are parallel only up to the
    structure's tolerance the answers are exact up to :attr:`structure`'s residual.

    Poses (:meth:`solve_pose`, or :meth:`solve` with ``x_axis``) have a closed form for every
    such arm. A position with an approach axis (``x_axis=None``) has one when the tool's
    approach axis (the description's ``approach_axis``) lies on the roll axis and the tool point
    on it (:attr:`axis_closed_form`); otherwise the roll moves the tool or turns the approach,
    and :meth:`solve` without ``x_axis`` raises a :class:`~arm5_pin.exceptions.ParamsError`
    naming that reason (:attr:`why_no_axis_closed_form`).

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
        self._Ra = approach_frame(arm.approach_axis)
        self._base = s.base
        self._base_inv = np.linalg.inv(s.base)
        self._tool_inv = np.linalg.inv(s.tool)
        w = s.tool[:3, :3] @ np.asarray(arm.approach_axis, dtype=float)
        t = s.tool[:3, 3]
        on_axis = math.acos(min(1.0, abs(float(w[2])))) <= _ON_ROLL_ANGLE
        self.axis_closed_form: bool = bool(on_axis and math.hypot(t[0], t[1]) <= _ON_ROLL_LENGTH)
        self._sigma = 1.0 if w[2] >= 0.0 else -1.0
        self._tz = float(t[2])
        if self.axis_closed_form:
            self.why_no_axis_closed_form = ""
        elif not on_axis:
            self.why_no_axis_closed_form = (
                f"the tool's approach axis {np.round(arm.approach_axis, 6).tolist()} is "
                f"{math.degrees(math.acos(min(1.0, abs(float(w[2]))))):.4g} deg off the roll axis of "
                f"{arm.joint_names[4]!r}, so the roll turns it: a position and approach have no closed form"
            )
        else:
            self.why_no_axis_closed_form = (
                f"the tool point is {math.hypot(t[0], t[1]):.4g} m off the roll axis of {arm.joint_names[4]!r}, "
                "so the roll moves it: a position and approach have no closed form"
            )
        #: Centre (base frame) and radius (m) of a sphere that holds every tool position.
        c = self._base @ np.array([0.0, 0.0, g.d1, 1.0])
        self.centre = c[:3].copy()
        self.max_reach_bound = (
            abs(s.a1) + abs(s.d4) + g.a2 + g.a3 + math.hypot(s.a4, g.d5) + float(np.linalg.norm(s.tool[:3, 3]))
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
        far as its direction is concerned (the position must still be).

        Raises:
            ParamsError: The approach axis has no closed form on this arm (see the class).
        """
        if self.identity:
            return _plane_error(position, approach, 0.0)
        self._need_axis()
        p, z = self._canonical_axis(np.asarray(position, dtype=float), np.asarray(approach, dtype=float))
        return _plane_error(p, z, self.structure.d4)

    def axis_error_pose(self, position: np.ndarray, R: np.ndarray) -> float:
        """:meth:`axis_error` of the roll axis for a tool pose (position ``position``, rotation ``R``)."""
        if self.identity:
            return _plane_error(position, R[:, 2], 0.0)
        p, z, _ = self._canonical_pose(np.asarray(position, dtype=float), np.asarray(R, dtype=float))
        return _plane_error(p, z, self.structure.d4)

    def elevation_plane(self, position: np.ndarray, ref: np.ndarray) -> tuple[float, float, float]:
        """(cos yaw, sin yaw, elevation theta_234) of the arm's plane through ``position`` on ``ref``'s side.

        The yaw's plane is in front of the base axis or behind it, whichever ``ref`` faces, so
        that ``ref``'s own elevation reproduces its approach (:meth:`approach_at`).
        """
        th = ref if self.identity else self._to_theta(ref)
        p = position if self.identity else self._base_inv[:3, :3] @ position + self._base_inv[:3, 3]
        px, py = float(p[0]), float(p[1])
        rh = math.hypot(px, py)
        lat = float(self.structure.d4) if not self.identity else 0.0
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

    def approach_at(self, c1: float, s1: float, t: float) -> np.ndarray:
        """The tool approach (base frame) at elevation ``t`` (rad) in the plane of yaw (c1, s1)."""
        a = np.array([c1 * math.sin(t), s1 * math.sin(t), -math.cos(t)])
        if self.identity:
            return a
        return self._sigma * (self._base[:3, :3] @ a)

    # -- single target -------------------------------------------------------------------
    def solve(
        self,
        position: np.ndarray,
        approach: np.ndarray,
        x_axis: np.ndarray | None = None,
        q_ref: np.ndarray | None = None,
        within_limits: bool = True,
        checker: object = None,
    ) -> np.ndarray:
        """All joint solutions for a tool position and approach axis (and optionally its x axis).

        Args:
            position: Tool position (m), 3 numbers, in the base frame.
            approach: Unit approach axis (the tool frame's ``approach_axis``, z of ``tool0`` for
                the paper's arm); if it is not in the arm's vertical plane through the position,
                it is first turned into it (see :meth:`axis_error`).
            x_axis: Wanted x axis of the approach frame (:func:`approach_frame`; the tool's x
                for an approach along z). It sets the roll; projected onto the plane
                perpendicular to the approach. ``None``: the roll is taken from ``q_ref``.
            q_ref: Reference configuration (rad): solutions are ordered by Euclidean distance
                to it, and it supplies the free angles (the roll without ``x_axis``, the yaw for
                a position and approach both on the base axis, theta_234 for an approach
                perpendicular to the arm's plane). Default: the middle of the joint ranges.
            within_limits: Drop solutions outside the joint limits (default). With False every
                solution of the geometry is returned, wrapped into the ranges where possible.
            checker: A collision checker (``in_collision(q)``): only the collision-free branches
                are returned (see :func:`free_branches`).

        Returns:
            ``(k, 5)`` array (rad), k in 0..4, nearest to ``q_ref`` first; k = 0 when the target
            is out of reach (or only reachable outside the limits).

        Raises:
            IKInputError: An argument of the wrong length, with complex, NaN or infinite entries.
            ParamsError: ``x_axis=None`` on an arm without a closed form for an approach axis.
        """
        p = _arg(position, "position", 3)
        a = _arg(approach, "approach", 3)
        x = None if x_axis is None else _arg(x_axis, "x_axis", 3)
        ref = self._mid_arr if q_ref is None else _arg(q_ref, "q_ref", 5)
        return free_branches(self.solve_checked(p, a, x, ref, bool(within_limits)), checker)

    def solve_checked(
        self, p: np.ndarray, a: np.ndarray, x: np.ndarray | None, ref: np.ndarray, within: bool
    ) -> np.ndarray:
        """:meth:`solve` of float64 arrays of the right shapes (``(3,)``, ``ref`` ``(5,)``), as the
        IK solver passes them; finiteness is still checked (in the kernel)."""
        if self.identity:
            return self._kernel(p, a, x, ref, within)
        if x is not None:
            if not (np.all(np.isfinite(a)) and np.all(np.isfinite(x))):
                return self._kernel(p, a, x, ref, within)  # names the bad input
            return self.solve_rotation_checked(p, self._tool_rotation(a, x), ref, within)
        self._need_axis()
        pc, zc = self._canonical_axis(p, a)
        return self._to_q_rows(self._kernel(pc, zc, None, self._to_theta(ref), within))

    def solve_rotation_checked(self, p: np.ndarray, R: np.ndarray, ref: np.ndarray, within: bool) -> np.ndarray:
        """The solutions for a full tool pose (position ``p`` (3,), rotation ``R`` (3, 3)), checked arrays."""
        if self.identity:
            return self._kernel(p, R[:, 2], R[:, 0], ref, within)
        pc, zc, xc = self._canonical_pose(p, R)
        return self._to_q_rows(self._kernel(pc, zc, xc, self._to_theta(ref), within))

    def _to_q_rows(self, theta: np.ndarray) -> np.ndarray:
        return self._signs * (theta - self._off) if len(theta) else theta

    def _kernel(self, p: np.ndarray, a: np.ndarray, x: np.ndarray | None, ref: np.ndarray, within: bool) -> np.ndarray:
        out = np.empty((4, 5))
        k = _single(self._garr, self._tlo, self._thi, p, a, a if x is None else x, x is not None, ref, within, out)
        if k < 0:  # the kernel found a NaN or infinity: name it (a NaN stays one through the frames)
            for value, name in ((p, "position"), (a, "approach"), (x, "x_axis"), (ref, "q_ref")):
                if value is not None:
                    _validate.vector(value, name, error=IKInputError)
        return out[:k]

    def solve_pose(
        self, T: np.ndarray, q_ref: np.ndarray | None = None, within_limits: bool = True, checker: object = None
    ) -> np.ndarray:
        """:meth:`solve` for a 4x4 pose of the tool frame; with ``checker`` only the collision-free branches."""
        T = _pose_arg(T, "T")
        if T.shape != (4, 4):
            raise IKInputError("T", f"expected a 4x4 pose, got shape {T.shape}")
        ref = self._mid_arr if q_ref is None else _arg(q_ref, "q_ref", 5)
        within = within_limits is not False
        if self.identity:
            return free_branches(self._kernel(T[:3, 3], T[:3, 2], T[:3, 0], ref, within), checker)
        p, R = np.ascontiguousarray(T[:3, 3]), np.ascontiguousarray(T[:3, :3])
        return free_branches(self.solve_rotation_checked(p, R, ref, within), checker)

    # -- batched -------------------------------------------------------------------------
    def solve_batch(
        self,
        positions: np.ndarray,
        approaches: np.ndarray,
        x_axes: np.ndarray | None = None,
        q_ref: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solve` over many targets at once (one compiled loop over the targets with numba).

        Args:
            positions: ``(..., 3)`` tool positions (m).
            approaches: ``(..., 3)`` unit approach axes.
            x_axes: ``(..., 3)`` wanted x axes of the approach frame, or ``None`` (the roll from
                ``q_ref``).
            q_ref: ``(5,)`` or ``(..., 5)`` reference configuration(s) (rad); default: middle of
                the ranges.

        Returns:
            ``(q, valid)``: ``q`` is ``(..., 4, 5)`` (rad), the four branches of each target ordered
            by distance to ``q_ref`` with the valid ones first; ``valid`` is ``(..., 4)`` bool,
            True where the branch exists and lies within the joint limits. Invalid rows hold NaN.

        Raises:
            IKInputError: Wrong shapes, complex, NaN or infinite entries (the field is named).
            ParamsError: ``x_axes=None`` on an arm without a closed form for an approach axis.
        """
        P = _validate.batch(positions, "positions", 3, error=IKInputError)
        A = _validate.batch(approaches, "approaches", 3, error=IKInputError)
        X = None if x_axes is None else _validate.batch(x_axes, "x_axes", 3, error=IKInputError)
        return self._solve_batch(P, A, X, q_ref)

    def _solve_batch(
        self, P: np.ndarray, A: np.ndarray, x_axes: np.ndarray | None, q_ref: object, Rs: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solve_batch` of checked (finite, real) ``(..., 3)`` arrays (``Rs``: tool rotations)."""
        try:
            shape = np.broadcast_shapes(P.shape[:-1], A.shape[:-1])
        except ValueError:
            raise IKInputError("approaches", f"shape {A.shape} does not match positions {P.shape}") from None
        N = int(np.prod(shape))
        P = np.ascontiguousarray(np.broadcast_to(P, shape + (3,)).reshape(N, 3))
        A = np.ascontiguousarray(np.broadcast_to(A, shape + (3,)).reshape(N, 3))
        X = A if x_axes is None else np.ascontiguousarray(np.broadcast_to(x_axes, shape + (3,)).reshape(N, 3))
        ref = self._mid_arr if q_ref is None else _validate.batch(q_ref, "q_ref", 5, error=IKInputError)
        R = np.ascontiguousarray(np.broadcast_to(ref, shape + (5,)).reshape(N, 5))
        if not self.identity:
            Bi = self._base_inv
            if x_axes is not None:
                if Rs is None:
                    xp = X - np.einsum("ni,ni->n", X, A)[:, None] * A
                    xp /= np.maximum(np.linalg.norm(xp, axis=1), 1e-300)[:, None]
                    Rs = np.stack((xp, np.cross(A, xp), A), axis=-1) @ self._Ra.T
                else:
                    Rs = np.broadcast_to(Rs, shape + (3, 3)).reshape(N, 3, 3)
                T = np.broadcast_to(np.eye(4), (N, 4, 4)).copy()
                T[:, :3, :3], T[:, :3, 3] = Rs, P
                C = Bi @ T @ self._tool_inv
                P, A, X = (np.ascontiguousarray(C[:, :3, k]) for k in (3, 2, 0))
            else:
                self._need_axis()
                A = np.ascontiguousarray(self._sigma * (A @ Bi[:3, :3].T))
                P = np.ascontiguousarray(P @ Bi[:3, :3].T + Bi[:3, 3] - self._tz * A)
                X = A
            R = np.ascontiguousarray(self._to_theta(R))
        out = np.empty((N, 4, 5))
        valid = np.empty((N, 4), dtype=np.bool_)
        _batch(self._garr, self._tlo, self._thi, P, A, X, x_axes is not None, R, out, valid)
        if not self.identity:
            out = self._signs * (out - self._off)
        return out.reshape(shape + (4, 5)), valid.reshape(shape + (4,))

    def solve_pose_batch(self, T: np.ndarray, q_ref: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solve_batch` for ``(..., 4, 4)`` poses of the tool frame."""
        T = _validate.array(T, "T", error=IKInputError)
        if T.ndim < 2 or T.shape[-2:] != (4, 4):
            raise IKInputError("T", f"expected (..., 4, 4) poses, got shape {T.shape}")
        Rs = None if self.identity else T[..., :3, :3].reshape(-1, 3, 3)
        return self._solve_batch(T[..., :3, 3], T[..., :3, 2], T[..., :3, 0], q_ref, Rs)


def _plane_error(position: np.ndarray, approach: np.ndarray, lat: float) -> float:
    """Angle (rad) of ``approach`` out of the nearest plane of the arm through ``position`` (canonical frame)."""
    px, py = position.tolist()[:2] if hasattr(position, "tolist") else (position[0], position[1])
    ax, ay, az = approach.tolist() if hasattr(approach, "tolist") else approach
    rh = math.hypot(px, py)
    if abs(lat) <= LATERAL_EPS:
        if rh <= NEAR_AXIS:  # on (or within rounding of) the base axis: the approach picks the plane
            return 0.0
        c1, s1 = px / rh, py / rh
        return math.atan2(abs(-s1 * ax + c1 * ay), math.hypot(c1 * ax + s1 * ay, az))
    else:
        rho = math.sqrt(max(rh * rh - lat * lat, 0.0))
        phi = math.atan2(py, px)
        yaws = [phi + math.atan2(lat, rho), phi + math.atan2(lat, -rho)]
    best = math.inf
    for t in yaws:
        c1, s1 = math.cos(t), math.sin(t)
        a_n = -s1 * ax + c1 * ay
        best = min(best, math.atan2(abs(a_n), math.hypot(c1 * ax + s1 * ay, az)))
    return best
