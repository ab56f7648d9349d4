"""The closed form of the yaw, three-pitch, roll family, on canonical inputs: compiled kernels.

The kernels take a target in the canonical DH frames of the paper's structure (see
:class:`~arm5_pin.ik.analytic.AnalyticIK`, which maps any such chain onto them) and the
geometry ``g = (d1, a2, a3, d5, a1, a4, d4)`` (m), and write joint angles (rad). Plain Python on
scalars: compiled when numba is installed (see :mod:`arm5_pin._numba`).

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
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import jit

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
