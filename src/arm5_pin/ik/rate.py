"""Resolved-rate (differential) inverse kinematics: joint rates for a wanted tool twist.

The inverse of the paper's velocity kinematics v = J(q) qd (Eq. 11), on the tool Jacobian of
Pinocchio (``LOCAL_WORLD_ALIGNED``: tool origin, base axes; rows linear then angular), with the
same task selection as :func:`arm5_pin.ik.solve.solve_ik`:

=================  ==================================================  ======
mode               rows of the task Jacobian A (twist rows b)          rows
=================  ==================================================  ======
``position``       Jv (v)                                              3
``position+axis``  Jv (v); x^T Jw, y^T Jw (x . w, y . w): the approach  5
                   axis turns, the roll about it is free
``pose``           Jv (v); w_o Jw (w_o w), least squares               6
=================  ==================================================  ======

(x, y: the axes perpendicular to the tool frame's approach axis, x and y of ``tool0`` for the
paper's arm; w_o: ``orientation_weight``, m/rad). The rates are damped least
squares with the damping switched on near singularities only (Nakamura and Hanafusa)::

    qd = A^T (A A^T + lambda^2 I)^-1 b,   lambda^2 = (1 - (sigma_min / eps)^2) lambda_max^2 if sigma_min < eps

Joints at a limit that the motion would push further are frozen (column removed) when ``q`` is
given with ``dt``; then the whole vector is scaled down uniformly (direction kept) so that no
joint exceeds its speed limit. The result says how much was scaled and what was blocked; a
jogging loop (gamepad, keyboard) calls :func:`jog_step` at its control rate, and
:func:`turn_rates` to turn the tool with its point held. Both solve with the one damped least
squares of this module (:func:`damped_least_squares`).

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> q = np.radians([60.0, 70.0, 40.0, -30.0, 90.0])
    >>> r = resolved_rate(arm, q, [0.02, 0.0, 0.0], mode="position")   # 2 cm/s along x
    >>> bool(np.allclose(arm.jacobian(q)[:3] @ r.qd, [0.02, 0.0, 0.0]))
    True
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from .. import _validate
from ..kinematics.model import Arm
from .analytic import approach_frame
from .result import IKInputError, Mode
from .targets import MAX_WEIGHT, reference


class RateStatus(StrEnum):
    """How a resolved-rate step went (a ``str``), the first that applies in this order.

    ``BLOCKED``: a joint at a limit was frozen (``blocked``). ``DAMPED``: near a singularity the
    damping bent the answer away from the twist. ``SCALED``: the twist was followed at a lower
    speed (``scale`` < 1) to keep every joint within its speed limit. ``TRACKED``: none of these.
    """

    TRACKED = "tracked"
    SCALED = "scaled"
    DAMPED = "damped"
    BLOCKED = "blocked"


@dataclass(kw_only=True)
class RateResult:
    """Joint rates from :func:`resolved_rate` (built by keyword).

    Attributes:
        qd: Joint rates (rad/s), within the speed limits.
        scale: Factor (0..1] applied to the twist to respect the speed limits (1: none).
        twist: The tool twist these rates produce, (vx, vy, vz, wx, wy, wz) (m/s, rad/s).
        task_error: Norm of the task rows not met (after scaling back), m/s-equivalent.
        sigma_min: Smallest singular value of the task Jacobian (m/rad, weighted rows).
        damped: Whether damping was active (near a singularity).
        blocked: Joints (0-based) frozen because they sit at a limit and would move past it.
        status: :class:`RateStatus` (derived). success: the rates follow the twist, at its speed
            or slower (``tracked`` or ``scaled``; derived).
    """

    qd: np.ndarray
    scale: float
    twist: np.ndarray
    task_error: float
    sigma_min: float
    damped: bool
    blocked: tuple[int, ...] = ()

    @property
    def status(self) -> RateStatus:
        """:class:`RateStatus` from ``blocked``, ``damped`` and ``scale``."""
        if self.blocked:
            return RateStatus.BLOCKED
        if self.damped:
            return RateStatus.DAMPED
        return RateStatus.SCALED if self.scale < 1.0 else RateStatus.TRACKED

    @property
    def success(self) -> bool:
        """No joint blocked, no damping: the rates follow the twist (perhaps slower, ``scale``)."""
        return not self.blocked and not self.damped


def _vec(x: object, n: int, name: str) -> np.ndarray:
    return _validate.vector(x, name, n, error=IKInputError)


def resolved_rate(
    arm: Arm,
    q: Sequence[float] | np.ndarray,
    linear: Sequence[float] | np.ndarray,
    angular: Sequence[float] | np.ndarray | None = None,
    mode: Mode | str = "pose",
    *,
    dt: float | None = None,
    eps: float = 0.005,
    lambda_max: float = 0.02,
    orientation_weight: float = 0.1,
    velocity_limit: np.ndarray | None = None,
) -> RateResult:
    """Joint rates (rad/s) for a tool twist: linear (m/s) and angular (rad/s) velocity in ``base_link`` axes.

    Args:
        arm: The arm.
        q: Current joint angles (rad).
        linear: Wanted tool velocity (m/s), 3 numbers.
        angular: Wanted angular velocity (rad/s), 3 numbers; default zero. Ignored in
            ``position`` mode; in ``position+axis`` mode its component about the approach is.
        mode: ``"position"``, ``"position+axis"`` or ``"pose"``.
        dt: Control period (s). With it, joints that would cross a limit within ``dt`` are
            frozen first.
        eps: Singular-value threshold below which damping starts (m/rad).
        lambda_max: Damping at a singularity (m/rad).
        orientation_weight: Weight of the angular rows in ``pose`` mode (m/rad).
        velocity_limit: Joint speed limits (rad/s), default ``arm.velocity_limit``.

    Raises:
        IKInputError, ConfigurationError: Bad mode, twist or ``q`` (the field is named).
    """
    mode = Mode.parse(mode)
    q = reference(arm, q, "q")
    v = _vec(linear, 3, "linear")
    w = np.zeros(3) if angular is None else _vec(angular, 3, "angular")
    vmax = arm.velocity_limit if velocity_limit is None else _vec(velocity_limit, arm.nq, "velocity_limit")
    if np.any(vmax <= 0.0):
        raise IKInputError("velocity_limit", f"must be positive, got {vmax.tolist()}")
    if dt is not None:
        dt = _validate.positive(dt, "dt", error=IKInputError, unit="s")
    eps = _validate.positive(eps, "eps", error=IKInputError, unit="m/rad")
    lambda_max = _validate.positive(lambda_max, "lambda_max", error=IKInputError, unit="m/rad")
    orientation_weight = _validate.positive(
        orientation_weight, "orientation_weight", error=IKInputError, unit="m/rad", maximum=MAX_WEIGHT
    )
    J = arm.jacobian(q)
    Jv, Jw = J[:3], J[3:]
    if mode == "position":
        A, b = Jv, v
    elif mode == "position+axis":
        R = arm.fk(q)[:3, :3] @ approach_frame(arm.approach_axis)  # the approach frame: z = approach
        x, y = R[:, 0], R[:, 1]
        A = np.vstack((Jv, x @ Jw, y @ Jw))
        b = np.concatenate((v, [x @ w, y @ w]))
    else:
        A = np.vstack((Jv, orientation_weight * Jw))
        b = np.concatenate((v, orientation_weight * w))

    # joints that cannot move the task at all (the roll in position modes) stay still; leaving
    # their zero columns out keeps sigma_min meaningful
    free = np.linalg.norm(A, axis=0) > 1e-9
    blocked: list[int] = []
    for _ in range(arm.nq):
        qd, sigma_min, damped = _dls(A[:, free], b, eps, lambda_max)
        full = np.zeros(arm.nq)
        full[free] = qd
        if dt is None:
            break
        nxt = q + full * dt
        out = free & (((nxt < arm.lower) & (full < 0.0)) | ((nxt > arm.upper) & (full > 0.0)))
        if not out.any():
            break
        # freeze the joints that would cross a limit, re-solve with the others
        for j in np.flatnonzero(out):
            free[j] = False
            blocked.append(int(j))
        if not free.any():
            full = np.zeros(arm.nq)
            break
    qd = full
    ratio = np.max(np.abs(qd) / vmax)
    scale = 1.0 if ratio <= 1.0 else 1.0 / float(ratio)
    qd = qd * scale
    twist = J @ qd
    task_error = float(np.linalg.norm(A @ qd - scale * b)) / scale if scale > 0 else 0.0
    return RateResult(
        qd=qd,
        scale=scale,
        twist=twist,
        task_error=task_error,
        sigma_min=sigma_min,
        damped=damped,
        blocked=tuple(sorted(blocked)),
    )


def damped_least_squares(A: np.ndarray, b: np.ndarray, damping: float) -> np.ndarray:
    """The ``x`` that minimises ``|A x - b|^2 + damping^2 |x|^2``: ``A^T (A A^T + damping^2 I)^-1 b``
    (through the SVD of ``A``; ``damping`` > 0 where ``A`` may be rank deficient)."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    return _damped(U, s, Vt, b, damping**2)


