"""The compiled sphere-check kernel (numba); imported by :mod:`.spheres` on first use only.

Module-level functions, so that numba caches their machine code between processes. Compiled
through :func:`arm5_pin._numba.jit`; :mod:`.spheres` uses them only when numba is installed.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import jit

PLANE, BOX, CYLINDER, SPHERE = 0, 1, 2, 3
#: numba options of every kernel: fast maths, numpy's error model (1 / 0 gives inf), GIL held.
_FAST = {"fastmath": True, "error_model": "numpy", "nogil": False}


@jit(**_FAST, inline="always")
def sdist(ot, oR, otr, op, o, x, y, z):
    if ot[o] == PLANE:
        return op[o, 0] * x + op[o, 1] * y + op[o, 2] * z - op[o, 3]
    dx, dy, dz = x - otr[o, 0], y - otr[o, 1], z - otr[o, 2]
    if ot[o] == SPHERE:
        return math.sqrt(dx * dx + dy * dy + dz * dz) - op[o, 0]
    lx = oR[o, 0, 0] * dx + oR[o, 1, 0] * dy + oR[o, 2, 0] * dz
    ly = oR[o, 0, 1] * dx + oR[o, 1, 1] * dy + oR[o, 2, 1] * dz
    lz = oR[o, 0, 2] * dx + oR[o, 1, 2] * dy + oR[o, 2, 2] * dz
    if ot[o] == BOX:
        qx, qy, qz = abs(lx) - op[o, 0], abs(ly) - op[o, 1], abs(lz) - op[o, 2]
        ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
        return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)
    qr = math.sqrt(lx * lx + ly * ly) - op[o, 0]
    qa = abs(lz) - op[o, 1]
    orr, oa = max(qr, 0.0), max(qa, 0.0)
    return math.sqrt(orr * orr + oa * oa) + min(max(qr, qa), 0.0)


@jit(**_FAST, inline="always")
def one(
    q, parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr, infl, R, t, B, C
):
    _frames(q, parent, kind, qi, Rp, tp, ax, R, t)  # M = oM[parent] * placement[j] * joint motion
    for g in range(gj.shape[0]):
        j = gj[g]
        for a in range(3):
            B[g, a] = R[j, a, 0] * bc[g, 0] + R[j, a, 1] * bc[g, 1] + R[j, a, 2] * bc[g, 2] + t[j, a]
    # self pairs first: cheap (no obstacle geometry), and where the arm meets itself they end the check early
    for k in range(pa.shape[0]):
        g1, g2 = pa[k], pb[k]
        dx, dy, dz = B[g1, 0] - B[g2, 0], B[g1, 1] - B[g2, 1], B[g1, 2] - B[g2, 2]
        lim = br[g1] + br[g2] + 2.0 * infl
        if dx * dx + dy * dy + dz * dz >= lim * lim:
            continue
        _place(g1, gj, gs, ge, sc, R, t, C)
        _place(g2, gj, gs, ge, sc, R, t, C)
        for s1 in range(gs[g1], ge[g1]):
            # this sphere against the other shape's bounding sphere first
            dx, dy, dz = C[s1, 0] - B[g2, 0], C[s1, 1] - B[g2, 1], C[s1, 2] - B[g2, 2]
            lim = sr[s1] + br[g2] + 2.0 * infl
            if dx * dx + dy * dy + dz * dz >= lim * lim:
                continue
            for s2 in range(gs[g2], ge[g2]):
                lim = sr[s1] + sr[s2] + 2.0 * infl
                ex, ey, ez = C[s1, 0] - C[s2, 0], C[s1, 1] - C[s2, 1], C[s1, 2] - C[s2, 2]
                if ex * ex + ey * ey + ez * ez < lim * lim:
                    return True
    # obstacles
    for k in range(pg.shape[0]):
        g, o = pg[k], po[k]
        if ot[o] != PLANE:  # bounding spheres first (no square root)
            dx, dy, dz = B[g, 0] - otr[o, 0], B[g, 1] - otr[o, 1], B[g, 2] - otr[o, 2]
            lim = br[g] + obr[o] + infl
            if dx * dx + dy * dy + dz * dz >= lim * lim:
                continue
        if sdist(ot, oR, otr, op, o, B[g, 0], B[g, 1], B[g, 2]) >= br[g] + infl:
            continue
        _place(g, gj, gs, ge, sc, R, t, C)
        for s_ in range(gs[g], ge[g]):
            if sdist(ot, oR, otr, op, o, C[s_, 0], C[s_, 1], C[s_, 2]) < sr[s_] + infl:
                return True
    return False


@jit(**_FAST, inline="always")
def _workspace(J, G, S):
    """Scratch arrays of a check: the J joint frames (R, t; the root's R the identity), the G
    bounding-sphere centres B and the S sphere centres C."""
    R = np.zeros((J, 3, 3))
    R[0, 0, 0] = 1.0
    R[0, 1, 1] = 1.0
    R[0, 2, 2] = 1.0
    t = np.zeros((J, 3))
    B = np.empty((G, 3))
    C = np.empty((S, 3))
    return R, t, B, C


def pack(parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr):  # noqa: N803
    """The model's arrays as one float64 and one int64 array, for :func:`unpack` (a compiled call
    costs about 80 ns per array argument: two instead of 22 make a one-configuration check and an
    edge check cheaper).

    The int array starts with the sizes: joints, shapes, spheres, self pairs, scene pairs, obstacles.
    """
    sizes = [len(parent), len(gj), len(sc), len(pa), len(pg), len(ot)]
    ints = [sizes, parent, kind, qi, gj, gs, ge, pa, pb, pg, po, ot]
    floats = [Rp, tp, ax, bc, br, sc, sr, oR, otr, op, obr]
    ib = np.concatenate([np.asarray(a, dtype=np.int64).ravel() for a in ints])
    fb = np.concatenate([np.asarray(a, dtype=np.float64).ravel() for a in floats])
    return fb, ib


@jit(**_FAST, inline="always")
def unpack(fb, ib):
    """The arrays of :func:`pack` back (views, no copies), in its order."""
    J, G, S, P, K, O = ib[0], ib[1], ib[2], ib[3], ib[4], ib[5]
    i = 6
    parent = ib[i : i + J]
    i += J
    kind = ib[i : i + 3 * J].reshape((J, 3))
    i += 3 * J
    qi = ib[i : i + J]
    i += J
    gj, gs, ge = ib[i : i + G], ib[i + G : i + 2 * G], ib[i + 2 * G : i + 3 * G]
    i += 3 * G
    pa, pb = ib[i : i + P], ib[i + P : i + 2 * P]
    i += 2 * P
    pg, po = ib[i : i + K], ib[i + K : i + 2 * K]
    i += 2 * K
    ot = ib[i : i + O]
    f = 0
    Rp = fb[f : f + 9 * J].reshape((J, 3, 3))
    f += 9 * J
    tp = fb[f : f + 3 * J].reshape((J, 3))
    f += 3 * J
    ax = fb[f : f + 3 * J].reshape((J, 3))
    f += 3 * J
    bc = fb[f : f + 3 * G].reshape((G, 3))
    f += 3 * G
    br = fb[f : f + G]
    f += G
    sc = fb[f : f + 3 * S].reshape((S, 3))
    f += 3 * S
    sr = fb[f : f + S]
    f += S
    oR = fb[f : f + 9 * O].reshape((O, 3, 3))  # noqa: N806
    f += 9 * O
    otr = fb[f : f + 3 * O].reshape((O, 3))
    f += 3 * O
    op = fb[f : f + 4 * O].reshape((O, 4))
    f += 4 * O
    obr = fb[f : f + O]
    return parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr


@jit(**_FAST, inline="always")
def _each(
    Q, out, first, parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr, infl
):
    R, t, B, C = _workspace(parent.shape[0], gj.shape[0], sc.shape[0])
    for k in range(Q.shape[0]):
        hit = one(
            Q[k], parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr, infl,
            R, t, B, C,
        )  # fmt: skip
        out[k] = hit
        if hit and first:
            return k
    return -1


@jit(**_FAST)
def many(
    Q, out, first, parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr, infl
):
    """Check each row of ``Q``: ``out[k]`` True where the spheres grown by ``infl`` collide.
    ``first``: stop at the first collision. Returns its row, or -1. The model's arrays one by one:
    the entry for batches (in them, about 15 % faster than on the views of :func:`few`)."""
    return _each(
        Q, out, first, parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr,
        infl,
    )  # fmt: skip


@jit(**_FAST)
def few(Q, out, first, fb, ib, infl):
    """:func:`many` with the model packed by :func:`pack`: the entry for one or a few configurations,
    where passing 22 arrays would cost more than checking them."""
    parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr = unpack(fb, ib)  # noqa: N806
    return _each(
        Q, out, first, parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr,
        infl,
    )  # fmt: skip


@jit(**_FAST, inline="always")
def _frames(q, parent, kind, qi, Rp, tp, ax, R, t):
    """The joint frames (R, t) of configuration q: M_j = M_parent * placement_j * motion_j(q).

    ``kind[j]``: (0 fixed, 1 revolute, 2 prismatic; the frame axis 0, 1, 2 it turns about or -1 for
    another axis; 1 if the placement's rotation is the identity)."""
    J = parent.shape[0]
    for j in range(1, J):
        p = parent[j]
        if kind[j, 2]:  # the placement does not rotate
            for a in range(3):
                R[j, a, 0], R[j, a, 1], R[j, a, 2] = R[p, a, 0], R[p, a, 1], R[p, a, 2]
        else:
            for a in range(3):
                for b in range(3):
                    R[j, a, b] = R[p, a, 0] * Rp[j, 0, b] + R[p, a, 1] * Rp[j, 1, b] + R[p, a, 2] * Rp[j, 2, b]
        for a in range(3):
            t[j, a] = R[p, a, 0] * tp[j, 0] + R[p, a, 1] * tp[j, 1] + R[p, a, 2] * tp[j, 2] + t[p, a]
        if kind[j, 0] == 1:
            th = q[qi[j]]
            c, s = math.cos(th), math.sin(th)
            axis = kind[j, 1]
            if axis >= 0:  # about a frame axis: two columns turn
                u, w = (axis + 1) % 3, (axis + 2) % 3
                for a in range(3):
                    mu, mw = R[j, a, u], R[j, a, w]
                    R[j, a, u] = mu * c + mw * s
                    R[j, a, w] = mw * c - mu * s
            else:
                ux, uy, uz = ax[j, 0], ax[j, 1], ax[j, 2]
                k1 = 1.0 - c
                r00, r01, r02 = c + ux * ux * k1, ux * uy * k1 - uz * s, ux * uz * k1 + uy * s
                r10, r11, r12 = uy * ux * k1 + uz * s, c + uy * uy * k1, uy * uz * k1 - ux * s
                r20, r21, r22 = uz * ux * k1 - uy * s, uz * uy * k1 + ux * s, c + uz * uz * k1
                for a in range(3):
                    m0, m1, m2 = R[j, a, 0], R[j, a, 1], R[j, a, 2]
                    R[j, a, 0] = m0 * r00 + m1 * r10 + m2 * r20
                    R[j, a, 1] = m0 * r01 + m1 * r11 + m2 * r21
                    R[j, a, 2] = m0 * r02 + m1 * r12 + m2 * r22
        elif kind[j, 0] == 2:
            d = q[qi[j]]
            for a in range(3):
                t[j, a] += d * (R[j, a, 0] * ax[j, 0] + R[j, a, 1] * ax[j, 1] + R[j, a, 2] * ax[j, 2])


@jit(**_FAST, inline="always")
def _place(g, gj, gs, ge, sc, R, t, C):
    """The centres C of shape g's spheres from its joint's frame (R, t)."""
    j = gj[g]
    for s_ in range(gs[g], ge[g]):
        for a in range(3):
            C[s_, a] = R[j, a, 0] * sc[s_, 0] + R[j, a, 1] * sc[s_, 1] + R[j, a, 2] * sc[s_, 2] + t[j, a]


@jit(**_FAST, inline="always")
def _centres(g, gj, gs, ge, sc, R, t, C, done):
    """:func:`_place` once per sample (``done[g]``)."""
    if done[g]:
        return
    _place(g, gj, gs, ge, sc, R, t, C)
    done[g] = True


@jit(**_FAST)
def safe_time(
    q, parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr, infl, cap,
    rates, prates, R, t, B, C, done,
):  # fmt: skip
    """A lower bound (in units of the edge parameter, capped at ``cap``) on how far the edge may go
    from ``q`` before two un-grown spheres could touch, with each shape's own speed bound
    (``rates[g]``: metres per unit of the edge parameter, see ``SphereChecker.swept``): min over
    scene pairs of gap / rate_g and over self pairs of gap / prate_k, ``prates[k]`` the bound on how
    fast the two shapes of self pair k move relative to each other (the joints between them only).
    Negative: the spheres grown by ``infl`` collide at ``q``. Sphere centres are computed only where
    needed."""
    _frames(q, parent, kind, qi, Rp, tp, ax, R, t)
    for g in range(gj.shape[0]):
        j = gj[g]
        for a in range(3):
            B[g, a] = R[j, a, 0] * bc[g, 0] + R[j, a, 1] * bc[g, 1] + R[j, a, 2] * bc[g, 2] + t[j, a]
        done[g] = False
    low = cap
    for k in range(pg.shape[0]):
        g, o = pg[k], po[k]
        # a pair is settled when its un-grown gap is at least infl and at least low * rate
        need = max(infl, low * rates[g])
        if ot[o] != PLANE:  # bounding spheres: the gap is at least |B - centre| - br - obr
            dx, dy, dz = B[g, 0] - otr[o, 0], B[g, 1] - otr[o, 1], B[g, 2] - otr[o, 2]
            lim = br[g] + obr[o] + need
            if dx * dx + dy * dy + dz * dz >= lim * lim:
                continue
        if sdist(ot, oR, otr, op, o, B[g, 0], B[g, 1], B[g, 2]) - br[g] >= need:
            continue
        _centres(g, gj, gs, ge, sc, R, t, C, done)
        for s_ in range(gs[g], ge[g]):
            gap = sdist(ot, oR, otr, op, o, C[s_, 0], C[s_, 1], C[s_, 2]) - sr[s_]
            if gap < infl:
                return -1.0
            if gap < low * rates[g]:
                low = gap / rates[g]
    for k in range(pa.shape[0]):
        g1, g2 = pa[k], pb[k]
        rate = prates[k]
        need = max(2.0 * infl, low * rate)
        dx, dy, dz = B[g1, 0] - B[g2, 0], B[g1, 1] - B[g2, 1], B[g1, 2] - B[g2, 2]
        lim = br[g1] + br[g2] + need
        if dx * dx + dy * dy + dz * dz >= lim * lim:
            continue
        _centres(g1, gj, gs, ge, sc, R, t, C, done)
        _centres(g2, gj, gs, ge, sc, R, t, C, done)
        for s1 in range(gs[g1], ge[g1]):
            dx, dy, dz = C[s1, 0] - B[g2, 0], C[s1, 1] - B[g2, 1], C[s1, 2] - B[g2, 2]
            lim = sr[s1] + br[g2] + need  # this sphere against the other shape's bounding sphere first
            if dx * dx + dy * dy + dz * dz >= lim * lim:
                continue
            for s2 in range(gs[g2], ge[g2]):
                lim = sr[s1] + sr[s2] + need
                ex, ey, ez = C[s1, 0] - C[s2, 0], C[s1, 1] - C[s2, 1], C[s1, 2] - C[s2, 2]
                d2 = ex * ex + ey * ey + ez * ez
                if d2 < lim * lim:
                    gap = math.sqrt(d2) - sr[s1] - sr[s2]
                    if gap < 2.0 * infl:
                        return -1.0
                    if gap < low * rate:
                        low = gap / rate
                        need = max(2.0 * infl, low * rate)
    return low


@jit(**_FAST)
def edge_rates(qa, qb, reach, preach, fb, ib, infl, cap, counts):
    """Whether the straight move qa -> qb is free for the spheres grown by ``infl``, by conservative
    advancement from both ends, with a speed bound per shape (``rates[g]``, metres per unit of the edge
    parameter): a sample at s whose grown spheres are free keeps the un-grown spheres free over
    [s - tau, s + tau] with tau from :func:`safe_time`; the next sample is placed infl / max(rates)
    beyond the part covered so far (every sample covers at least that much back), from both ends
    until the covered parts meet. ``cap``: the largest step asked for (m of the fastest shape's
    motion). ``reach`` ``(G, n)``: per shape and joint, metres per rad (or m) of the joint's motion;
    ``preach`` ``(P, n)``: the same per self pair, for the motion of its shapes relative to each other.
    ``counts[0]`` += samples checked. The model: packed by :func:`pack`."""
    parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr = unpack(fb, ib)  # noqa: N806
    G, n = reach.shape
    rates = np.zeros(G)
    for g in range(G):
        for i in range(n):
            rates[g] += reach[g, i] * abs(qb[i] - qa[i])
    prates = np.zeros(preach.shape[0])
    for k in range(preach.shape[0]):
        for i in range(n):
            prates[k] += preach[k, i] * abs(qb[i] - qa[i])
    R, t, B, C = _workspace(parent.shape[0], gj.shape[0], sc.shape[0])
    done = np.zeros(gj.shape[0], dtype=np.bool_)
    q = np.empty(n)
    top = 0.0
    for g in range(rates.shape[0]):
        top = max(top, rates[g])
    gap = infl / top if top > 0.0 else 1.0
    lo_cov, hi_cov = -1.0, 2.0  # covered: [0, lo_cov] and [hi_cov, 1] (none yet)
    side = 0
    while True:
        if side == 0:
            s = 0.0 if lo_cov < 0.0 else min(lo_cov + gap, hi_cov)
        else:
            s = 1.0 if hi_cov > 1.0 else max(hi_cov - gap, lo_cov)
        for i in range(n):
            q[i] = qa[i] + s * (qb[i] - qa[i])
        span = min(hi_cov, 1.0) - max(lo_cov, 0.0)
        tau_cap = min(span + 2.0 * gap, cap / top) if top > 0.0 else 1.0
        tau = safe_time(
            q, parent, kind, qi, Rp, tp, ax, gj, gs, ge, bc, br, sc, sr, pa, pb, pg, po, ot, oR, otr, op, obr, infl,
            tau_cap, rates, prates, R, t, B, C, done,
        )  # fmt: skip
        counts[0] += 1
        if tau < 0.0:
            return False
        if top <= 0.0:
            return True
        if side == 0:
            lo_cov = s + tau
        else:
            hi_cov = s - tau
        if lo_cov >= 0.0 and hi_cov <= 1.0 and lo_cov >= hi_cov:
            return True
        side = 1 - side
