"""The paper's hand-derived kinematics, batched over configurations, and the generic DH product.

Two independent routes to the same numbers, used to cross-validate the Pinocchio model:

* :func:`dh_transform`, :func:`dh_frames` and :func:`dh_fk` multiply Eq. 1's link
  transforms A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) for any DH table;
* :func:`paper_fk`, :func:`paper_origins`, :func:`paper_axes` and :func:`paper_jacobian`
  are the closed forms printed in the paper for its arm (the entries m11..m34 of A_5^0, the
  origins o_0..o_5, the axes z_0..z_4, the Jacobian columns J11..J15 of Eq. 14 and its angular
  rows), typed in as the paper writes them, not derived from a loop.

All functions take joint angles as ``(..., 5)`` arrays (rad; for the generic product
``(..., n)``) and return stacked results: ``(..., 4, 4)`` poses, ``(..., 6, 5)`` Jacobians with
linear rows first, lengths in metres.

Example:
    >>> import numpy as np
    >>> T = paper_fk(np.zeros(5))
    >>> np.round(T[:3, 3], 3) + 0.0   # stretched out along x, tool pointing down
    array([ 0.205,  0.   , -0.045])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._numba import jit, prange
from .._validate import batch
from ..description.params import ArmParams
from ..exceptions import InputError, ParamsError


class DHInputError(InputError):
    """Bad joint angles given to the paper's closed forms (the field is named)."""


def dh_transform(
    a: np.ndarray | float, alpha: np.ndarray | float, d: np.ndarray | float, theta: np.ndarray | float
) -> np.ndarray:
    """Eq. 1: A = Rz(theta) Tz(d) Tx(a) Rx(alpha), broadcast over all arguments.

    Args:
        a: Link length (m). alpha: link twist (rad). d: link offset (m). theta: joint angle (rad).

    Returns:
        ``(..., 4, 4)`` homogeneous transforms.

    Example:
        >>> np.round(dh_transform(0.0, np.pi / 2, 0.105, 0.0), 3) + 0.0   # the paper's A_1^0, theta1 = 0
        array([[ 1.   ,  0.   ,  0.   ,  0.   ],
               [ 0.   ,  0.   , -1.   ,  0.   ],
               [ 0.   ,  1.   ,  0.   ,  0.105],
               [ 0.   ,  0.   ,  0.   ,  1.   ]])
    """
    a, alpha, d, theta = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (a, alpha, d, theta)))
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    out = np.zeros(theta.shape + (4, 4))
    out[..., 0, 0] = ct
    out[..., 0, 1] = -st * ca
    out[..., 0, 2] = st * sa
    out[..., 0, 3] = a * ct
    out[..., 1, 0] = st
    out[..., 1, 1] = ct * ca
    out[..., 1, 2] = -ct * sa
    out[..., 1, 3] = a * st
    out[..., 2, 1] = sa
    out[..., 2, 2] = ca
    out[..., 2, 3] = d
    out[..., 3, 3] = 1.0
    return out


def dh_frames(table: np.ndarray, q: np.ndarray) -> np.ndarray:
    """All DH frames of a chain: T_0^0 = I, T_0^1 = A_1, ..., T_0^n = A_1 ... A_n.

    Args:
        table: ``(n, 4)`` rows ``(a [m], alpha [rad], d [m], theta_offset [rad])``, as
            :attr:`ArmParams.dh_table`.
        q: ``(..., n)`` joint angles (rad); theta_i = q_i + theta_offset_i.

    Returns:
        ``(..., n + 1, 4, 4)``: frame i expressed in frame 0.
    """
    table = np.asarray(table, dtype=float)
    q = np.asarray(q, dtype=float)
    n = table.shape[0]
    if q.shape[-1:] != (n,):
        raise DHInputError("q", f"expected shape (..., {n}), got {q.shape}")
    frames = np.empty(q.shape[:-1] + (n + 1, 4, 4))
    frames[..., 0, :, :] = np.eye(4)
    for i in range(n):
        a, alpha, d, offset = table[i]
        frames[..., i + 1, :, :] = frames[..., i, :, :] @ dh_transform(a, alpha, d, q[..., i] + offset)
    return frames


