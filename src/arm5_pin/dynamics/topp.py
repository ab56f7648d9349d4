"""Time-optimal motion along a joint path under velocity, acceleration and torque limits (the TOPP-RA method).

A geometric path q(s), s in [0, 1] (:class:`JointPath`: a cubic spline through waypoints, or a
straight segment), is timed by choosing the path speed: with x = sd^2 and u = sdd, joint velocity
is q'(s) sd, acceleration q'(s) u + q''(s) x and torque (inverse dynamics along the path)

    tau = a(s) u + b(s) x + c(s),   a = M q',  b = M q'' + C(q, q') q',  c = g(q),

all linear in (u, x). On a grid s_0 < ... < s_N with x_{i+1} = x_i + 2 (s_{i+1} - s_i) u_i
(constant u on each segment), TOPP-RA (Pham and Pham, IEEE T-RO 2018) computes backwards the set
of path speeds at each grid point from which the end is still reachable at rest (each set an
interval, found by a two-variable linear program), then goes forwards taking the largest u that
stays in the next set. Constraints hold at both ends of every segment (the "interpolation"
scheme), so the motion between grid points respects them up to the path's curvature over one
segment; :func:`time_path` then checks the timed motion at 1 kHz and, where a limit is broken,
shrinks that limit by the excess and times again.

The two-variable programs are solved exactly by eliminating u (Fourier-Motzkin): every pair of a
lower and an upper bound on u gives a linear bound on x.

Torque limits of a servo model: its torque-speed line |tau| + k |qd| <= T (k = T / w0, w0 the
no-load speed) is not linear in (u, x), since |qd| = |q'| sqrt(x). The first timing replaces it by
a constant T (1 - v / w0) at a joint speed cap v (:func:`servo_torque_limits`). Each further one
(``line_passes``, 2 by default) replaces sqrt(x) by its tangent at the previous timing's x0,
sqrt(x0) / 2 + x / (2 sqrt(x0)), which is never below sqrt(x) (a concave function lies under its
tangents): the rows stay linear, a profile within them is within the line everywhere, and the
previous profile is within them (the tangent touches at x0), so each timing is at least as fast as
the one before. The 1 kHz check then measures (|tau| + k |qd|) / T, the line itself.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> path = JointPath.line(arm.neutral(), arm.neutral() + 0.5)
    >>> timed = time_path(arm, path, torque_limit=False)
    >>> round(timed.duration, 3)       # 0.5 rad at 6 rad/s and 20 rad/s^2: a trapezoid, 2 sqrt(0.5 / 20)
    0.316
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from .._numba import jit
from ..exceptions import InputError
from .rigid_body import dynamics_of

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import Arm

#: Rate (Hz) of the check of the timed motion.
CHECK_HZ = 1000.0


class TimingError(InputError):
    """A bad argument to the torque-limited timing, or a path that no speed can follow (the field is named)."""


class JointPath:
    """A geometric joint path q(s) for s in [0, 1] with its derivatives (rad, rad per unit s, ...).

    ``JointPath.spline(waypoints, s)``: the cubic spline through ``waypoints`` ``(K, n)`` at path
    parameters ``s`` (default: proportional to the joint-space distance), with scipy's
    not-a-knot end conditions (as ``toppra.SplineInterpolator``). ``JointPath.line(a, b)``: the
    straight segment.
    """

    def __init__(self, spline: CubicSpline) -> None:
        self._spline = spline
        self.n_joints = int(spline.c.shape[-1])

    @classmethod
    def spline(cls, waypoints: object, s: object = None) -> JointPath:
        """The cubic spline through ``waypoints`` (rad) at path parameters ``s`` (ascending, 0 to 1)."""
        W = np.asarray(waypoints, dtype=float)
        if W.ndim != 2 or W.shape[0] < 2 or not np.isfinite(W).all():
            raise TimingError("waypoints", f"expected (K >= 2, n) finite joint values, got shape {W.shape}")
        if s is None:
            d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))])
            if d[-1] <= 0.0:
                raise TimingError("waypoints", "all equal: a path of zero length")
            s = d / d[-1]
        ss = np.asarray(s, dtype=float)
        if ss.shape != (W.shape[0],) or not np.isfinite(ss).all() or (np.diff(ss) <= 0).any():
            raise TimingError("s", f"expected {W.shape[0]} strictly ascending path parameters")
        ss = (ss - ss[0]) / (ss[-1] - ss[0])
        if W.shape[0] == 2:
            return cls.line(W[0], W[1])
        bc = "not-a-knot" if W.shape[0] > 3 else "natural"
        return cls(CubicSpline(ss, W, bc_type=bc))

    @classmethod
    def line(cls, a: object, b: object) -> JointPath:
        """The straight segment from ``a`` to ``b`` (rad)."""
        A, B = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        return cls(CubicSpline([0.0, 1.0], np.vstack([A, B]), bc_type=((2, np.zeros_like(A)), (2, np.zeros_like(A)))))

    def __call__(self, s: np.ndarray | float, nu: int = 0) -> np.ndarray:
        """The ``nu``-th derivative (0..3) with respect to s at ``s`` (clipped into [0, 1])."""
        return self._spline(np.clip(s, 0.0, 1.0), nu)


class TimedSamples(NamedTuple):
    """Samples of a timed path: ``t`` (s), ``q`` (rad), ``qd``, ``qdd``, ``qddd``; the path's ``s``, ``sd``, ``sdd``."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray


