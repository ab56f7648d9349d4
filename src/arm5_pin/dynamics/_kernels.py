"""Compiled kernel of the batched gravity torque of a serial chain (numba when installed, else plain Python).

The chain is given as arrays: joint j sits at ``(R0[j], p0[j])`` in the frame of joint j-1 (the
world for j = 0), moves about (revolute) or along (prismatic) the unit ``axis[j]`` of its own
frame, and carries the mass ``mass[j]`` (kg) with its centre at ``lever[j]`` (m, joint frame).
"""

from __future__ import annotations

import numpy as np

from .._numba import ENABLED, jit


@jit(fastmath=False, error_model="numpy")
def gravity_batch(
    Q: np.ndarray,
    R0: np.ndarray,
    p0: np.ndarray,
    axis: np.ndarray,
    prismatic: np.ndarray,
    mass: np.ndarray,
    lever: np.ndarray,
    g: np.ndarray,
    out: np.ndarray,
) -> None:
    """``out[k] = g(Q[k])``: the joint torques (N m, or N) that hold the chain still against gravity ``g`` (m/s^2).

    g_i(q) = -g . (z_i x (S_i - M_i o_i)) for a revolute joint i (M_i: the mass beyond joint i,
    S_i: its first moment, o_i and z_i: the joint's origin and axis in the world), -M_i g . z_i for
    a prismatic one: the gradient of the potential energy -sum m_j g . c_j.
    """
    N, n = Q.shape
    ow = np.empty((n, 3))
    zw = np.empty((n, 3))
    cw = np.empty((n, 3))
    R = np.empty((3, 3))
    T = np.empty((3, 3))
    for k in range(N):
        # forward: the world pose of every joint frame
        for a in range(3):
            for b in range(3):
                R[a, b] = 1.0 if a == b else 0.0
        o0 = 0.0
        o1 = 0.0
        o2 = 0.0
        for j in range(n):
            # placement: o += R p0, R = R R0
            px, py, pz = p0[j, 0], p0[j, 1], p0[j, 2]
            n0 = o0 + R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz
            n1 = o1 + R[1, 0] * px + R[1, 1] * py + R[1, 2] * pz
            n2 = o2 + R[2, 0] * px + R[2, 1] * py + R[2, 2] * pz
            o0, o1, o2 = n0, n1, n2
            for a in range(3):
                for b in range(3):
                    T[a, b] = R[a, 0] * R0[j, 0, b] + R[a, 1] * R0[j, 1, b] + R[a, 2] * R0[j, 2, b]
            ax, ay, az = axis[j, 0], axis[j, 1], axis[j, 2]
            # the axis in the world (unchanged by the joint's own motion)
            zw[j, 0] = T[0, 0] * ax + T[0, 1] * ay + T[0, 2] * az
            zw[j, 1] = T[1, 0] * ax + T[1, 1] * ay + T[1, 2] * az
            zw[j, 2] = T[2, 0] * ax + T[2, 1] * ay + T[2, 2] * az
            q = Q[k, j]
            if prismatic[j]:
                o0 += zw[j, 0] * q
                o1 += zw[j, 1] * q
                o2 += zw[j, 2] * q
                for a in range(3):
                    for b in range(3):
                        R[a, b] = T[a, b]
            elif ax == 0.0 and ay == 0.0 and az == 1.0:  # about z (every DH joint): R = T Rz(q)
                c = np.cos(q)
                s = np.sin(q)
                for a in range(3):
                    t0, t1 = T[a, 0], T[a, 1]
                    R[a, 0] = c * t0 + s * t1
                    R[a, 1] = c * t1 - s * t0
                    R[a, 2] = T[a, 2]
            else:
                c = np.cos(q)
                s = np.sin(q)
                v = 1.0 - c
                # Rodrigues: Ra = c I + s [a]x + (1 - c) a a^T
                r00 = c + v * ax * ax
                r01 = v * ax * ay - s * az
                r02 = v * ax * az + s * ay
                r10 = v * ay * ax + s * az
                r11 = c + v * ay * ay
                r12 = v * ay * az - s * ax
                r20 = v * az * ax - s * ay
                r21 = v * az * ay + s * ax
                r22 = c + v * az * az
                for a in range(3):
                    t0, t1, t2 = T[a, 0], T[a, 1], T[a, 2]
                    R[a, 0] = t0 * r00 + t1 * r10 + t2 * r20
                    R[a, 1] = t0 * r01 + t1 * r11 + t2 * r21
                    R[a, 2] = t0 * r02 + t1 * r12 + t2 * r22
            ow[j, 0] = o0
            ow[j, 1] = o1
            ow[j, 2] = o2
            lx, ly, lz = lever[j, 0], lever[j, 1], lever[j, 2]
            cw[j, 0] = o0 + R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * lz
            cw[j, 1] = o1 + R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * lz
            cw[j, 2] = o2 + R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * lz
        # backward: the mass and first moment beyond each joint
        M = 0.0
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for j in range(n - 1, -1, -1):
            m = mass[j]
            M += m
            s0 += m * cw[j, 0]
            s1 += m * cw[j, 1]
            s2 += m * cw[j, 2]
            zx, zy, zz = zw[j, 0], zw[j, 1], zw[j, 2]
            if prismatic[j]:
                out[k, j] = -M * (zx * g[0] + zy * g[1] + zz * g[2])
            else:
                dx = s0 - M * ow[j, 0]
                dy = s1 - M * ow[j, 1]
                dz = s2 - M * ow[j, 2]
                cx = zy * dz - zz * dy
                cy = zz * dx - zx * dz
                cz = zx * dy - zy * dx
                out[k, j] = -(cx * g[0] + cy * g[1] + cz * g[2])
    return None


