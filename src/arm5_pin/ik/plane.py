"""The arm's plane: where the approach of the paper's structure lies, the roll that puts a roll axis in it.

The approach axis of an arm with a base yaw, three parallel pitch axes and a roll lies in the
vertical plane of the arm through the tool position: through the base axis, or at the lateral
offset ``lat`` (d4, m) of the pitch axes from it (then two yaws give two planes). Everything here
is in the canonical DH frames (see :class:`~arm5_pin.ik.analytic.AnalyticIK`): the angle of an
approach out of that plane (:func:`plane_error`, the *axis error*), and, for a tool whose
approach axis or point sits off the roll axis, the roll angles about the approach at which the
chain's roll axis lies in the plane through the wrist (:func:`sweep_basis`, :func:`roll_angles`).
"""

from __future__ import annotations

import math

import numpy as np

from .closed_form import LATERAL_EPS, NEAR_AXIS
from .frames import roll_reference

_TWO_PI = 2.0 * math.pi
#: Roll angles (about the approach) sampled when the tool sits off the roll axis (see roll_angles).
_SWEEP = 48


def sweep_basis(
    p: np.ndarray, a: np.ndarray, base_inv: np.ndarray, tool_inv: np.ndarray, Ra: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The canonical roll axis z5 and wrist position p5 as functions of the roll angle phi about
    the approach ``a`` (base frame) at the tool position ``p`` (m): ``z5 = Z @ (cos phi, sin phi, 1)``,
    ``p5 = P @ (cos phi, sin phi, 1)`` (the tool's approach frame turns about ``a``; both move on
    ellipses). ``base_inv``, ``tool_inv``: the inverses of the structure's base and tool transforms
    (4x4); ``Ra``: the tool's approach frame (:func:`~arm5_pin.ik.frames.approach_frame`)."""
    ref = roll_reference(a)
    side = np.cross(a, ref)
    x_c, x_s = ref, side  # x(phi) = cos ref + sin side, y = a x x(phi)
    y_c, y_s = np.cross(a, ref), np.cross(a, side)
    Bi, Ti = base_inv, tool_inv
    # the tool rotation is F Ra^T (F = [x, y, a]): its product with a vector v is
    # F (Ra^T v) = x u0 + y u1 + a u2
    uz = Ra.T @ Ti[:3, 2]
    ut = Ra.T @ Ti[:3, 3]
    B = Bi[:3, :3]
    Z = B @ np.column_stack((x_c * uz[0] + y_c * uz[1], x_s * uz[0] + y_s * uz[1], a * uz[2]))
    P = B @ np.column_stack((x_c * ut[0] + y_c * ut[1], x_s * ut[0] + y_s * ut[1], a * ut[2] + p))
    P[:, 2] += Bi[:3, 3]
    return Z, P


def roll_angles(basis: tuple[np.ndarray, np.ndarray], lat: float) -> list[float]:
    """The roll angles (rad) about the approach at which the roll axis lies in the arm's plane
    through the wrist (sign changes of its out-of-plane component over :data:`_SWEEP` angles, then
    secant steps), for each yaw candidate; where none does, the angle that comes nearest; ``[]``
    where no yaw candidate exists at any angle. ``basis``: :func:`sweep_basis`."""
    phis = np.linspace(0.0, _TWO_PI, _SWEEP, endpoint=False)
    g = _plane_offsets(basis, lat, phis)  # (2, k): out-of-plane component per yaw candidate
    starts: list[float] = []
    for b in range(g.shape[0]):
        gb = g[b]
        nxt = np.roll(gb, -1)
        crossing = np.isfinite(gb) & np.isfinite(nxt) & ((gb <= 0.0) != (nxt <= 0.0))
        for i in np.flatnonzero(crossing):
            t0, t1 = phis[i], phis[i] + _TWO_PI / _SWEEP
            starts.append(_secant(basis, lat, b, t0, t1, float(gb[i]), float(nxt[i])))
    if not starts:  # no angle puts the roll axis into the plane: the nearest one
        if not np.isfinite(g).any():
            return []
        starts.append(float(phis[int(np.nanargmin(np.nanmin(np.abs(g), axis=0)))]))
    return starts


def _plane_offsets(basis: tuple[np.ndarray, np.ndarray], lat: float, phis: np.ndarray) -> np.ndarray:
    """Signed out-of-plane component of the canonical roll axis at the roll angles ``phis`` about the
    approach (see :func:`sweep_basis`), per yaw candidate: ``(2, k)``, NaN where a candidate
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


def plane_error(position: np.ndarray, approach: np.ndarray, lat: float) -> float:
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