@dataclass
class TimedPath:
    """A path with its time-optimal speed profile: piecewise-constant path acceleration between grid points.

    Attributes:
        path: The geometric path.
        grid: Grid points s_i, ``(N + 1,)``.
        x: Squared path speed at the grid points, ``(N + 1,)`` (1/s^2).
        u: Path acceleration on each segment, ``(N,)`` (1/s^2).
        t: Time at each grid point (s), ``(N + 1,)``.
        velocity_limit, acceleration_limit, torque_limit: The limits it was timed for ((n,) each;
            torque ``None`` without), after any tightening by the check.
        iterations: Timing passes (1 when the first one passed the 1 kHz check; the unchecked
            passes before the last one on the servos' lines included).
        torque_speed_slope: ``None``: ``torque_limit`` is a constant bound on |tau|. Else k (N m per
            rad/s, (n,)): the servos' torque-speed lines, |tau| + k |qd| <= ``torque_limit``.
    """

    path: JointPath
    grid: np.ndarray
    x: np.ndarray
    u: np.ndarray
    t: np.ndarray
    velocity_limit: np.ndarray
    acceleration_limit: np.ndarray
    torque_limit: np.ndarray | None
    iterations: int = 1
    torque_speed_slope: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """Length of the motion (s)."""
        return float(self.t[-1])

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return self.path.n_joints

    def sample(self, t: float | np.ndarray) -> TimedSamples:
        """Position, velocity, acceleration and jerk at time(s) ``t`` (s, clamped into [0, duration])."""
        scalar = np.ndim(t) == 0
        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, len(self.u) - 1)
        tau = tt - self.t[i]
        sd0 = np.sqrt(self.x[i])
        u = self.u[i]
        s = np.minimum(self.grid[i] + sd0 * tau + 0.5 * u * tau**2, self.grid[i + 1])
        sd = np.maximum(sd0 + u * tau, 0.0)
        p1, p2, p3 = self.path(s, 1), self.path(s, 2), self.path(s, 3)
        q = self.path(s)
        qd = p1 * sd[:, None]
        qdd = p1 * u[:, None] + p2 * (sd**2)[:, None]
        qddd = p3 * (sd**3)[:, None] + 3.0 * p2 * (sd * u)[:, None]
        out = TimedSamples(tt, q, qd, qdd, qddd, s, sd, u)
        if scalar:
            return TimedSamples(*(a[0] for a in out))
        return out

    def times(self, rate_hz: float) -> np.ndarray:
        """Sample times at ``rate_hz`` (Hz), the end included."""
        n = max(2, int(math.ceil(self.duration * rate_hz)) + 1)
        return np.linspace(0.0, self.duration, n)

    def resample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
        """``(times (N,), q (N, n))`` at ``rate_hz`` (Hz), the end point included."""
        t = self.times(rate_hz)
        return t, self.sample(t).q


# -- the two-variable linear programs ------------------------------------------------------------