def dh_fk(table: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Pose of the last DH frame, A_1 ... A_n, as ``(..., 4, 4)`` (see :func:`dh_frames`)."""
    return dh_frames(table, q)[..., -1, :, :]


def dh_jacobian(table: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool pose and geometric Jacobian of any revolute DH chain, batched.

    Column i: linear z_{i-1} x (o_n - o_{i-1}) (m/rad), angular z_{i-1}; axes of the base
    frame, reference point at the tool (the paper's Eq. 14 for any DH table).

    Args:
        table: ``(n, 4)`` DH rows ``(a [m], alpha [rad], d [m], theta_offset [rad])``.
        q: ``(..., n)`` joint angles (rad).

    Returns:
        ``(T, J)``: ``(..., 4, 4)`` tool poses and ``(..., 6, n)`` Jacobians.
    """
    frames = dh_frames(table, q)
    o = frames[..., :, :3, 3]
    z = frames[..., :-1, :3, 2]
    lever = o[..., -1:, :] - o[..., :-1, :]
    J = np.concatenate([np.swapaxes(np.cross(z, lever), -1, -2), np.swapaxes(z, -1, -2)], axis=-2)
    return frames[..., -1, :, :], J


@dataclass(frozen=True)
class PaperGeometry:
    """The four lengths that the paper's closed forms depend on (m).

    The paper's arm has alpha = (90, 0, 0, 90, 0) deg, a1 = a4 = a5 = 0 and d2 = d3 = d4 = 0;
    only d1, a2, a3 and d5 are free. Table 1 gives 105, 105, 100 and 150 mm.
    """

    d1: float = 0.105
    a2: float = 0.105
    a3: float = 0.100
    d5: float = 0.150

    @classmethod
    def from_params(cls, params: ArmParams) -> PaperGeometry:
        """Extract the lengths from a description, checking that it has the paper's structure.

        Raises:
            ParamsError: The table is not of the paper's form (the field that differs is named).
        """
        if params.n_joints != 5:
            raise ParamsError("joints", f"the paper's equations need 5 joints, got {params.n_joints}", params.source)
        alphas = (np.pi / 2, 0.0, 0.0, np.pi / 2, 0.0)
        zero = {"a": (0, 3, 4), "d": (1, 2, 3)}
        for i, j in enumerate(params.joints):
            if abs(j.dh.alpha - alphas[i]) > 1e-12:
                raise ParamsError(
                    f"joints[{i}].alpha_deg", f"the paper's equations need {np.degrees(alphas[i]):g} deg", params.source
                )
            if abs(j.dh.theta_offset) > 0.0:
                raise ParamsError(f"joints[{i}].theta_offset_deg", "the paper's equations need 0", params.source)
        for key, rows in zero.items():
            for i in rows:
                if getattr(params.joints[i].dh, key) != 0.0:
                    raise ParamsError(f"joints[{i}].{key}_m", "the paper's equations need 0", params.source)
        j = params.joints
        return cls(d1=j[0].dh.d, a2=j[1].dh.a, a3=j[2].dh.a, d5=j[4].dh.d)


#: Table 1 of the paper, in metres.
PAPER = PaperGeometry()


class _Trig:
    """Sines and cosines in the paper's shorthand: c1 = cos(theta1), s23 = sin(theta2 + theta3), ..."""

    def __init__(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (5,):
            raise DHInputError("q", f"expected shape (..., 5), got {q.shape}")
        t1, t2, t3, t4, t5 = (q[..., k] for k in range(5))
        t23 = t2 + t3
        t234 = t23 + t4
        self.shape = q.shape[:-1]
        self.c1, self.s1 = np.cos(t1), np.sin(t1)
        self.c2, self.s2 = np.cos(t2), np.sin(t2)
        self.c23, self.s23 = np.cos(t23), np.sin(t23)
        self.c234, self.s234 = np.cos(t234), np.sin(t234)
        self.c5, self.s5 = np.cos(t5), np.sin(t5)


@jit(parallel=True)
def _paper_poses(Q: np.ndarray, d1: float, a2: float, a3: float, d5: float, out: np.ndarray) -> None:
    """The entries m11..m34 of A_5^0 for each row of ``Q`` ``(N, 5)`` into ``out`` ``(N, 4, 4)``.

    One configuration at a time, as the paper writes them; a compiled parallel loop with numba
    (:mod:`arm5_pin._numba`), a plain Python loop without it.
    """
    for k in prange(Q.shape[0]):
        s1, c1 = math.sin(Q[k, 0]), math.cos(Q[k, 0])
        s2, c2 = math.sin(Q[k, 1]), math.cos(Q[k, 1])
        t23 = Q[k, 1] + Q[k, 2]
        t234 = t23 + Q[k, 3]
        s23, c23 = math.sin(t23), math.cos(t23)
        s234, c234 = math.sin(t234), math.cos(t234)
        s5, c5 = math.sin(Q[k, 4]), math.cos(Q[k, 4])
        reach = d5 * s234 + a3 * c23 + a2 * c2
        o = out[k]
        o[0, 0] = c1 * c234 * c5 + s1 * s5  # m11
        o[0, 1] = -s5 * c1 * c234 + s1 * c5  # m12
        o[0, 2] = c1 * s234  # m13
        o[0, 3] = c1 * reach  # m14
        o[1, 0] = s1 * c234 * c5 - c1 * s5  # m21
        o[1, 1] = -s1 * s5 * c234 - c1 * c5  # m22
        o[1, 2] = s1 * s234  # m23
        o[1, 3] = s1 * reach  # m24
        o[2, 0] = c5 * s234  # m31
        o[2, 1] = -s5 * s234  # m32
        o[2, 2] = -c234  # m33
        o[2, 3] = -d5 * c234 + a3 * s23 + a2 * s2 + d1  # m34
        o[3, 0] = 0.0
        o[3, 1] = 0.0
        o[3, 2] = 0.0
        o[3, 3] = 1.0


def paper_fk(q: np.ndarray, g: PaperGeometry = PAPER) -> np.ndarray:
    """A_5^0 from the paper's entries m11..m34, ``(..., 5)`` -> C-contiguous ``(..., 4, 4)`` (m).

    The paper's shorthand c_12345 stands for c1 c234 c5, s_15 for s1 s5, and so on. Any number
    of configurations at once (workspace maps: a compiled parallel loop when numba is installed).

    Raises:
        DHInputError: ``q`` is not a finite ``(..., 5)`` array of real numbers.
    """
    q = batch(q, "q", 5, error=DHInputError)
    flat = np.ascontiguousarray(q.reshape(-1, 5))
    out = np.empty((flat.shape[0], 4, 4))
    _paper_poses(flat, g.d1, g.a2, g.a3, g.d5, out)
    return out.reshape(q.shape[:-1] + (4, 4))


def paper_origins(q: np.ndarray, g: PaperGeometry = PAPER) -> np.ndarray:
    """The origins o_0..o_5 of the DH frames as the paper lists them, ``(..., 6, 3)`` (m)."""
    t = _Trig(q)
    c1, s1, c2, s2, c23, s23, c234, s234 = t.c1, t.s1, t.c2, t.s2, t.c23, t.s23, t.c234, t.s234
    zero = np.zeros(t.shape)
    o = np.empty(t.shape + (6, 3))
    o[..., 0, :] = 0.0
    o[..., 1, :] = np.stack([zero, zero, zero + g.d1], axis=-1)
    o[..., 2, :] = np.stack([g.a2 * c1 * c2, g.a2 * s1 * c2, g.a2 * s2 + g.d1], axis=-1)
    o3 = np.stack(
        [g.a3 * c1 * c23 + g.a2 * c1 * c2, g.a3 * s1 * c23 + g.a2 * s1 * c2, g.a3 * s23 + g.a2 * s2 + g.d1], axis=-1
    )
    o[..., 3, :] = o3
    o[..., 4, :] = o3  # a4 = d4 = 0: o4 = o3
    o[..., 5, :] = np.stack(
        [
            g.d5 * c1 * s234 + g.a3 * c1 * c23 + g.a2 * c1 * c2,
            g.d5 * s1 * s234 + g.a3 * s1 * c23 + g.a2 * s1 * c2,
            -g.d5 * c234 + g.a3 * s23 + g.a2 * s2 + g.d1,
        ],
        axis=-1,
    )
    return o


def paper_axes(q: np.ndarray) -> np.ndarray:
    """The joint axes z_0..z_4 in the base frame as the paper lists them, ``(..., 5, 3)``.

    They depend on the joint angles only, not on any link length.
    """
    t = _Trig(q)
    zero = np.zeros(t.shape)
    z = np.empty(t.shape + (5, 3))
    z[..., 0, :] = (0.0, 0.0, 1.0)
    z123 = np.stack([t.s1, -t.c1, zero], axis=-1)
    z[..., 1, :] = z123
    z[..., 2, :] = z123
    z[..., 3, :] = z123
    z[..., 4, :] = np.stack([t.c1 * t.s234, t.s1 * t.s234, -t.c234], axis=-1)
    return z


def paper_jacobian(q: np.ndarray, g: PaperGeometry = PAPER) -> np.ndarray:
    """Eq. 14 with the paper's columns J11..J15 and angular rows, ``(..., 5)`` -> ``(..., 6, 5)``.

    Rows are (vx, vy, vz, wx, wy, wz) of the tool (origin o_5) in the base frame; multiply by
    joint rates in rad/s to get m/s and rad/s.
    """
    t = _Trig(q)
    c1, s1, c2, s2, c23, s23, c234, s234 = t.c1, t.s1, t.c2, t.s2, t.c23, t.s23, t.c234, t.s234
    d5, a3, a2 = g.d5, g.a3, g.a2
    J = np.zeros(t.shape + (6, 5))
    # J11 = z0 x (o5 - o0)
    J[..., 0, 0] = -d5 * s1 * s234 - a3 * s1 * c23 - a2 * s1 * c2
    J[..., 1, 0] = d5 * c1 * s234 + a3 * c1 * c23 + a2 * c1 * c2
    # J12 = z1 x (o5 - o1)
    J[..., 0, 1] = d5 * c1 * c234 - a3 * c1 * s23 - a2 * s2 * c1
    J[..., 1, 1] = d5 * s1 * c234 - a3 * s1 * s23 - a2 * s2 * s1
    J[..., 2, 1] = d5 * s234 + a3 * c23 + a2 * c2
    # J13 = z2 x (o5 - o2)
    J[..., 0, 2] = d5 * c1 * c234 - a3 * c1 * s23
    J[..., 1, 2] = d5 * s1 * c234 - a3 * s1 * s23
    J[..., 2, 2] = d5 * s234 + a3 * c23
    # J14 = z3 x (o5 - o3)
    J[..., 0, 3] = d5 * c1 * c234
    J[..., 1, 3] = d5 * s1 * c234
    J[..., 2, 3] = d5 * s234
    # J15 = z4 x (o5 - o4) = 0
    # angular rows: z0 .. z4
    J[..., 5, 0] = 1.0
    for k in (1, 2, 3):
        J[..., 3, k] = s1
        J[..., 4, k] = -c1
    J[..., 3, 4] = c1 * s234
    J[..., 4, 4] = s1 * s234
    J[..., 5, 4] = -c234
    return J


def paper_velocity(q: np.ndarray, qd: np.ndarray, g: PaperGeometry = PAPER) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 11, v = J(theta) theta_dot: tool linear (m/s) and angular (rad/s) velocity, ``(..., 3)`` each.

    Args:
        q: ``(..., 5)`` joint angles (rad).
        qd: ``(..., 5)`` joint rates (rad/s).
    """
    twist = np.einsum("...ij,...j->...i", paper_jacobian(q, g), np.asarray(qd, dtype=float))
    return twist[..., :3], twist[..., 3:]
