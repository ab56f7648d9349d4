"""Piecewise polynomials in time: the representation behind every trajectory of this package.

Joint ``j`` on segment ``k`` (``breaks[j, k] <= t <= breaks[j, k+1]``) follows

    q_j(t) = sum_i coeffs[j, k, i] * (t - breaks[j, k])**i

with ascending powers of the local time. The breaks are either shared by all joints
(``(m+1,)``: splines, single polynomials) or given per joint (``(n, m+1)``: the trapezoid and
S-curve, whose switching times differ from joint to joint). Segments may have zero length
(a trapezoid is a seven-segment S-curve whose jerk segments have length zero); they are
skipped when sampling. Evaluation is vectorised over times and joints (Horner's scheme for
the polynomial and its first three derivatives at once).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .base import Samples, Trajectory
from .errors import (
    TrajectoryError,
    check_array,
    check_choice,
    check_count,
    check_duration,
    check_nonnegative,
    check_positions,
    check_sample_times,
    check_vector,
)
from .metrics import AccelerationJump, jumps_from_one_sided


class Extrema(NamedTuple):
    """Smallest and largest value per joint of q or one of its derivatives, and when (s).

    Each field is ``(n_joints,)``: ``low`` at ``t_low`` and ``high`` at ``t_high``.
    """

    low: np.ndarray
    t_low: np.ndarray
    high: np.ndarray
    t_high: np.ndarray

    def peak(self) -> np.ndarray:
        """Largest absolute value per joint: ``max(|low|, |high|)``."""
        return np.maximum(np.abs(self.low), np.abs(self.high))


def _real_roots_in_unit_interval(c: np.ndarray) -> np.ndarray:
    """For polynomials ``c`` ``(N, r+1)`` (ascending powers of u), candidate roots in [0, 1].

    Returns ``(N, r)``: the real parts of the (nearly) real roots, clipped to [0, 1], and 0
    where there is none. Leading coefficients below 1e-12 of a row's largest are dropped
    (the degree is lowered); every degree is solved at once as the eigenvalues of the
    companion matrices. A candidate that is not exactly a root only adds a point where the
    polynomial is evaluated, so it can never hide an extremum.
    """
    N, r1 = c.shape
    r = r1 - 1
    out = np.zeros((N, max(r, 1)))
    if r < 1 or N == 0:
        return out
    scale = np.abs(c).max(axis=1)
    big = np.abs(c) > 1e-12 * scale[:, None]
    degree = np.where(big.any(axis=1), r - np.argmax(big[:, ::-1], axis=1), 0)
    for g in range(1, r + 1):
        rows = np.flatnonzero(degree == g)
        if rows.size == 0:
            continue
        a = c[rows, :g] / c[rows, g : g + 1]  # monic
        if g == 1:
            roots = -a
        else:
            comp = np.zeros((rows.size, g, g))
            comp[:, np.arange(1, g), np.arange(g - 1)] = 1.0
            comp[:, :, -1] = -a
            roots = np.linalg.eigvals(comp)
        re, im = roots.real, np.abs(roots.imag)
        ok = np.isfinite(re) & (im <= 1e-6 * (1.0 + np.abs(re)))
        out[rows, :g] = np.where(ok, np.clip(re, 0.0, 1.0), 0.0)
    return out


class PiecewisePolynomial(Trajectory):
    """A joint trajectory made of polynomial segments (see the module docstring).

    Args:
        breaks: ``(m+1,)`` shared or ``(n, m+1)`` per-joint segment boundaries (s),
            non-decreasing, starting at 0 and ending at the same duration for every joint.
        coeffs: ``(n, m, k+1)`` coefficients in ascending powers of the local time
            (rad/s^i for the power i).
    """

    _ready = False

    def __init__(self, breaks: np.ndarray, coeffs: np.ndarray) -> None:
        self._set_pieces(breaks, coeffs)

    def _make_pieces(self) -> tuple[np.ndarray, np.ndarray]:
        """Breaks and coefficients of a trajectory built lazily (subclasses that defer them)."""
        raise NotImplementedError  # pragma: no cover

    def _ensure(self) -> None:
        if not self._ready:
            self._set_pieces(*self._make_pieces())

    def _set_pieces(self, breaks: np.ndarray, coeffs: np.ndarray) -> None:
        breaks = check_array(breaks, "breaks")
        coeffs = check_array(coeffs, "coeffs")
        if coeffs.ndim != 3:
            raise TrajectoryError("coeffs", f"expected shape (n_joints, segments, degree+1), got {coeffs.shape}")
        n, m, k1 = coeffs.shape
        if breaks.shape not in ((m + 1,), (n, m + 1)):
            raise TrajectoryError("breaks", f"expected shape ({m + 1},) or ({n}, {m + 1}), got {breaks.shape}")
        if (np.diff(breaks, axis=-1) < 0).any():
            raise TrajectoryError("breaks", "must be non-decreasing")
        if k1 < 4:  # pad so that the jerk is always defined
            coeffs = np.concatenate([coeffs, np.zeros((n, m, 4 - k1))], axis=2)
            k1 = 4
        self._shared = breaks.ndim == 1
        b2 = np.broadcast_to(breaks, (n, m + 1))
        T = float(b2[:, -1].max())
        if T <= 0.0 or abs(b2[:, 0]).max() > 0.0 or (T - b2[:, -1]).max() > 1e-12 * max(1.0, T):
            raise TrajectoryError("breaks", "every joint must start at t = 0 and end at the same duration > 0")
        self._breaks = breaks
        self._coeffs = coeffs
        self._duration = T
        self._n = n
        self._m = m
        positive = np.diff(b2, axis=1) > 0.0
        # last and first segments of positive length, per joint (a joint at rest may have none)
        self._last = np.where(positive.any(axis=1), m - 1 - np.argmax(positive[:, ::-1], axis=1), m - 1)
        self._first = np.where(positive.any(axis=1), np.argmax(positive, axis=1), 0)
        if self._shared:
            self._last_shared = int(self._last[0])
            self._first_shared = int(self._first[0])
            self._c_mkn = np.ascontiguousarray(coeffs.transpose(1, 2, 0))  # (m, K, n)
        else:
            self._c_flat = np.ascontiguousarray(coeffs.reshape(n * m, k1))  # (n*m, K)
        self._ready = True

    # -- protocol -------------------------------------------------------------------------
    @property
    def duration(self) -> float:
        return self._duration

    @property
    def n_joints(self) -> int:
        return self._n

    @property
    def breaks(self) -> np.ndarray:
        """Segment boundaries (s): ``(m+1,)`` shared or ``(n, m+1)`` per joint (read-only view)."""
        self._ensure()
        v = self._breaks.view()
        v.flags.writeable = False
        return v

    @property
    def coeffs(self) -> np.ndarray:
        """Coefficients ``(n, m, k+1)`` in ascending powers of the local time (read-only view)."""
        self._ensure()
        v = self._coeffs.view()
        v.flags.writeable = False
        return v

    def breakpoints(self) -> np.ndarray:
        self._ensure()
        return np.unique(np.concatenate([np.ravel(self._breaks), [0.0, self._duration]]))

    def sample(self, t: float | np.ndarray) -> Samples:
        self._ensure()
        t_arr = check_sample_times(t)
        scalar = t_arr.ndim == 0
        tt = np.clip(t_arr.reshape(-1), 0.0, self._duration)
        q, qd, qdd, qddd = self._evaluate(tt, right=True)
        if scalar:
            return Samples(t_arr, q[0], qd[0], qdd[0], qddd[0])
        shape = t_arr.shape + (self._n,)
        return Samples(t_arr, q.reshape(shape), qd.reshape(shape), qdd.reshape(shape), qddd.reshape(shape))

    def sample_one_sided(self, t: float | np.ndarray, side: str) -> Samples:
        """Like :meth:`sample`, but the limit from the ``"left"`` or the ``"right"`` at every time."""
        self._ensure()
        check_choice(side, "side", ("left", "right"))
        t_arr = np.atleast_1d(check_sample_times(t))
        tt = np.clip(t_arr, 0.0, self._duration)
        q, qd, qdd, qddd = self._evaluate(tt, right=side == "right")
        return Samples(t_arr, q, qd, qdd, qddd)

    # -- evaluation -----------------------------------------------------------------------
    #: Times evaluated per block: small enough for the temporaries to stay in cache.
    _BLOCK = 8192

    def _evaluate(self, tt: np.ndarray, right: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        N, n = tt.shape[0], self._n
        out = np.empty((4, N, n))
        B = self._BLOCK
        for s0 in range(0, N, B):
            self._evaluate_block(tt[s0 : s0 + B], right, out[:, s0 : s0 + B])
        return out[0], out[1], out[2], out[3]

    def _evaluate_block(self, tt: np.ndarray, right: bool, out: np.ndarray) -> None:
        """q, qd, qdd, qddd at the times ``tt`` into ``out`` (4, N, n): Horner for all four."""
        side = "right" if right else "left"
        if self._shared:
            b = self._breaks
            idx = np.searchsorted(b, tt, side) - 1
            if right:
                np.minimum(idx, self._last_shared, out=idx)
            else:
                np.maximum(idx, self._first_shared, out=idx)
            tau = (tt - b[idx])[:, None]
            C = self._c_mkn[idx]  # (N, K, n)
            K = C.shape[1]

            def coef(i: int) -> np.ndarray:
                return C[:, i, :]
        else:
            m = self._m
            N = tt.shape[0]
            idx = np.empty((N, self._n), dtype=np.intp)
            start = np.empty((N, self._n))
            for j in range(self._n):
                bj = self._breaks[j]
                ij = np.searchsorted(bj, tt, side) - 1
                if right:
                    np.minimum(ij, self._last[j], out=ij)
                else:
                    np.maximum(ij, self._first[j], out=ij)
                idx[:, j] = ij + j * m
                start[:, j] = bj[ij]
            tau = tt[:, None] - start
            C = self._c_flat[idx]  # (N, n, K)
            K = C.shape[2]

            def coef(i: int) -> np.ndarray:
                return C[..., i]

        p, d1, d2, d3 = out[0], out[1], out[2], out[3]
        p[...] = coef(K - 1)
        d1.fill(0.0)
        d2.fill(0.0)
        d3.fill(0.0)
        for i in range(K - 2, -1, -1):
            if i <= K - 4:  # d2 (d1) is still zero before the third (second) step
                d3 *= tau
                d3 += d2
            if i <= K - 3:
                d2 *= tau
                d2 += d1
            if i <= K - 3:
                d1 *= tau
                d1 += p
            else:
                d1[...] = p
            p *= tau
            p += coef(i)
        d2 *= 2.0
        d3 *= 6.0

    # -- analysis -------------------------------------------------------------------------
    def extrema(self, derivative: int = 0) -> Extrema:
        """Exact smallest and largest q (``derivative`` 0, rad), qd (1), qdd (2) or qddd (3) per joint.

        Every segment's polynomial is evaluated at its two ends and at the real roots of its
        derivative inside it (no sampling), so a peak between samples cannot be missed. At a
        breakpoint where the value jumps both one-sided limits count.

        Example:
            >>> p = PiecewisePolynomial(np.array([0.0, 2.0]), np.array([[[0.0, 2.0, 0.0, -1.0]]]))
            >>> e = p.extrema()            # q = 2 t - t^3 peaks at t = sqrt(2/3)
            >>> round(float(e.high[0]), 6), round(float(e.t_high[0]), 6), float(e.low[0])
            (1.088662, 0.816497, -4.0)
        """
        return self.extrema_of((check_count(derivative, "derivative", minimum=0, maximum=3),))[0]

    def extrema_of(self, derivatives: tuple[int, ...]) -> list[Extrema]:
        """:meth:`extrema` of several derivatives (each 0..3) in one pass."""
        self._ensure()
        c = self._coeffs
        n, m, K = c.shape
        D = len(derivatives)
        b = np.broadcast_to(self._breaks, (n, m + 1))
        h = np.diff(b, axis=1)  # (n, m)
        hp = h[..., None] ** np.arange(K)  # (n, m, K)
        # the derivatives in u = tau / h (u in [0, 1]), ascending powers, zero-padded to K
        pu = np.zeros((D, n, m, K))
        for i, d in enumerate(derivatives):
            k = np.arange(K - d)
            falling = np.ones(K - d)
            for s in range(d):
                falling *= k + d - s
            pu[i, ..., : K - d] = c[..., d:] * falling * hp[..., : K - d]
        flat = pu.reshape(-1, K)
        N = flat.shape[0]
        u = np.concatenate(
            [np.zeros((N, 1)), np.ones((N, 1)), _real_roots_in_unit_interval(flat[:, 1:] * np.arange(1, K))],
            axis=1,
        )
        val = np.zeros_like(u)
        for k in range(K - 1, -1, -1):  # Horner
            val *= u
            val += flat[:, k : k + 1]
        val = val.reshape(D, n, m, -1)
        live = (h > 0.0)[None, ..., None]
        lo_v = np.where(live, val, np.inf).reshape(D, n, -1)
        hi_v = np.where(live, val, -np.inf).reshape(D, n, -1)
        times = np.broadcast_to((b[:, :-1, None] + h[..., None] * u.reshape(D, n, m, -1)), val.shape).reshape(D, n, -1)
        i_lo, i_hi = lo_v.argmin(axis=2), hi_v.argmax(axis=2)
        take = np.take_along_axis
        lo, hi = take(lo_v, i_lo[..., None], 2)[..., 0], take(hi_v, i_hi[..., None], 2)[..., 0]
        t_lo, t_hi = take(times, i_lo[..., None], 2)[..., 0], take(times, i_hi[..., None], 2)[..., 0]
        return [Extrema(lo[i], t_lo[i], hi[i], t_hi[i]) for i in range(D)]

    def acceleration_jumps(self, tol: float = 1e-9) -> list[AccelerationJump]:
        """Every step in a joint's acceleration larger than ``tol`` (rad/s^2), in time order.

        Includes the start (from rest: 0 -> a(0+)) and the end (a(T-) -> 0).
        """
        return jumps_from_one_sided(self, check_nonnegative(tol, "tol", "rad/s^2"))


def hold(q: object, duration: float) -> PiecewisePolynomial:
    """Standing still at ``q`` (rad) for ``duration`` (s): a pause between moves."""
    x = check_positions(check_vector(q, "q"), "q")
    T = check_duration(duration)
    c = np.zeros((x.shape[0], 1, 4))
    c[:, 0, 0] = x
    return PiecewisePolynomial(np.array([0.0, T]), c)
