"""Can the servos carry it? Torque and current along a trajectory, or at a pose, against the servo models.

:func:`check_torque` samples a trajectory (anything with ``duration`` and ``sample(t)`` giving
``q``, ``qd``, ``qdd``), computes the joint torques it needs (inverse dynamics with the arm's
payload) and compares each joint with what its servo gives at that speed (the linear
torque-speed curve of its :class:`~arm5_pin.description.servos.ServoModel`, times
``usable_fraction``). The margin of a joint is the torque left, as a fraction of its usable stall
torque: 1 at rest without load, 0 at the limit, negative where the servo would stall or is asked
to turn faster than its no-load speed (the torque-speed line continued below zero). The supply current is
the sum of the servos' currents (linear in torque from idle to stall), checked against
``[power] current_a``. Joints without a servo model are not checked.

:func:`check_pose` is the same for holding still at one configuration (gravity alone).

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm, ArmParams
    >>> from arm5_pin.description.servos import servo_model
    >>> from dataclasses import replace
    >>> p = ArmParams.default()
    >>> mg = servo_model("MG996R", 4.8)
    >>> arm = Arm(replace(p, joints=tuple(replace(j, servo_model=mg) for j in p.joints)))
    >>> r = check_pose(arm, np.radians([90.0, 0.0, 0.0, 0.0, 90.0]))     # held straight out
    >>> r.success, r.worst_joint, round(r.margin, 3)                     # 0.83 of 0.92 N m
    (True, 'joint2', 0.097)
    >>> arm.set_payload(0.1)
    >>> check_pose(arm, np.radians([90.0, 0.0, 0.0, 0.0, 90.0])).status   # 1.03 N m: stalls
    <TorqueStatus.STALL: 'stall'>
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np

from .._deprecation import renamed_attribute
from ..exceptions import Arm5Error, InputError
from .rigid_body import gravity_torque, inverse_dynamics

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import Arm

#: Rate (Hz) at which :func:`check_torque` samples a trajectory by default.
CHECK_HZ = 1000.0


class TorqueLimitError(Arm5Error):
    """A motion was refused because a servo would stall or the supply is overloaded.

    Attributes:
        report: The :class:`TorqueReport` (``worst_joint``, ``margin``, ``time``, the samples).
    """

    def __init__(self, message: str, report: TorqueReport) -> None:
        self.report = report
        super().__init__(message)


class TorqueStatus(StrEnum):
    """What a torque check found (a ``str``).

    ``WITHIN``: every checked joint within its servo's torque at every sample and the supply
    within its rating. ``STALL``: some servo would stall (``worst_joint``, ``margin`` < 0).
    ``SUPPLY_LIMIT``: the servos hold, but the peak supply current exceeds ``[power] current_a``.
    ``UNCHECKED``: no joint has a servo model, nothing was checked (counts as success).
    """

    WITHIN = "within"
    STALL = "stall"
    SUPPLY_LIMIT = "supply_limit"
    UNCHECKED = "unchecked"


@dataclass(kw_only=True)
class TorqueReport:
    """What :func:`check_torque` found (built by keyword).

    Attributes:
        status: :class:`TorqueStatus`.
        success: Every checked joint within its servo's torque at every sample, and the supply
            within its rating when ``[power] current_a`` is given (derived: ``within`` or
            ``unchecked``; ``ok`` is its old name).
        worst_joint: Name of the joint with the smallest margin (``None``: no joint has a servo model).
        margin: Its margin: torque left as a fraction of the usable stall torque (< 0: stalls).
        time: When it happens (s).
        t: Sample times (s), ``(N,)``.
        torque: Required joint torques (N m), ``(N, n)``.
        available: What each servo gives at the sample's speed (N m), ``(N, n)``; NaN without a model.
        margins: Per-sample margins, ``(N, n)``; NaN without a model.
        current: Each servo's current (A), ``(N, n)``; 0 without a model.
        supply_current: Sum of the currents (A), ``(N,)``.
        peak_supply_current: Its largest value (A).
        supply_limit: The supply's rated current (A), or ``None``.
        joint_names: The arm's joint names.
        servo_names: Each joint's servo model name (``None`` without one).
    """

    status: TorqueStatus
    worst_joint: str | None
    margin: float
    time: float
    t: np.ndarray
    torque: np.ndarray
    available: np.ndarray
    margins: np.ndarray
    current: np.ndarray
    supply_current: np.ndarray
    peak_supply_current: float
    supply_limit: float | None
    joint_names: list[str]
    servo_names: list[str | None]

    @property
    def success(self) -> bool:
        """The servos carry it and the supply is within its rating (or nothing was checked)."""
        return self.status is TorqueStatus.WITHIN or self.status is TorqueStatus.UNCHECKED

    ok = renamed_attribute("success")

    @property
    def supply_ok(self) -> bool:
        """The peak supply current is within the rating (or no rating is given)."""
        return self.supply_limit is None or self.peak_supply_current <= self.supply_limit

    @property
    def stalls(self) -> bool:
        """Some joint needs more torque than its servo gives."""
        return self.worst_joint is not None and self.margin < 0.0

    def summary(self) -> str:
        """One sentence for a person."""
        if self.worst_joint is None:
            return "no servo models: torque not checked"
        j = self.joint_names.index(self.worst_joint)
        k = int(np.nanargmin(self.margins[:, j]))
        need, have = abs(float(self.torque[k, j])), float(self.available[k, j])
        what = "would stall" if self.margin < 0 else "holds"
        text = (
            f"{self.worst_joint} ({self.servo_names[j]}) {what}: needs {need:.3g} N m at t = {self.time:.3g} s, "
            f"gives {have:.3g} N m (margin {100 * self.margin:.0f} %)"
        )
        if self.supply_limit is not None:
            flag = "within" if self.supply_ok else "over"
            text += f"; peak supply current {self.peak_supply_current:.3g} A, {flag} the {self.supply_limit:g} A rating"
        else:
            text += f"; peak supply current {self.peak_supply_current:.3g} A"
        return text


def _models(arm: Arm) -> list[Any]:
    return arm.params.servo_models


def has_servo_models(arm: Arm) -> bool:
    """Whether the arm's description gives any joint a servo model (then motions are checked)."""
    return arm.params.has_servo_models


