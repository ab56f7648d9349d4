"""Refinement on the real chain: Gauss-Newton steps that meet the position first, then the orientation.

Where a chain is the paper's canonical form only up to a CAD export's rounding, every branch of the
closed form is a start for a few steps on the chain itself (Pinocchio's forward kinematics and
frame Jacobian); :func:`exact_branches` keeps the refined answers that reach the target to
:data:`EXACT` (or, where the orientation is out of reach, those that meet the position with the
nearest orientation). The step (:func:`_prioritized_step`) solves the position rows first and the
orientation rows in what is left of the joint space, on scalars so that numba compiles it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .._numba import jit
from ._kernel import log3_jlog3

if TYPE_CHECKING:  # pragma: no cover
    from .analytic import AnalyticIK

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
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_EYE3 = np.eye(3)
_ZERO3 = np.zeros(3)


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


class ChainRefiner:
    """Gauss-Newton steps on a chain's tool frame, on a ``pinocchio.Data`` of its own.

    Args:
        model: The chain's Pinocchio model.
        fid: The tool frame's id.
        approach: The tool's approach axis (unit, tool frame), for a position and approach.
    """

    def __init__(self, model: pin.Model, fid: int, approach: np.ndarray) -> None:
        self.model = model
        self.data = model.createData()
        self.fid = fid
        self.approach = approach

    def evaluate(self, q: np.ndarray, p: np.ndarray, R: np.ndarray | None, z: np.ndarray | None):  # noqa: ANN201
        """(position residual, orientation residual, their Jacobians, orientation error rad) at ``q``."""
        J6 = pin.computeFrameJacobian(self.model, self.data, q, self.fid, _LWA)
        M = pin.updateFramePlacement(self.model, self.data, self.fid).homogeneous
        n = q.shape[0]
        ep, eo, Jp, Jo = np.empty(3), np.empty(3), np.empty((3, n)), np.empty((3, n))
        pose = R is not None
        oe = _task_rows(J6, M, p, R if pose else _EYE3, _ZERO3 if pose else z, self.approach, pose, ep, eo, Jp, Jo)
        return ep, eo, Jp, Jo, oe

    def refine(
        self,
        q: np.ndarray,
        position: np.ndarray,
        rotation: np.ndarray | None = None,
        approach: np.ndarray | None = None,
    ) -> tuple[np.ndarray, float, float]:
        """Steps from ``q`` towards a pose (``rotation``) or a position and ``approach`` (see
        :meth:`AnalyticIK.refine <arm5_pin.ik.analytic.AnalyticIK.refine>`).

        Returns:
            (q rad, position error m, orientation error rad), the errors measured on the chain.
        """
        q = np.array(q, dtype=float)
        ep, eo, Jp, Jo, oe = self.evaluate(q, position, rotation, approach)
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
                r = self.evaluate(qn, position, rotation, approach)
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


def refinement_starts(ik: AnalyticIK, Q: np.ndarray) -> np.ndarray:
    """Refinement starts for canonical branches: near a stretched or folded elbow, both elbows."""
    if ik.exact or not len(Q):
        return Q
    th = ik._to_theta(Q)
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
    return np.vstack((Q[~near], ik._to_q_rows(np.array(extra))))


def exact_branches(
    ik: AnalyticIK,
    raw: np.ndarray,
    p: np.ndarray,
    R: np.ndarray | None,
    z: np.ndarray | None,
    q0: np.ndarray,
    within: bool,
) -> np.ndarray:
    """Canonical branches refined on the real chain: the exact ones (or, when none is, those that
    meet the position with the nearest orientation), within the limits if asked, nearest
    ``q0`` first."""
    if not len(raw):
        return raw
    refined, pes, oes = [], [], []
    for q in refinement_starts(ik, raw):
        qr, pe, oe = ik.refine(q, p, R, z)
        refined.append(qr)
        pes.append(pe)
        oes.append(oe)
    Q = np.array(refined)
    pes_a, oes_a = np.array(pes), np.array(oes)
    ok = (pes_a <= EXACT) & (oes_a <= EXACT)
    if not ok.any():  # the orientation cannot be met: the answers that meet the position
        ok = pes_a <= EXACT
        if ok.any():  # with an orientation as near as the nearest, up to what the rounding moves
            s = ik.structure
            ok &= oes_a <= oes_a[ok].min() + EXACT + 10.0 * (s.deviation + s.residual_rotation)
    Q, inside = ik._wrap_rows(Q[ok])
    if within:
        Q = Q[inside]
    Q = _dedupe(Q)
    D = Q - q0
    return Q[np.argsort((D * D).sum(axis=1), kind="stable")]


def _dedupe(Q: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """The rows of ``Q`` that differ from every earlier row by more than ``tol`` (rad) in some joint."""
    keep: list[int] = []
    for i in range(len(Q)):
        if not any(np.abs(Q[i] - Q[j]).max() <= tol for j in keep):
            keep.append(i)
    return Q[keep]