_F64 = np.dtype(np.float64)


def _finite_vector_py(a: np.ndarray) -> bool:
    """Whether ``a`` is a 1-D float64 array of finite numbers (plain Python)."""
    if a.dtype is not _F64 or a.ndim != 1:
        return False
    s = sum(a.tolist())
    return s - s == 0.0  # NaN for a NaN or an infinity (or a sum that overflows: then not taken as finite)


def _finite_vectors_py(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> bool:
    """Whether ``a``, ``b``, ``c`` are 1-D float64 arrays of finite numbers (plain Python)."""
    return _finite_vector_py(a) and _finite_vector_py(b) and _finite_vector_py(c)


def compiled_checks() -> tuple[object, object]:
    """``(finite_vector, finite_vectors)``: compiled with numba (explicit signatures, so any other
    argument type is a ``TypeError``; loaded from the cache, or compiled, on the first call), or the
    plain-Python checks without numba."""
    global _COMPILED
    if _COMPILED is None:
        _COMPILED = _compile() if ENABLED else (_finite_vector_py, _finite_vectors_py)
    return _COMPILED


_COMPILED: tuple[object, object] | None = None


def _compile() -> tuple[object, object]:  # pragma: no cover - compiled
    import numba

    def finite_vector(a: np.ndarray) -> bool:
        # x * 0 is 0 for every finite x and NaN for NaN and the infinities: no overflow, no false alarm
        s = 0.0
        for i in range(a.shape[0]):
            s += a[i] * 0.0
        return s == 0.0

    def finite_vectors(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> bool:
        s = 0.0
        for i in range(a.shape[0]):
            s += a[i] * 0.0
        for i in range(b.shape[0]):
            s += b[i] * 0.0
        for i in range(c.shape[0]):
            s += c[i] * 0.0
        return s == 0.0

    # keeps the GIL: releasing it costs more than the check
    one = numba.njit("b1(f8[::1])", cache=True)(finite_vector)
    three = numba.njit("b1(f8[::1], f8[::1], f8[::1])", cache=True)(finite_vectors)
    return one, three