def _fraction(usable_fraction: float) -> float:
    f = usable_fraction
    if isinstance(f, bool) or not isinstance(f, int | float) or not (0.0 < f <= 1.0):
        raise InputError("usable_fraction", f"expected a number in (0, 1], got {usable_fraction!r}")
    return float(f)


def torque_report(
    arm: Arm, t: np.ndarray, tau: np.ndarray, qd: np.ndarray, usable_fraction: float = 1.0
) -> TorqueReport:
    """The report of required torques ``tau`` (N m, ``(N, n)``) at joint speeds ``qd`` (rad/s) and times ``t`` (s)."""
    frac = _fraction(usable_fraction)
    models = _models(arm)
    N, n = tau.shape
    available = np.full((N, n), np.nan)
    margins = np.full((N, n), np.nan)
    current = np.zeros((N, n))
    for j, m in enumerate(models):
        if m is None:
            continue
        line = frac * m.stall_torque * (1.0 - np.abs(qd[:, j]) / m.no_load_speed)  # < 0 beyond no-load speed
        available[:, j] = np.maximum(line, 0.0)
        margins[:, j] = (line - np.abs(tau[:, j])) / (frac * m.stall_torque)
        current[:, j] = m.current(tau[:, j])
    supply = current.sum(axis=1)
    limit = arm.params.power.current
    peak = float(supply.max()) if N else 0.0
    if all(m is None for m in models):
        worst, margin, when = None, math.inf, 0.0
    else:
        k, j = np.unravel_index(int(np.nanargmin(margins)), margins.shape)
        worst, margin, when = arm.joint_names[j], float(margins[k, j]), float(t[k])
    if worst is not None and margin < 0.0:
        status = TorqueStatus.STALL
    elif limit is not None and peak > limit:
        status = TorqueStatus.SUPPLY_LIMIT
    else:
        status = TorqueStatus.UNCHECKED if worst is None else TorqueStatus.WITHIN
    return TorqueReport(
        status=status,
        worst_joint=worst,
        margin=margin,
        time=when,
        t=t,
        torque=tau,
        available=available,
        margins=margins,
        current=current,
        supply_current=supply,
        peak_supply_current=peak,
        supply_limit=limit,
        joint_names=list(arm.joint_names),
        servo_names=[None if m is None else m.name for m in models],
    )


