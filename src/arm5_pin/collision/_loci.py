"""Where a shape of the arm can be: lower bounds, over every configuration, on its distance to an obstacle.

A scene pair whose shape can never come within some distance of the obstacle needs no test at
that distance: the sphere kernels leave such pairs out (:meth:`SphereChecker._scene_pairs`).
The bound walks up the chain from the shape's bounding-sphere centre B: at each level a point X
that stays within a known distance d of B in every configuration (B itself, then the origin of
each joint above it), and wherever X's locus is simple (a point fixed in the base frame, or a
circle about the first joint's axis), the distance from the obstacle to that locus, less d, is a
lower bound on the obstacle's distance to B. Joint limits are not used (full circles), so the
bounds hold for any configuration.
"""

from __future__ import annotations

import math

import numpy as np

PLANE = 0
#: Taken off every bound (m): the bounds are tight (a circle's nearest point is reached), so
#: rounding must not put them above the distance the kernels compute.
_ROUNDING = 1e-9


def _levels(joints: tuple[np.ndarray, ...], j: int, point: np.ndarray) -> list[tuple[int, np.ndarray, float]]:
    """``(frame, x, d)`` for the walk up from ``point`` (fixed in joint j's frame): x, fixed in that
    joint's frame, stays within d of the point in every configuration (the walk stops at a prismatic
    joint, whose origin is not fixed in its parent's frame)."""
    parent, kind, tp = joints[0], joints[1], joints[4]
    out: list[tuple[int, np.ndarray, float]] = [(j, np.asarray(point, dtype=float), 0.0)]
    x, d, m = np.asarray(point, dtype=float), 0.0, j
    far = float(np.linalg.norm(x))  # the point's distance from frame m's origin (a bound)
    while m > 0:
        d += far  # the origin of joint m is within that of the point
        p = int(parent[m])
        if kind[m, 0] == 2:  # prismatic: its origin slides along the axis, not fixed in the parent
            break
        x = tp[m].astype(float)
        far = float(np.linalg.norm(x))
        out.append((p, x, d))
        m = p
    return out


def _circle(joints: tuple[np.ndarray, ...], m: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The circle (centre, unit axis, radius) that x, fixed in the frame of joint m (a revolute child
    of the base), traces in the base frame."""
    _, _, _, Rp, tp, ax = joints
    a = Rp[m] @ ax[m]
    a = a / np.linalg.norm(a)
    v = Rp[m] @ x
    along = float(a @ v)
    return tp[m] + along * a, a, float(np.linalg.norm(v - along * a))


def _to_circle(P: np.ndarray, c: np.ndarray, a: np.ndarray, rho: float) -> float:
    v = P - c
    h = float(a @ v)
    r = float(np.linalg.norm(v - h * a))
    return math.hypot(r - rho, h)


def scene_pair_bounds(
    joints: tuple[np.ndarray, ...],
    gj: np.ndarray,
    bc: np.ndarray,
    br: np.ndarray,
    pg: np.ndarray,
    po: np.ndarray,
    ot: np.ndarray,
    otr: np.ndarray,
    op: np.ndarray,
    obr: np.ndarray,
) -> np.ndarray:
    """Per scene pair k (shape pg[k], obstacle po[k]): a lower bound (m), over all configurations,
    on how far the shape's bounding sphere stays from the obstacle's (a plane's half space itself).
    -inf where nothing is known."""
    parent, kind = joints[0], joints[1]
    # per shape, once: the simple loci of its walk up the chain, (point or circle, d)
    loci: dict[int, list[tuple[np.ndarray | tuple, float]]] = {}
    for g in set(pg.tolist()):
        loci[g] = []
        for m, x, d in _levels(joints, int(gj[g]), bc[g]):
            if m == 0:  # fixed in the base frame
                loci[g].append((x, d))
            elif parent[m] == 0 and kind[m, 0] == 1:  # on a circle about the first joint's axis
                loci[g].append((_circle(joints, m, x), d))
    out = np.full(len(pg), -np.inf)
    for k, (g, o) in enumerate(zip(pg, po, strict=True)):
        best = -np.inf
        for locus, d in loci[int(g)]:
            if isinstance(locus, np.ndarray):  # a point
                if ot[o] == PLANE:
                    gap = float(op[o, :3] @ locus - op[o, 3])
                else:
                    gap = float(np.linalg.norm(otr[o] - locus)) - obr[o]
            else:
                c, a, rho = locus
                if ot[o] == PLANE:
                    n = op[o, :3]
                    gap = float(n @ c - rho * np.linalg.norm(n - (n @ a) * a) - op[o, 3])
                else:
                    gap = _to_circle(otr[o], c, a, rho) - obr[o]
            best = max(best, gap - d)
        out[k] = best - br[g] - _ROUNDING
    return out