@jit(error_model="numpy")
def _x_interval(alpha: np.ndarray, beta: np.ndarray, gamma: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """The interval of x in [lo, hi] for which some u satisfies alpha u + beta x <= gamma (every row).

    Rows without u bound x directly; every pair of a lower bound on u (alpha < 0) and an upper one
    (alpha > 0) bounds x (Fourier-Motzkin elimination of u). An empty interval comes back with lo > hi.
    """
    tol = 1e-12
    m = alpha.shape[0]
    for r in range(m):
        a = alpha[r]
        if -tol <= a <= tol:
            b, g = beta[r], gamma[r]
            if b > tol:
                hi = min(hi, g / b)
            elif b < -tol:
                lo = max(lo, g / b)
            elif g < -1e-9:
                return 1.0, 0.0
    for p in range(m):
        ap = alpha[p]
        if ap >= -tol:
            continue
        l0, l1 = gamma[p] / ap, -beta[p] / ap  # u >= l0 + l1 x
        for q in range(m):
            aq = alpha[q]
            if aq <= tol:
                continue
            u0, u1 = gamma[q] / aq, -beta[q] / aq  # u <= u0 + u1 x
            c = l1 - u1
            d = u0 - l0
            if c > tol:
                hi = min(hi, d / c)
            elif c < -tol:
                lo = max(lo, d / c)
            elif d < -1e-9:
                return 1.0, 0.0
    return lo, hi


@jit(error_model="numpy")
def _u_interval(alpha: np.ndarray, beta: np.ndarray, gamma: np.ndarray, x: float) -> tuple[float, float]:
    """The interval of u with alpha u <= gamma - beta x (every row) at fixed x."""
    lo, hi = -np.inf, np.inf
    for r in range(alpha.shape[0]):
        a = alpha[r]
        v = gamma[r] - beta[r] * x
        if a > 1e-12:
            hi = min(hi, v / a)
        elif a < -1e-12:
            lo = max(lo, v / a)
    return lo, hi


@jit(error_model="numpy")
def _passes(
    alpha: np.ndarray, beta: np.ndarray, gamma: np.ndarray, xmax: np.ndarray, ds: np.ndarray, interpolation: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """TOPP-RA's backward pass (controllable sets K) and forward pass (greedy largest u).

    Returns ``(x (N+1,), u (N,), K (N+1, 2), failed)``: ``failed`` is -1, or the grid index where
    the controllable set is empty (N + 1: the motion cannot start at rest).
    """
    N = ds.shape[0]
    m = alpha.shape[1]
    k = 2 * m + 2 if interpolation else m + 2
    al = np.empty(k)
    be = np.empty(k)
    ga = np.empty(k)
    K = np.zeros((N + 1, 2))
    x = np.zeros(N + 1)
    u = np.zeros(N)
    for sweep in range(2):
        for step in range(N):
            i = N - 1 - step if sweep == 0 else step
            for r in range(m):
                al[r] = alpha[i, r]
                be[r] = beta[i, r]
                ga[r] = gamma[i, r]
            e = m
            if interpolation:  # the rows at s_{i+1} with x_{i+1} = x + 2 ds u
                for r in range(m):
                    al[m + r] = alpha[i + 1, r] + 2.0 * ds[i] * beta[i + 1, r]
                    be[m + r] = beta[i + 1, r]
                    ga[m + r] = gamma[i + 1, r]
                e = 2 * m
            al[e], be[e], ga[e] = 2.0 * ds[i], 1.0, K[i + 1, 1]  # x + 2 ds u <= K_{i+1} hi
            al[e + 1], be[e + 1], ga[e + 1] = -2.0 * ds[i], -1.0, -K[i + 1, 0]  # >= K_{i+1} lo
            if sweep == 0:
                lo, hi = _x_interval(al, be, ga, 0.0, xmax[i])
                if lo > hi + 1e-9 * max(1.0, abs(hi)):
                    return x, u, K, i
                K[i, 0] = max(lo, 0.0)
                K[i, 1] = max(hi, 0.0)
            else:
                lo, hi = _u_interval(al, be, ga, x[i])
                ui = hi if hi >= lo else lo
                if not np.isfinite(ui):
                    ui = (K[i + 1, 1] - x[i]) / (2.0 * ds[i])
                xn = min(max(x[i] + 2.0 * ds[i] * ui, 0.0), max(K[i + 1, 1], 0.0))
                x[i + 1] = xn
                u[i] = (xn - x[i]) / (2.0 * ds[i])
        if sweep == 0 and K[0, 0] > 1e-12:
            return x, u, K, N + 1
    x[N] = 0.0
    u[N - 1] = (x[N] - x[N - 1]) / (2.0 * ds[N - 1])
    return x, u, K, -1


class _Coefficients(NamedTuple):
    """The path's quantities at the grid points: q' and q'' (N+1, n), and the torque's a, b, c (or None)."""

    p1: np.ndarray
    p2: np.ndarray
    a: np.ndarray | None
    b: np.ndarray | None
    c: np.ndarray | None


def _coefficients(arm: Arm | None, path: JointPath, grid: np.ndarray, torque: bool) -> _Coefficients:
    """tau = a u + b x + c along the path (a = M q', b = M q'' + C(q, q') q', c = g), by RNEA."""
    p1, p2 = path(grid, 1), path(grid, 2)
    if not torque or arm is None:
        return _Coefficients(p1, p2, None, None, None)
    dyn = dynamics_of(arm)
    model, data = dyn.model, dyn.data
    q = np.ascontiguousarray(path(grid))
    a, b, c = np.empty_like(p1), np.empty_like(p1), np.empty_like(p1)
    for k in range(len(grid)):
        g = pin.computeGeneralizedGravity(model, data, q[k])
        c[k] = g
        a[k] = pin.crba(model, data, q[k]) @ p1[k]
        b[k] = pin.rnea(model, data, q[k], p1[k], p2[k]) - g
    return _Coefficients(p1, p2, a, b, c)


def _rows(
    co: _Coefficients,
    vel: np.ndarray,
    acc: np.ndarray,
    trq: np.ndarray | None,
    slope: np.ndarray | None = None,
    r0: np.ndarray | None = None,
):
    """Per grid point: x upper bounds, and rows (alpha u + beta x <= gamma) of the acceleration and torque limits.

    With ``slope`` k (N m per rad/s, (n,)) and ``r0`` (1/s, (N+1,), > 0) the torque rows are the
    servo line |tau| + k |qd| <= trq with |qd| = |q'| sqrt(x) replaced by its tangent at x = r0^2,
    |q'| (r0 / 2 + x / (2 r0)), which is never below it (sqrt is concave): linear in (u, x), and
    a speed profile within these rows is within the line everywhere.
    """
    p1, p2 = co.p1, co.p2
    with np.errstate(divide="ignore"):
        xmax = np.min(np.where(np.abs(p1) > 1e-12, (vel / np.abs(p1)) ** 2, np.inf), axis=1)
    A, B, L, C = [p1], [p2], [np.broadcast_to(acc, p1.shape)], [np.zeros_like(p1)]
    D, E = [np.zeros_like(p1)], [np.zeros_like(p1)]  # the line's tangent: + D x on both rows, E off both limits
    if trq is not None and co.a is not None:
        A.append(co.a)
        B.append(co.b)
        L.append(np.broadcast_to(trq, p1.shape))
        C.append(co.c)
        if slope is not None and r0 is not None:
            kp = np.abs(p1) * slope
            D.append(kp / (2.0 * r0[:, None]))
            E.append(kp * (0.5 * r0[:, None]))
        else:
            D.append(np.zeros_like(p1))
            E.append(np.zeros_like(p1))
    a_all = np.concatenate(A, axis=1)  # (N+1, m): |a u + b x + c| + d x + e <= lim
    b_all = np.concatenate(B, axis=1)
    lim = np.concatenate(L, axis=1)
    c_all = np.concatenate(C, axis=1)
    d_all = np.concatenate(D, axis=1)
    e_all = np.concatenate(E, axis=1)
    # two rows each: a u + (b + d) x <= lim - e - c and -a u + (d - b) x <= lim - e + c
    alpha = np.concatenate([a_all, -a_all], axis=1)
    beta = np.concatenate([b_all + d_all, d_all - b_all], axis=1)
    gamma = np.concatenate([lim - e_all - c_all, lim - e_all + c_all], axis=1)
    return xmax, alpha, beta, gamma


def _parametrize(
    co: _Coefficients,
    grid: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    trq: np.ndarray | None,
    extra_xmax: float,
    extra_u: float,
    scheme: str = "interpolation",
    slope: np.ndarray | None = None,
    r0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """TOPP-RA's backward and forward passes: (x at the grid points, u per segment)."""
    N = len(grid) - 1
    xmax, alpha, beta, gamma = _rows(co, vel, acc, trq, slope, r0)
    xmax = np.minimum(xmax, extra_xmax)
    if math.isfinite(extra_u):  # |u| <= extra_u
        ones = np.ones((N + 1, 1))
        alpha = np.concatenate([alpha, ones, -ones], axis=1)
        beta = np.concatenate([beta, 0 * ones, 0 * ones], axis=1)
        gamma = np.concatenate([gamma, extra_u * ones, extra_u * ones], axis=1)
    ds = np.diff(grid)
    x, u, _K, failed = _passes(
        np.ascontiguousarray(alpha),
        np.ascontiguousarray(beta),
        np.ascontiguousarray(gamma),
        np.ascontiguousarray(xmax, dtype=float),
        ds,
        scheme == "interpolation",
    )
    if failed == N + 1:
        raise TimingError("path", "the motion cannot start at rest within the limits")
    if failed >= 0:
        raise TimingError(
            "path",
            f"no path speed satisfies the limits at s = {grid[failed]:.4g} (the limits cannot hold the arm there)",
        )
    return x, u


def _times(grid: np.ndarray, x: np.ndarray) -> np.ndarray:
    r = np.sqrt(np.maximum(x, 0.0))
    dt = 2.0 * np.diff(grid) / np.maximum(r[:-1] + r[1:], 1e-300)
    return np.concatenate([[0.0], np.cumsum(dt)])


def servo_torque_limits(
    arm: Arm,
    velocity_limit: np.ndarray,
    usable_fraction: float = 1.0,
    speed_fraction: float | None = None,
    holding: np.ndarray | None = None,
):
    """Constant torque limits (N m) and speed caps (rad/s) that keep every servo on its torque-speed line.

    Per joint with a model (stall torque T' = ``usable_fraction`` T, no-load speed w0): speed cap
    v = min(velocity limit, sigma w0) and torque limit T' (1 - v / w0). ``speed_fraction`` sigma
    given: that; ``None``: split what the holding torque G (``holding``, the largest |gravity
    torque| along the path, N m) leaves between speed and acceleration, sigma = (1 - G / T') / 2
    (0.5 without ``holding``). Joints without a model: their velocity limit, no torque limit (inf).

    Returns:
        ``(torque_limit (n,), velocity_limit (n,))``.

    Raises:
        TimingError: A servo cannot hold the arm somewhere along the path (G >= T'); the joint is named.
    """
    models = arm.params.servo_models
    trq = np.full(arm.nq, np.inf)
    vel = np.array(velocity_limit, dtype=float)
    for j, m in enumerate(models):
        if m is None:
            continue
        T = usable_fraction * m.stall_torque
        G = 0.0 if holding is None else float(holding[j])
        if G >= T:
            raise TimingError(
                "path",
                f"{arm.joint_names[j]}'s {m.name} cannot hold the arm along the path: {G:.3g} N m of gravity, "
                f"{T:.3g} N m usable",
            )
        sigma = 0.5 * (1.0 - G / T) if speed_fraction is None else speed_fraction
        v = min(vel[j], sigma * m.no_load_speed)
        vel[j] = v
        trq[j] = usable_fraction * m.stall_torque * (1.0 - v / m.no_load_speed)
    return trq, vel


def servo_torque_lines(arm: Arm, usable_fraction: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The servos' torque-speed lines |tau| <= T' - k |qd|: ``(T' (n,) N m, k (n,) N m per rad/s)``.

    T' = ``usable_fraction`` times the stall torque, k = T' / w0 (w0: the no-load speed); a joint
    without a servo model gets T' = inf and k = 0 (no torque limit).
    """
    cap = np.full(arm.nq, np.inf)
    slope = np.zeros(arm.nq)
    for j, m in enumerate(arm.params.servo_models):
        if m is not None:
            cap[j] = usable_fraction * m.stall_torque
            slope[j] = cap[j] / m.no_load_speed
    return cap, slope


def _limit(value: object, n: int, name: str, default: np.ndarray) -> np.ndarray:
    if value is None:
        return np.array(default, dtype=float)
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = np.array([np.nan])
    if v.ndim == 0:
        v = np.full(n, float(v))
    if v.shape != (n,) or not (v > 0).all() or np.isnan(v).any():
        raise TimingError(name, f"expected {n} positive limits (or one), got {value!r}")
    return v


def _breaks(
    arm: Arm | None,
    timed: TimedPath,
    vel: np.ndarray,
    acc: np.ndarray,
    trq: np.ndarray | None,
    slope: np.ndarray | None = None,
):
    """Worst ratio of value to limit per joint at ``CHECK_HZ``: velocity, acceleration, torque (or None).

    With ``slope`` k the torque's is (|tau| + k |qd|) / trq: the servo's torque-speed line.
    """
    S = timed.sample(timed.times(CHECK_HZ))
    rv = np.max(np.abs(S.qd), axis=0) / vel
    ra = np.max(np.abs(S.qdd), axis=0) / acc
    rt = None
    if trq is not None and arm is not None:
        from .rigid_body import inverse_dynamics

        tau = np.abs(inverse_dynamics(arm, S.q, S.qd, S.qdd))
        if slope is not None:
            tau += slope * np.abs(S.qd)
        rt = np.max(tau, axis=0) / trq
    return rv, ra, rt


def time_path(
    arm: Arm | None,
    path: JointPath,
    *,
    velocity_limit: object = None,
    acceleration_limit: object = None,
    torque_limit: object = None,
    grid_points: int = 1000,
    usable_fraction: float = 1.0,
    speed_fraction: float | None = None,
    line_passes: int = 2,
    path_speed_limit: float = math.inf,
    path_acceleration_limit: float = math.inf,
    max_iterations: int = 5,
) -> TimedPath:
    """The time-optimal rest-to-rest motion along ``path`` within the limits (TOPP-RA), checked at 1 kHz.

    Args:
        arm: Supplies the default limits, the dynamics and the servo models (``None``: explicit
            velocity and acceleration limits only).
        path: The geometric path (:class:`JointPath`).
        velocity_limit, acceleration_limit: rad/s, rad/s^2 (scalar or ``(n,)``; default: the arm's).
        torque_limit: N m per joint (``(n,)`` or scalar): a constant bound on |tau|; ``None``
            (default): the arm's servo models' torque-speed lines (see ``line_passes``), none
            without models; ``False``: no torque limit.
        grid_points: Segments of the grid (uniform in s).
        usable_fraction, speed_fraction: See :func:`servo_torque_limits` (the holding torque is
            the largest gravity torque at the grid points): the first timing of servo limits.
        line_passes: With servo models, timings on their torque-speed lines after the first
            (constant torque at a speed cap): each one replaces |qd| in |tau| <= T' (1 - |qd| / w0)
            by its tangent in x = sd^2 at the previous timing's speed, an upper bound, so that each
            is within the line and at least as fast as the one before; the last one is checked
            at 1 kHz against the line. 0: the constant bound only.
        path_speed_limit, path_acceleration_limit: Bounds on sd (1/s) and |sdd| (1/s^2), e.g. a tool
            speed over the path length.
        max_iterations: Timing passes at most (per line pass); after each one the motion is
            sampled at 1 kHz and every broken limit shrunk by its excess.

    Raises:
        TimingError: Bad limits, or a path the limits cannot follow (a torque limit below gravity).
    """
    n = path.n_joints
    if arm is not None and arm.nq != n:
        raise TimingError("path", f"has {n} joints, the arm {arm.nq}")
    if arm is None and (velocity_limit is None or acceleration_limit is None):
        raise TimingError("velocity_limit", "velocity and acceleration limits are needed without an arm")
    vel = _limit(velocity_limit, n, "velocity_limit", arm.velocity_limit if arm is not None else None)
    acc = _limit(acceleration_limit, n, "acceleration_limit", arm.acceleration_limit if arm is not None else None)
    if isinstance(grid_points, bool) or not isinstance(grid_points, int) or grid_points < 2:
        raise TimingError("grid_points", f"expected an integer >= 2, got {grid_points!r}")
    if isinstance(line_passes, bool) or not isinstance(line_passes, int) or line_passes < 0:
        raise TimingError("line_passes", f"expected an integer >= 0, got {line_passes!r}")
    grid = np.linspace(0.0, 1.0, grid_points + 1)
    trq: np.ndarray | None
    servos = torque_limit is None and arm is not None and arm.params.has_servo_models
    vel_first = vel
    if torque_limit is False or (torque_limit is None and not servos):
        trq = None
    elif servos:
        co = _coefficients(arm, path, grid, True)
        trq, vel_first = servo_torque_limits(arm, vel, usable_fraction, speed_fraction, np.abs(co.c).max(axis=0))
    else:
        if arm is None:
            raise TimingError("torque_limit", "needs an arm (its dynamics)")
        trq = _limit(torque_limit, n, "torque_limit", None)
    if not servos:
        co = _coefficients(arm, path, grid, trq is not None)
    xcap = path_speed_limit**2
    args = (arm, co, path, grid, acc, xcap, path_acceleration_limit, max_iterations)
    if not servos or line_passes == 0:
        return _time_checked(*args, vel_first, trq, None, None)  # vel_first: vel, or the servos' speed caps
    # the servo lines: the constant bound, then tangent passes; only the last one is checked at 1 kHz
    # (a reference profile needs no check: the tangent at any speed is an upper bound of the line)
    cap, slope = servo_torque_lines(arm, usable_fraction)
    x, _ = _parametrize(co, grid, vel_first, acc, trq, xcap, path_acceleration_limit)
    for p in range(line_passes):
        r = np.sqrt(np.maximum(x, 0.0))
        r0 = np.maximum(r, max(1e-6 * float(r.max()), 1e-12))
        if p < line_passes - 1:
            x, _ = _parametrize(co, grid, vel, acc, cap, xcap, path_acceleration_limit, "interpolation", slope, r0)
    try:
        timed = _time_checked(*args, vel, cap, slope, r0)
    except TimingError:  # pragma: no cover - the line passes start from a profile within their rows
        return _time_checked(*args, vel_first, trq, None, None)
    timed.iterations += line_passes
    return timed


def _time_checked(
    arm: Arm | None,
    co: _Coefficients,
    path: JointPath,
    grid: np.ndarray,
    acc: np.ndarray,
    xcap: float,
    ucap: float,
    max_iterations: int,
    vel: np.ndarray,
    trq: np.ndarray | None,
    slope: np.ndarray | None,
    r0: np.ndarray | None,
) -> TimedPath:
    """One timing, checked at ``CHECK_HZ`` and timed again with every broken limit shrunk by its excess."""
    v_t, a_t, t_t = vel.copy(), acc.copy(), None if trq is None else trq.copy()
    for it in range(1, max_iterations + 1):
        x, u = _parametrize(co, grid, v_t, a_t, t_t, xcap, ucap, "interpolation", slope, r0)
        timed = TimedPath(path, grid, x, u, _times(grid, x), v_t, a_t, t_t, it, slope)
        rv, ra, rt = _breaks(arm, timed, vel, acc, trq, slope)
        worst = max(float(rv.max()), float(ra.max()), float(rt.max()) if rt is not None else 0.0)
        if worst <= 1.0:
            return timed
        v_t = v_t / np.maximum(rv, 1.0) * np.where(rv > 1.0, 1.0 - 1e-4, 1.0)
        a_t = a_t / np.maximum(ra, 1.0) * np.where(ra > 1.0, 1.0 - 1e-4, 1.0)
        if t_t is not None and rt is not None:
            t_t = t_t / np.maximum(rt, 1.0) * np.where(rt > 1.0, 1.0 - 1e-4, 1.0)
    raise TimingError(
        "path",
        f"the timed motion still breaks a limit by {100 * (worst - 1):.3g} % after {max_iterations} passes; "
        "use more grid_points",
    )


__all__ = [
    "CHECK_HZ",
    "JointPath",
    "TimedPath",
    "TimedSamples",
    "TimingError",
    "servo_torque_limits",
    "servo_torque_lines",
    "time_path",
]