def _damped(U: np.ndarray, s: np.ndarray, Vt: np.ndarray, b: np.ndarray, lam2: float) -> np.ndarray:
    return Vt.T @ ((s / (s * s + lam2)) * (U.T @ b))


def _dls(A: np.ndarray, b: np.ndarray, eps: float, lam_max: float) -> tuple[np.ndarray, float, bool]:
    """Damped least-squares solution of A x = b with singular-value-dependent damping."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    sigma_min = float(s[-1]) if s.size else 0.0
    lam2 = (1.0 - (sigma_min / eps) ** 2) * lam_max**2 if sigma_min < eps else 0.0
    return _damped(U, s, Vt, b, lam2), sigma_min, lam2 > 0.0


def turn_rates(
    arm: Arm,
    q: Sequence[float] | np.ndarray,
    omega: Sequence[float] | np.ndarray,
    hold: Sequence[float] | np.ndarray | None = None,
    *,
    dt: float,
    point_weight: float = 100.0,
    damping: float = 0.05,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint rates (rad/s) that turn the tool as near to ``omega`` (rad/s, ``base_link`` axes)
    as the arm can with the tool point held, and the angular velocity they give (rad/s).

    :func:`damped_least_squares` on the angular rows and the linear rows, the linear rows
    weighted by ``point_weight`` (1/m: 1 mm weighs as 0.1 rad at 100) so that the tool point
    stays (``hold``: a linear velocity (m/s) the point should have instead, e.g. to undo
    drift). The constant ``damping`` keeps the rates small near a singularity, where turning
    with the point held would need fast joints. Joints that would be outside a limit after
    ``dt`` (s) are frozen first. An arm with fewer than six joints cannot turn the tool about
    every axis with the point held: the part it cannot make is left out.

    Example:
        >>> import numpy as np
        >>> from arm5_pin import Arm
        >>> arm = Arm.default()
        >>> q = np.radians([90.0, 60.0, -30.0, 45.0, 90.0])
        >>> qd, w = turn_rates(arm, q, [0.0, 0.0, 0.2], dt=0.02)  # about the base z axis
        >>> bool(np.linalg.norm(arm.jacobian(q)[:3] @ qd) < 1e-3)  # the tool point stays
        True
    """
    q = reference(arm, q, "q")
    w = _vec(omega, 3, "omega")
    v = np.zeros(3) if hold is None else _vec(hold, 3, "hold")
    J = arm.jacobian(q)
    A = np.vstack((point_weight * J[:3], J[3:]))
    b = np.concatenate((point_weight * v, w))
    free = np.ones(arm.nq, bool)
    qd = np.zeros(arm.nq)
    for _ in range(arm.nq):
        qd = np.zeros(arm.nq)
        if not free.any():
            break
        qd[free] = damped_least_squares(A[:, free], b, damping)
        nxt = q + qd * dt
        out = free & ((nxt < arm.lower) | (nxt > arm.upper))
        if not out.any():
            break
        free &= ~out
    return qd, J[3:] @ qd


def jog_step(
    arm: Arm,
    q: Sequence[float] | np.ndarray,
    linear: Sequence[float] | np.ndarray,
    angular: Sequence[float] | np.ndarray | None = None,
    dt: float = 0.02,
    mode: Mode | str = "position",
    **kwargs: object,
) -> tuple[np.ndarray, RateResult]:
    """One jogging step: ``q + qd dt`` (rad), clipped to the limits, and the rates used.

    ``mode`` defaults to ``position`` (the tool moves, its orientation follows). Keyword
    arguments go to :func:`resolved_rate`.
    """
    dt = _validate.positive(dt, "dt", error=IKInputError, unit="s")
    r = resolved_rate(arm, q, linear, angular, mode, dt=dt, **kwargs)  # type: ignore[arg-type]
    q_next = np.clip(reference(arm, q, "q") + r.qd * dt, arm.lower, arm.upper)
    return q_next, r
