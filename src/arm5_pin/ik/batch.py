"""The closed form over many targets at once: one compiled loop over the targets.

Targets are mapped into the canonical DH frames in numpy (the tool rotations built from the
approach and x axes where only those are given), solved by :func:`~arm5_pin.ik.closed_form._batch`
and the angles mapped back; on a CAD export, whose branches are refined on the real chain, one
target after the other (:func:`refined_batch`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import _validate
from .closed_form import _batch
from .result import IKInputError

if TYPE_CHECKING:  # pragma: no cover
    from .analytic import AnalyticIK


def solve_batch(
    ik: AnalyticIK, P: np.ndarray, A: np.ndarray, x_axes: np.ndarray | None, q0: object, Rs: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`AnalyticIK.solve_batch <arm5_pin.ik.analytic.AnalyticIK.solve_batch>` of checked (finite,
    real) ``(..., 3)`` arrays (``Rs``: tool rotations): ``(q (..., 4, 5) rad, valid (..., 4))``."""
    try:
        shape = np.broadcast_shapes(P.shape[:-1], A.shape[:-1])
    except ValueError:
        raise IKInputError("approaches", f"shape {A.shape} does not match positions {P.shape}") from None
    N = int(np.prod(shape))
    P = np.ascontiguousarray(np.broadcast_to(P, shape + (3,)).reshape(N, 3))
    A = np.ascontiguousarray(np.broadcast_to(A, shape + (3,)).reshape(N, 3))
    X = A if x_axes is None else np.ascontiguousarray(np.broadcast_to(x_axes, shape + (3,)).reshape(N, 3))
    ref = ik._mid_arr if q0 is None else _validate.batch(q0, "q0", 5, error=IKInputError)
    R = np.ascontiguousarray(np.broadcast_to(ref, shape + (5,)).reshape(N, 5))
    if not ik.identity:
        if x_axes is not None:
            if Rs is None:
                xp = X - np.einsum("ni,ni->n", X, A)[:, None] * A
                xp /= np.maximum(np.linalg.norm(xp, axis=1), 1e-300)[:, None]
                Rs = np.stack((xp, np.cross(A, xp), A), axis=-1) @ ik._Ra.T
            else:
                Rs = np.asarray(Rs).reshape(-1, 3, 3)
                Rs = np.broadcast_to(Rs, (N, 3, 3)) if len(Rs) == 1 else Rs.reshape(N, 3, 3)
        else:
            ik._need_axis()
        if not ik.exact:
            return refined_batch(ik, P, A, Rs, R, shape)
        Bi = ik._base_inv
        if x_axes is not None:
            T = np.broadcast_to(np.eye(4), (N, 4, 4)).copy()
            T[:, :3, :3], T[:, :3, 3] = Rs, P
            C = Bi @ T @ ik._tool_inv
            P, A, X = (np.ascontiguousarray(C[:, :3, k]) for k in (3, 2, 0))
        else:
            A = np.ascontiguousarray(ik._sigma * (A @ Bi[:3, :3].T))
            P = np.ascontiguousarray(P @ Bi[:3, :3].T + Bi[:3, 3] - ik._tz * A)
            X = A
        R = np.ascontiguousarray(ik._to_theta(R))
    out = np.empty((N, 4, 5))
    valid = np.empty((N, 4), dtype=np.bool_)
    _batch(ik._garr, ik._tlo, ik._thi, P, A, X, x_axes is not None, R, True, False, out, valid)
    if not ik.identity:
        out = ik._signs * (out - ik._off)
    return out.reshape(shape + (4, 5)), valid.reshape(shape + (4,))


def refined_batch(
    ik: AnalyticIK, P: np.ndarray, A: np.ndarray, Rs: np.ndarray | None, R: np.ndarray, shape: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """The batch of a CAD arm: each target's refined branches (``AnalyticIK._solve_checked``)."""
    N = len(P)
    out = np.full((N, 4, 5), np.nan)
    valid = np.zeros((N, 4), dtype=np.bool_)
    for i in range(N):
        if Rs is not None:
            sols = ik._solve_rotation_checked(P[i], np.ascontiguousarray(Rs[i]), R[i], True)
        else:
            sols = ik._solve_checked(P[i], A[i], None, R[i], True)
        k = min(len(sols), 4)
        out[i, :k] = sols[:k]
        valid[i, :k] = True
    return out.reshape(shape + (4, 5)), valid.reshape(shape + (4,))
