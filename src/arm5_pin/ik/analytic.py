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

**What is exact.** Where the chain *is* its canonical form (the paper's arm, DH rows, the
SO-100: the structure's residual below 1e-12 m / rad), the formulas above are the answers. A CAD
export is that form only up to its rounding (axes parallel to ~1e-5 rad, a structure residual of
~1e-6 .. 1e-5): there every branch of the canonical form is a start for a few Gauss-Newton steps
on the real chain (Pinocchio's forward kinematics), and only the refined answers are returned:
each reaches a reachable target to 1e-9 m and 1e-9 rad (:data:`EXACT`); for an approach out of the
arm's plane, the position is met to 1e-9 m and the approach is the nearest the chain has there.
Near a stretched or folded elbow both elbow branches are started, so none is missed.

:meth:`AnalyticIK.seeds` is the seam the damped-least-squares solver uses: the canonical
branches of any task (pose, position + approach, position), unrefined and regardless of the
limits, also for a position and approach on a tool that sits off the roll axis (the roll is
then searched so that the roll axis lies in the arm's plane).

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
import pinocchio as pin

from .. import _validate
from .._deprecation import UNSET, renamed, renamed_value
from .._numba import jit
from .._query import CollisionQuery, as_query, free_rows
from ..exceptions import ParamsError
from ..kinematics.dh import PaperGeometry
from ._kernel import log3_jlog3
from .frames import approach_frame, frames_about, roll_of, roll_reference, tool_x_from_roll
from .result import IKInputError, Mode

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import Arm
    from .targets import Task

_TWO_PI = 2.0 * math.pi
#: Angles within this of a joint limit (rad) are clipped onto it rather than rejected (acos near a
#: stretched elbow loses half the digits; 1e-7 rad moves the tool by < 4e-8 m).
LIMIT_TOL = 1e-7
#: Below this (m), a position is treated as lying on the base axis.
AXIS_EPS = 1e-12
#: A lateral offset of the pitch axes below this (m) is taken as zero (a CAD export's rounding; the
#: refinement on the real chain removes the error it leaves).
LATERAL_EPS = 1e-5
#: Below this (m) from the base axis, the arm's plane is taken from the approach axis where it
#: has a horizontal part (the position's direction is then dominated by rounding).
NEAR_AXIS = 1e-8
#: A structure residual (m, rad) below this: the canonical form is the chain, nothing to refine.
EXACT_STRUCTURE = 1e-12
#: What a refined branch must reach (m, rad) to be returned as an exact solution.
EXACT = 1e-9
#: Gauss-Newton steps on the real chain per branch (each one Pinocchio Jacobian), at most.
REFINE_STEPS = 12
#: Weight of the position rows (per m) against the orientation rows (per rad) when the refinement
#: judges a step (the step itself meets the position first, the orientation as well as it can be).
_POSITION_WEIGHT = 1e6
#: Smallest damping of the refinement's steps, relative to the trace of each system.
_MU_MIN = 1e-18
#: Canonical |theta3| (rad) below which both elbow branches are started on a CAD arm.
_NEAR_STRETCHED = 2e-3
#: Roll angles (about the approach) sampled when the tool sits off the roll axis (see seeds).
_SWEEP = 48
#: Approach elevations tried (rad, relative to the reference's theta_234) in position mode.
ELEVATION_STEPS = (0.0,) + tuple(s * 0.15 * k for k in range(1, 22) for s in (1.0, -1.0))
_STEPS = np.array(ELEVATION_STEPS)
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_EYE3 = np.eye(3)
_ZERO3 = np.zeros(3)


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
    clamp: bool,
    out: np.ndarray,
) -> int:
    """The closed form for one target; writes up to 4 rows into ``out``, returns how many.

    ``within``: only solutions within the joint limits (else every solution, wrapped into the
    ranges where possible). ``clamp``: a wrist point out of the two-link arm's reach is answered
    by the stretched (or folded) elbow towards it (a seed, not a solution) instead of nothing.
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
    # approach best are solutions (without it, both yaws share one plane); as starts for a CAD
    # arm (clamp), both planes within 1e-3 of the best are kept: the rounding can swap them
    n_min = 0.0
    if lateral:
        n_min = math.inf
        for branch in range(2):
            t = phi + math.atan2(lat, rho if branch == 0 else -rho)
            n_min = min(n_min, abs(math.sin(t) * ax - math.cos(t) * ay))
    for branch in range(2):
        if lateral:
            t1raw = phi + math.atan2(lat, rho if branch == 0 else -rho)
            if abs(math.sin(t1raw) * ax - math.cos(t1raw) * ay) > n_min + (1e-3 if clamp else 1e-9):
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
            if D > 1.0 + 1e-12 and not clamp:
                continue
            D = 1.0
        elif D < -1.0:
            if D < -1.0 - 1e-12 and not clamp:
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
    within: bool,
    clamp: bool,
    out: np.ndarray,
    valid: np.ndarray,
) -> None:
    """:func:`_single` over ``(N, 3)`` targets into ``out`` ``(N, 4, 5)`` and ``valid`` ``(N, 4)``."""
    for i in range(P.shape[0]):
        k = max(_single(g, lo, hi, P[i], A[i], X[i], has_x, R[i], within, clamp, out[i]), 0)
        for j in range(4):
            valid[i, j] = j < k
        for j in range(k, 4):
            for m in range(5):
                out[i, j, m] = math.nan


@jit
def _scan_elevations(
    g: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    P: np.ndarray,
    c1: float,
    s1: float,
    tz: float,
    ts: np.ndarray,
    ref: np.ndarray,
    within: bool,
    clamp: bool,
    first: bool,
    out: np.ndarray,
    counts: np.ndarray,
) -> int:
    """:func:`_single` for a position (canonical wrist-side point ``P``) at the approach elevations
    ``ts`` of the plane (c1, s1): rows into ``out`` ``(len(ts), 4, 5)``, their number into
    ``counts``. With ``first``, stops at the first elevation that has rows and returns its index
    (-1 if none); else fills every one and returns -1. Compiled with numba."""
    a = np.empty(3)
    pc = np.empty(3)
    for i in range(ts.shape[0]):
        st, ct = math.sin(ts[i]), math.cos(ts[i])
        a[0], a[1], a[2] = c1 * st, s1 * st, -ct
        for j in range(3):
            pc[j] = P[j] - tz * a[j]
        k = _single(g, lo, hi, pc, a, a, False, ref, within, clamp, out[i])
        counts[i] = max(k, 0)
        if first and k > 0:
            return i
    return -1


@jit
def _task_rows(
    J6: np.ndarray,
    M: np.ndarray,
    p: np.ndarray,
    R: np.ndarray,
    z: np.ndarray,
    e_tool: np.ndarray,
    pose: bool,
    ep: np.ndarray,
    eo: np.ndarray,
    Jp: np.ndarray,
    Jo: np.ndarray,
) -> float:
    """Residual rows of a pose (``pose``: ``R``) or of a position and approach ``z`` (the tool axis
    ``e_tool``) at the tool pose ``M`` with Jacobian ``J6`` (``LOCAL_WORLD_ALIGNED``), written into
    ``ep``, ``eo``, ``Jp``, ``Jo``; returns the orientation error (rad). Compiled with numba."""
    n = J6.shape[1]
    for i in range(3):
        ep[i] = p[i] - M[i, 3]
        for j in range(n):
            Jp[i, j] = J6[i, j]
    if pose:
        Re = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                Re[i, j] = R[i, 0] * M[j, 0] + R[i, 1] * M[j, 1] + R[i, 2] * M[j, 2]
        Jl = np.empty((3, 3))
        theta = log3_jlog3(Re, eo, Jl)
        for i in range(3):
            for j in range(n):
                Jo[i, j] = Jl[i, 0] * J6[3, j] + Jl[i, 1] * J6[4, j] + Jl[i, 2] * J6[5, j]
        return theta
    zc = np.empty(3)
    for i in range(3):
        zc[i] = M[i, 0] * e_tool[0] + M[i, 1] * e_tool[1] + M[i, 2] * e_tool[2]
        eo[i] = z[i] - zc[i]
    for j in range(n):  # dz/dq_j = Jw_j x z
        a0, a1, a2 = J6[3, j], J6[4, j], J6[5, j]
        Jo[0, j] = a1 * zc[2] - a2 * zc[1]
        Jo[1, j] = a2 * zc[0] - a0 * zc[2]
        Jo[2, j] = a0 * zc[1] - a1 * zc[0]
    cx = zc[1] * z[2] - zc[2] * z[1]
    cy = zc[2] * z[0] - zc[0] * z[2]
    cz = zc[0] * z[1] - zc[1] * z[0]
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), zc[0] * z[0] + zc[1] * z[1] + zc[2] * z[2])


@jit
def _solve_sym3(A: np.ndarray, b: np.ndarray, mu: float, x: np.ndarray) -> None:
    """x = (A + mu I)^-1 b for a symmetric positive semi-definite 3x3 ``A`` (Cholesky)."""
    l00 = math.sqrt(max(A[0, 0] + mu, 1e-300))
    l10 = A[1, 0] / l00
    l20 = A[2, 0] / l00
    l11 = math.sqrt(max(A[1, 1] + mu - l10 * l10, 1e-300))
    l21 = (A[2, 1] - l20 * l10) / l11
    l22 = math.sqrt(max(A[2, 2] + mu - l20 * l20 - l21 * l21, 1e-300))
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    x[2] = y2 / l22
    x[1] = (y1 - l21 * x[2]) / l11
    x[0] = (y0 - l10 * x[1] - l20 * x[2]) / l00


@jit
def _prioritized_step(
    Jp: np.ndarray, ep: np.ndarray, Jo: np.ndarray, eo: np.ndarray, mu: float, out: np.ndarray
) -> None:
    """The step that meets the position rows first and the orientation rows in what is left:
    dq1 = Jp^+ ep, dq = dq1 + (Jo N)^+ (eo - Jo dq1), N = I - Jp^+ Jp, the pseudo-inverses damped
    by ``mu`` times the trace of each 3x3 system (Cholesky solves). Written on scalars so that
    numba can compile it."""
    n = Jp.shape[1]
    G = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(n):
                acc += Jp[i, k] * Jp[j, k]
            G[i, j] = acc
    scale = G[0, 0] + G[1, 1] + G[2, 2]
    y = np.empty(3)
    _solve_sym3(G, ep, mu * scale + 1e-300, y)
    dq1 = np.empty(n)
    for k in range(n):
        dq1[k] = Jp[0, k] * y[0] + Jp[1, k] * y[1] + Jp[2, k] * y[2]
    # N = I - Jp^T G^-1 Jp, column by column: N e_k = e_k - Jp^T G^-1 Jp[:, k]
    N = np.empty((n, n))
    col = np.empty(3)
    for k in range(n):
        col[0], col[1], col[2] = Jp[0, k], Jp[1, k], Jp[2, k]
        _solve_sym3(G, col, 1e-14 * scale + 1e-300, y)
        for i in range(n):
            N[i, k] = (1.0 if i == k else 0.0) - (Jp[0, i] * y[0] + Jp[1, i] * y[1] + Jp[2, i] * y[2])
    B = np.empty((3, n))
    for i in range(3):
        for k in range(n):
            acc = 0.0
            for m in range(n):
                acc += Jo[i, m] * N[m, k]
            B[i, k] = acc
    r = np.empty(3)
    for i in range(3):
        acc = eo[i]
        for k in range(n):
            acc -= Jo[i, k] * dq1[k]
        r[i] = acc
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(n):
                acc += B[i, k] * B[j, k]
            G[i, j] = acc
    scale2 = G[0, 0] + G[1, 1] + G[2, 2]
    _solve_sym3(G, r, mu * scale2 + 1e-300, y)
    for k in range(n):
        out[k] = dq1[k] + B[0, k] * y[0] + B[1, k] * y[1] + B[2, k] * y[2]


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


def _dedupe(Q: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """The rows of ``Q`` that differ from every earlier row by more than ``tol`` (rad) in some joint."""
    keep: list[int] = []
    for i in range(len(Q)):
        if not any(np.abs(Q[i] - Q[j]).max() <= tol for j in keep):
            keep.append(i)
    return Q[keep]


class AnalyticIK:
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
        self._model = arm.model
        self._data = arm.model.createData()
        self._fid = arm.frame_id(arm.tool_frame)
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

    def task_axis_error(self, task: Task) -> float:
        """:meth:`axis_error` of an IK task (rad): 0 in position mode, NaN where it is unknown (a
        position and approach on a tool off the roll axis)."""
        if task.mode is Mode.POSE:
            return self.axis_error_pose(task.p, task.R)
        if task.mode is Mode.AXIS:
            return self.axis_error(task.p, task.z) if self.axis_closed_form else math.nan
        return 0.0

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

    def _starts(self, Q: np.ndarray) -> np.ndarray:
        """Refinement starts for canonical branches: near a stretched or folded elbow, both elbows."""
        if self.exact or not len(Q):
            return Q
        th = self._to_theta(Q)
        near = np.abs(np.sin(th[:, 2])) < _NEAR_STRETCHED
        if not near.any():
            return Q
        extra = []
        for t in th[near]:
            base = 0.0 if math.cos(t[2]) > 0.0 else math.pi  # stretched or folded
            delta = max(abs(math.sin(t[2])), _NEAR_STRETCHED)
            for sgn in (1.0, -1.0):
                u = t.copy()
                u[2] = base + sgn * delta
                u[3] = t[1] + t[2] + t[3] - u[1] - u[2]  # the same approach elevation
                extra.append(u)
        return np.vstack((Q[~near], self._to_q_rows(np.array(extra))))

    # -- refinement on the real chain ------------------------------------------------------
    def _evaluate(self, q: np.ndarray, p: np.ndarray, R: np.ndarray | None, z: np.ndarray | None):  # noqa: ANN202
        """(position residual, orientation residual, their Jacobians, orientation error rad) at ``q``."""
        J6 = pin.computeFrameJacobian(self._model, self._data, q, self._fid, _LWA)
        M = pin.updateFramePlacement(self._model, self._data, self._fid).homogeneous
        n = q.shape[0]
        ep, eo, Jp, Jo = np.empty(3), np.empty(3), np.empty((3, n)), np.empty((3, n))
        pose = R is not None
        oe = _task_rows(J6, M, p, R if pose else _EYE3, _ZERO3 if pose else z, self._approach, pose, ep, eo, Jp, Jo)
        return ep, eo, Jp, Jo, oe

    def refine(
        self,
        q: np.ndarray,
        position: np.ndarray,
        rotation: np.ndarray | None = None,
        approach: np.ndarray | None = None,
    ) -> tuple[np.ndarray, float, float]:
        """Gauss-Newton steps on the real chain from ``q`` towards a pose (``rotation``) or a position
        and ``approach`` (the tool's approach axis, then the roll is moved only as far as the
        approach needs it): the position first, the orientation as well as it can be met.

        Returns:
            (q rad, position error m, orientation error rad), the errors measured on the chain.
        """
        q = np.array(q, dtype=float)
        ep, eo, Jp, Jo, oe = self._evaluate(q, position, rotation, approach)
        W = _POSITION_WEIGHT
        cost = W * W * float(ep @ ep) + float(eo @ eo)
        dq = np.empty(q.shape[0])
        mu = _MU_MIN
        for _ in range(REFINE_STEPS):
            if float(ep @ ep) < 1e-26 and oe < 1e-13:
                break
            for _ in range(7):  # Levenberg-Marquardt: a step that raises the cost is damped harder
                _prioritized_step(Jp, ep, Jo, eo, mu, dq)
                qn = q + dq
                r = self._evaluate(qn, position, rotation, approach)
                cn = W * W * float(r[0] @ r[0]) + float(r[1] @ r[1])
                if cn < cost:
                    mu = max(mu * 0.01, _MU_MIN)
                    break
                mu *= 100.0
            else:
                break  # no descent left: the nearest answer
            gain = (cost - cn) / cost
            q, (ep, eo, Jp, Jo, oe), cost = qn, r, cn
            if gain < 1e-3:  # a stationary point with an error left (an orientation out of reach)
                break
        return q, float(np.linalg.norm(ep)), oe

    def _wrap_rows(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows moved by multiples of 2 pi into the limits where they fit (:func:`shift_into`, clipped
        within :data:`LIMIT_TOL`), and which rows are then within the limits."""
        return shift_into(Q, self.lower, self.upper, LIMIT_TOL)

    def _exact(
        self, raw: np.ndarray, p: np.ndarray, R: np.ndarray | None, z: np.ndarray | None, ref: np.ndarray, within: bool
    ) -> np.ndarray:
        """Canonical branches refined on the real chain: the exact ones (or, when none is, those that
        meet the position with the nearest orientation), within the limits if asked, nearest
        ``ref`` first."""
        if not len(raw):
            return raw
        refined, pes, oes = [], [], []
        for q in self._starts(raw):
            qr, pe, oe = self.refine(q, p, R, z)
            refined.append(qr)
            pes.append(pe)
            oes.append(oe)
        Q = np.array(refined)
        pes_a, oes_a = np.array(pes), np.array(oes)
        ok = (pes_a <= EXACT) & (oes_a <= EXACT)
        if not ok.any():  # the orientation cannot be met: the answers that meet the position
            ok = pes_a <= EXACT
            if ok.any():  # with an orientation as near as the nearest, up to what the rounding moves
                s = self.structure
                ok &= oes_a <= oes_a[ok].min() + EXACT + 10.0 * (s.deviation + s.residual_rotation)
        Q, inside = self._wrap_rows(Q[ok])
        if within:
            Q = Q[inside]
        Q = _dedupe(Q)
        D = Q - ref
        return Q[np.argsort((D * D).sum(axis=1), kind="stable")]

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
        if self.exact:
            return self._raw_axis(p, a, ref, within, False)
        # the roll of q_ref meets the approach only up to the rounding: the rolls that meet it exactly
        raw = np.vstack((self._raw_axis(p, a, ref, False, True), self.sweep_seeds(p, a, ref)))
        return self._exact(raw, p, None, a, ref, within)

    def solve_rotation_checked(self, p: np.ndarray, R: np.ndarray, ref: np.ndarray, within: bool) -> np.ndarray:
        """The solutions for a full tool pose (position ``p`` (3,), rotation ``R`` (3, 3)), checked arrays."""
        if self.exact:
            return self._raw_pose(p, R, ref, within, False)
        raw = self._raw_pose(p, R, ref, False, True)
        return self._exact(raw, p, R, None, ref, within)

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
        return free_branches(self.solve_rotation_checked(p, R, ref, within), checker)

    # -- seeds: the canonical branches of any IK task (the seam of the DLS solver) ----------
    @renamed(q_ref="q0")
    def seeds(self, task: Task, q0: np.ndarray, sweep: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Starts for an IK task (an :class:`~arm5_pin.ik.targets.Task`): the canonical branches.

        Pose: the closed form's branches. Position and approach: the closed form with the roll of
        ``q0`` where the tool's approach axis and point lie on the roll axis; otherwise (and
        also on a CAD arm, whose roll turns the approach slightly) the roll angles about the
        approach at which the roll axis lies in the arm's plane are searched, and the pose closed
        form is solved at each. Position: the approach elevation of ``q0`` (or the nearest one
        with branches within the limits, see :meth:`elevation_seeds`). A wrist point just out of
        reach gives the stretched elbow (the nearest configuration), not nothing.

        These are starts, not answers: unrefined on a CAD arm, and regardless of the limits.
        ``sweep=False`` leaves the roll search out (:meth:`needs_sweep` says when it would run;
        the solver asks for it only when the first starts fail). The in-limit rows alone are
        :meth:`inside_seeds`, the others :meth:`outside_seeds` (the solver asks for those only
        when the first ones fail).

        Returns:
            ``(Q, inside)``: ``(k, 5)`` joint angles (rad), wrapped into the ranges where they
            fit, those within the limits first (nearest ``q0`` first), then the others (least
            excess first); ``inside`` ``(k,)`` says which rows are within the limits. ``q0`` is
            the reference configuration (rad) as in :meth:`solve` (``q_ref`` its deprecated name).
        """
        Q_in = self.inside_seeds(task, q0, sweep)
        Q_out = self.outside_seeds(task, q0, sweep)
        inside = np.concatenate((np.ones(len(Q_in), dtype=bool), np.zeros(len(Q_out), dtype=bool)))
        return np.vstack((Q_in, Q_out)), inside

    def inside_seeds(self, task: Task, q_ref: np.ndarray, sweep: bool = False) -> np.ndarray:
        """The rows of :meth:`seeds` within the limits, nearest ``q_ref`` first (the kernel's own
        order: no roll search unless ``sweep``)."""
        if task.mode is Mode.POSE:
            return self._raw_pose(task.p, task.R, q_ref, True, True)
        if task.mode is Mode.AXIS:
            Q, inside = self._order(self._axis_rows(task, q_ref, sweep), q_ref)
            return Q[inside]
        if not self.axis_closed_form:
            return np.empty((0, 5))
        Q, inside = self.elevation_seeds(task.p, q_ref, flagged=True)
        if inside:  # the kernel's in-limit rows come sorted by distance already
            return Q
        Q, inside = self._order(Q, q_ref)
        return Q[inside]

    def outside_seeds(self, task: Task, q_ref: np.ndarray, sweep: bool = False) -> np.ndarray:
        """The rows of :meth:`seeds` outside the limits, least excess first."""
        if task.mode is Mode.POSE:
            Q = self._raw_pose(task.p, task.R, q_ref, False, True)
        elif task.mode is Mode.AXIS:
            Q = self._axis_rows(task, q_ref, sweep)
        else:
            if not self.axis_closed_form:
                return np.empty((0, 5))
            Q, inside = self.elevation_seeds(task.p, q_ref, flagged=True)
            if inside:
                return np.empty((0, 5))
        Q, inside = self._order(Q, q_ref)
        return Q[~inside]

    def _axis_rows(self, task: Task, q_ref: np.ndarray, sweep: bool) -> np.ndarray:
        parts = []
        if self.axis_closed_form:
            parts.append(self._raw_axis(task.p, task.z, q_ref, False, True))
        if sweep and self.needs_sweep(task):
            parts.append(self.sweep_seeds(task.p, task.z, q_ref))
        return np.vstack(parts) if parts else np.empty((0, 5))

    def needs_sweep(self, task: Task) -> bool:
        """Whether :meth:`seeds` searches the roll for ``task``: a position and approach where the
        roll moves the tool or turns its approach (no axis closed form, or a CAD arm's rounding)."""
        return task.mode is Mode.AXIS and not (self.axis_closed_form and self.exact)

    def sweep(self, task: Task, q_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`sweep_seeds` of a position-and-approach task, ordered as :meth:`seeds` orders."""
        return self._order(self.sweep_seeds(task.p, task.z, q_ref), q_ref)

    def _order(self, Q: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Kernel rows (already wrapped into the ranges where they fit) ordered as :meth:`seeds` says."""
        if len(Q) <= 1:
            inside = ((Q >= self.lower) & (Q <= self.upper)).all(axis=1)
            return Q, inside
        over = (np.maximum(self.lower - Q, 0.0) + np.maximum(Q - self.upper, 0.0)).sum(axis=1)
        inside = over == 0.0
        D = Q - ref
        d = (D * D).sum(axis=1)
        order = np.lexsort((np.where(inside, d, over), ~inside))
        return Q[order], inside[order]

    def sweep_seeds(self, position: np.ndarray, approach: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
        """Pose branches for a position and approach on any tool: the roll angles about the approach
        at which the chain's roll axis lies in the arm's plane through the wrist are found (sign
        changes of the roll axis's out-of-plane component over :data:`_SWEEP` angles, then secant
        steps), and the pose closed form is solved at each (clamped, regardless of the limits).
        Where no angle puts the roll axis into the plane, the angle that comes nearest.
        Returns ``(k, 5)`` joint angles (rad), unsorted."""
        p = np.asarray(position, dtype=float)
        a = np.asarray(approach, dtype=float)
        basis = self._sweep_basis(p, a)
        phis = np.linspace(0.0, _TWO_PI, _SWEEP, endpoint=False)
        g = _plane_offsets(basis, self._lat, phis)  # (2, k): out-of-plane component per yaw candidate
        starts: list[float] = []
        for b in range(g.shape[0]):
            gb = g[b]
            nxt = np.roll(gb, -1)
            crossing = np.isfinite(gb) & np.isfinite(nxt) & ((gb <= 0.0) != (nxt <= 0.0))
            for i in np.flatnonzero(crossing):
                t0, t1 = phis[i], phis[i] + _TWO_PI / _SWEEP
                starts.append(_secant(basis, self._lat, b, t0, t1, float(gb[i]), float(nxt[i])))
        if not starts:  # no angle puts the roll axis into the plane: the nearest one
            if not np.isfinite(g).any():
                return np.empty((0, 5))
            starts.append(float(phis[int(np.nanargmin(np.nanmin(np.abs(g), axis=0)))]))
        rows = [self._raw_pose(p, F @ self._Ra.T, q_ref, False, True) for F in frames_about(a, np.array(starts))]
        return np.vstack(rows)

    def _sweep_basis(self, p: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The canonical roll axis z5 and wrist position p5 as functions of the roll angle phi about
        the approach ``a``: ``z5 = Z @ (cos phi, sin phi, 1)``, ``p5 = P @ (cos phi, sin phi, 1)``
        (the tool's approach frame turns about ``a``; both move on ellipses)."""
        ref = roll_reference(a)
        side = np.cross(a, ref)
        x_c, x_s = ref, side  # x(phi) = cos ref + sin side, y = a x x(phi)
        y_c, y_s = np.cross(a, ref), np.cross(a, side)
        Bi, Ti = self._base_inv, self._tool_inv
        # the tool rotation is F Ra^T (F = [x, y, a]): its product with a vector v is
        # F (Ra^T v) = x u0 + y u1 + a u2
        uz = self._Ra.T @ Ti[:3, 2]
        ut = self._Ra.T @ Ti[:3, 3]
        B = Bi[:3, :3]
        Z = B @ np.column_stack((x_c * uz[0] + y_c * uz[1], x_s * uz[0] + y_s * uz[1], a * uz[2]))
        P = B @ np.column_stack((x_c * ut[0] + y_c * ut[1], x_s * ut[0] + y_s * ut[1], a * ut[2] + p))
        P[:, 2] += Bi[:3, 3]
        return Z, P

    def elevation_seeds(self, position: np.ndarray, q_ref: np.ndarray, flagged: bool = False) -> np.ndarray:
        """Branches for a position alone (axis closed form): at the approach elevation of ``q_ref``
        in the arm's plane on ``q_ref``'s side, else at the nearest of :data:`ELEVATION_STEPS` with
        branches within the limits (tried in order in one compiled call), else at the elevation that
        exceeds the limits least (a grid over the turn, then finer grids). ``(k, 5)``; with
        ``flagged``, ``(rows, whether they are the in-limit rows sorted by distance to q_ref)``."""
        p = np.asarray(position, dtype=float)
        c1, s1, t0 = self.elevation_plane(p, q_ref)
        out, counts, hit = self._elevations(p, c1, s1, t0 + _STEPS, q_ref, True, first=True)  # in order
        if hit >= 0:
            sols = out[hit, : counts[hit]]
            return (sols, True) if flagged else sols
        t = self._least_excess_elevation(p, c1, s1, t0, q_ref)
        ts = np.array([t0 if t is None else t])
        out, counts, _ = self._elevations(p, c1, s1, ts, q_ref, False, clamp=t is None)
        sols = out[0, : counts[0]]
        return (sols, False) if flagged else sols

    def _elevations(
        self,
        p: np.ndarray,
        c1: float,
        s1: float,
        ts: np.ndarray,
        ref: np.ndarray,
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
        if self.identity:
            P, R, tz = p, ref, 0.0
        else:
            Bi = self._base_inv
            P, R, tz = Bi[:3, :3] @ p + Bi[:3, 3], self._to_theta(ref), self._tz
        hit = _scan_elevations(
            self._garr, self._tlo, self._thi, P, c1, s1, tz, ts, R, within, clamp, first, out, counts
        )
        if not self.identity:
            out = self._signs * (out - self._off)
        return out, counts, hit

    def _least_excess_elevation(self, p: np.ndarray, c1: float, s1: float, t0: float, ref: np.ndarray) -> float | None:
        """The approach elevation (rad) whose branches exceed the joint limits least: a grid over the
        whole turn, then finer grids around the best point (each one batched call; 4e-9 rad in the
        end, enough to land in a band of in-limit elevations a micro-radian wide). None if no
        elevation reaches."""

        def excess(ts: np.ndarray) -> np.ndarray:
            out, counts, _ = self._elevations(p, c1, s1, ts, ref, False)
            over = np.maximum(self.lower - out, 0.0) + np.maximum(out - self.upper, 0.0)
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

    def _solve_batch(
        self, P: np.ndarray, A: np.ndarray, x_axes: np.ndarray | None, q0: object, Rs: np.ndarray | None = None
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
        ref = self._mid_arr if q0 is None else _validate.batch(q0, "q0", 5, error=IKInputError)
        R = np.ascontiguousarray(np.broadcast_to(ref, shape + (5,)).reshape(N, 5))
        if not self.identity:
            if x_axes is not None:
                if Rs is None:
                    xp = X - np.einsum("ni,ni->n", X, A)[:, None] * A
                    xp /= np.maximum(np.linalg.norm(xp, axis=1), 1e-300)[:, None]
                    Rs = np.stack((xp, np.cross(A, xp), A), axis=-1) @ self._Ra.T
                else:
                    Rs = np.asarray(Rs).reshape(-1, 3, 3)
                    Rs = np.broadcast_to(Rs, (N, 3, 3)) if len(Rs) == 1 else Rs.reshape(N, 3, 3)
            else:
                self._need_axis()
            if not self.exact:
                return self._refined_batch(P, A, Rs, R, shape)
            Bi = self._base_inv
            if x_axes is not None:
                T = np.broadcast_to(np.eye(4), (N, 4, 4)).copy()
                T[:, :3, :3], T[:, :3, 3] = Rs, P
                C = Bi @ T @ self._tool_inv
                P, A, X = (np.ascontiguousarray(C[:, :3, k]) for k in (3, 2, 0))
            else:
                A = np.ascontiguousarray(self._sigma * (A @ Bi[:3, :3].T))
                P = np.ascontiguousarray(P @ Bi[:3, :3].T + Bi[:3, 3] - self._tz * A)
                X = A
            R = np.ascontiguousarray(self._to_theta(R))
        out = np.empty((N, 4, 5))
        valid = np.empty((N, 4), dtype=np.bool_)
        _batch(self._garr, self._tlo, self._thi, P, A, X, x_axes is not None, R, True, False, out, valid)
        if not self.identity:
            out = self._signs * (out - self._off)
        return out.reshape(shape + (4, 5)), valid.reshape(shape + (4,))

    def _refined_batch(
        self, P: np.ndarray, A: np.ndarray, Rs: np.ndarray | None, R: np.ndarray, shape: tuple[int, ...]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The batch of a CAD arm: each target's refined branches (:meth:`solve_checked`)."""
        N = len(P)
        out = np.full((N, 4, 5), np.nan)
        valid = np.zeros((N, 4), dtype=np.bool_)
        for i in range(N):
            if Rs is not None:
                sols = self.solve_rotation_checked(P[i], np.ascontiguousarray(Rs[i]), R[i], True)
            else:
                sols = self.solve_checked(P[i], A[i], None, R[i], True)
            k = min(len(sols), 4)
            out[i, :k] = sols[:k]
            valid[i, :k] = True
        return out.reshape(shape + (4, 5)), valid.reshape(shape + (4,))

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


def _plane_offsets(basis: tuple[np.ndarray, np.ndarray], lat: float, phis: np.ndarray) -> np.ndarray:
    """Signed out-of-plane component of the canonical roll axis at the roll angles ``phis`` about the
    approach (see ``AnalyticIK._sweep_basis``), per yaw candidate: ``(2, k)``, NaN where a candidate
    does not exist (the second one only with a lateral offset ``lat``)."""
    Z, P = basis
    cs = np.vstack((np.cos(phis), np.sin(phis), np.ones_like(phis)))
    zc, pc = Z @ cs, P @ cs
    phi = np.arctan2(pc[1], pc[0])
    out = np.full((2, len(phis)), np.nan)
    if abs(lat) <= LATERAL_EPS:
        out[0] = np.sin(phi) * zc[0] - np.cos(phi) * zc[1]
        return out
    rh2 = pc[0] ** 2 + pc[1] ** 2
    rho = np.sqrt(np.maximum(rh2 - lat * lat, 0.0))
    ok = rh2 >= lat * lat
    for b, s in enumerate((1.0, -1.0)):
        t = phi + np.arctan2(lat, s * rho)
        out[b] = np.where(ok, np.sin(t) * zc[0] - np.cos(t) * zc[1], np.nan)
    return out


def _plane_offset(Z: list, P: list, lat: float, b: int, phi: float) -> float:
    """:func:`_plane_offsets` at one angle, on Python floats (``Z``, ``P`` as nested lists)."""
    c, s = math.cos(phi), math.sin(phi)
    zx = Z[0][0] * c + Z[0][1] * s + Z[0][2]
    zy = Z[1][0] * c + Z[1][1] * s + Z[1][2]
    px = P[0][0] * c + P[0][1] * s + P[0][2]
    py = P[1][0] * c + P[1][1] * s + P[1][2]
    t = math.atan2(py, px)
    if abs(lat) > LATERAL_EPS:
        rh2 = px * px + py * py
        if rh2 < lat * lat:
            return math.nan
        t += math.atan2(lat, (1.0 if b == 0 else -1.0) * math.sqrt(rh2 - lat * lat))
    return math.sin(t) * zx - math.cos(t) * zy


def _secant(
    basis: tuple[np.ndarray, np.ndarray], lat: float, b: int, t0: float, t1: float, f0: float, f1: float
) -> float:
    """A root (rad) of the out-of-plane component of yaw candidate ``b`` between t0 and t1."""
    Z, P = basis[0].tolist(), basis[1].tolist()
    for _ in range(4):
        if f1 == f0 or not (math.isfinite(f0) and math.isfinite(f1)):
            break
        t2 = t1 - f1 * (t1 - t0) / (f1 - f0)
        t0, f0, t1, f1 = t1, f1, t2, _plane_offset(Z, P, lat, b, t2)
        if abs(f1) < 1e-15:
            break
    return t1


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