def check_torque(arm: Arm, trajectory: Any, *, rate_hz: float = CHECK_HZ, usable_fraction: float = 1.0) -> TorqueReport:
    """Torque and current along ``trajectory``, sampled at ``rate_hz`` (Hz), against the servo models.

    Args:
        arm: The arm (its servo models, payload and ``[power]`` rating are used).
        trajectory: Any trajectory of the package (``duration``, ``sample(t)`` with q, qd, qdd).
        rate_hz: Samples per second (the end point included).
        usable_fraction: The share of each servo's torque-speed curve a motion may use (0 < f <= 1;
            1: up to stall; hobby servos are often sized to carry a third of stall continuously).

    Returns:
        The :class:`TorqueReport`.
    """
    number = isinstance(rate_hz, int | float) and not isinstance(rate_hz, bool)
    if not number or not rate_hz > 0 or not math.isfinite(rate_hz):
        raise InputError("rate_hz", f"expected a positive rate in Hz, got {rate_hz!r}")
    T = float(trajectory.duration)
    t = np.linspace(0.0, T, max(2, int(math.ceil(T * rate_hz)) + 1))
    S = trajectory.sample(t)
    tau = inverse_dynamics(arm, np.asarray(S.q), np.asarray(S.qd), np.asarray(S.qdd))
    return torque_report(arm, t, tau, np.asarray(S.qd), usable_fraction)


def check_samples(arm: Arm, times: np.ndarray, q: np.ndarray, usable_fraction: float = 1.0) -> TorqueReport:
    """Torque and current of sampled setpoints: times ``(N,)`` (s, increasing) and ``q`` ``(N, n)`` (rad).

    Speeds and accelerations are the samples' finite differences (second order inside, first
    order at the ends), as a board that moves through the setpoints sees them.
    """
    t = np.asarray(times, dtype=float)
    Q = np.asarray(q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != arm.nq or t.shape != (Q.shape[0],) or len(t) < 2:
        raise InputError("q", f"expected times (N >= 2,) and q (N, {arm.nq}), got {t.shape} and {Q.shape}")
    if not (np.isfinite(t).all() and np.isfinite(Q).all()) or np.any(np.diff(t) <= 0):
        raise InputError("times", "must be finite and increasing, with finite q")
    qd = np.gradient(Q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    tau = inverse_dynamics(arm, Q, qd, qdd)
    return torque_report(arm, t, tau, qd, usable_fraction)


def check_pose(arm: Arm, q: object, usable_fraction: float = 1.0) -> TorqueReport:
    """Holding still at ``q`` (rad): gravity torque (with the payload) against the servos' stall torque."""
    qq = arm.check_q(q)
    tau = gravity_torque(arm, qq)[None]
    return torque_report(arm, np.zeros(1), tau, np.zeros_like(tau), usable_fraction)


def require_torque(arm: Arm, trajectory: Any, what: str, usable_fraction: float = 1.0) -> TorqueReport:
    """:func:`check_torque`, raising :class:`TorqueLimitError` (naming the joint) unless it succeeds."""
    report = check_torque(arm, trajectory, usable_fraction=usable_fraction)
    if not report.success:
        hint = " (pass torque_check=False to plan it anyway)"
        raise TorqueLimitError(f"{what}: {report.summary()}{hint}", report)
    return report


__all__ = [
    "CHECK_HZ",
    "check_samples",
    "TorqueLimitError",
    "TorqueReport",
    "TorqueStatus",
    "check_pose",
    "check_torque",
    "has_servo_models",
    "require_torque",
    "torque_report",
]
