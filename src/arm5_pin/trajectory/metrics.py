"""Metrics of any trajectory: peak velocity, acceleration, jerk and acceleration jumps.

:func:`compute_metrics` takes any object that follows the trajectory protocol (``duration``,
``n_joints``, ``sample(t)``, ``breakpoints()``); piecewise polynomials and sequences also give
their one-sided limits, so their jumps are exact.
:meth:`~arm5_pin.trajectory.base.Trajectory.metrics` calls it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from .errors import check_count, check_nonnegative, check_positive, check_trajectory


class AccelerationJump(NamedTuple):
    """A step in one joint's acceleration at time ``t`` (s): ``size`` = a(t+) - a(t-) (rad/s^2).

    ``joint`` counts from 0. At ``t = 0`` the acceleration before is taken as 0 (the arm held
    still before the motion), at ``t = duration`` the acceleration after is 0.
    """

    t: float
    joint: int
    size: float


@dataclass(frozen=True)
class Metrics:
    """Peaks and acceleration jumps of a trajectory, per joint.

    Attributes:
        duration: Length of the motion (s).
        peak_velocity: max |qd| per joint (rad/s), ``(n,)``.
        peak_acceleration: max |qdd| per joint (rad/s^2).
        peak_jerk: max |qddd| per joint (rad/s^3) away from the acceleration jumps (where the
            jerk is an impulse; see ``acceleration_jumps``).
        start_acceleration_jump: a(0+) - 0 per joint (rad/s^2): the step when a motion starts
            from rest. The paper's cubic gives 6 (qf - q0) / tf^2 here.
        end_acceleration_jump: 0 - a(T-) per joint (rad/s^2).
        max_acceleration_jump: largest |step| in each joint's acceleration, the start and end
            included (rad/s^2); 0 for a C2 motion that starts and ends at rest.
        acceleration_jumps: every step larger than 1e-9 rad/s^2, as ``(t, joint, size)``.
    """

    duration: float
    peak_velocity: np.ndarray
    peak_acceleration: np.ndarray
    peak_jerk: np.ndarray
    start_acceleration_jump: np.ndarray
    end_acceleration_jump: np.ndarray
    max_acceleration_jump: np.ndarray
    acceleration_jumps: list = field(default_factory=list)

    def within(
        self,
        velocity_limit: object = None,
        acceleration_limit: object = None,
        jerk_limit: object = None,
        rtol: float = 1e-9,
    ) -> bool:
        """Whether every peak is within its limit (rad/s, rad/s^2, rad/s^3; ``None``: not checked)."""
        n = self.peak_velocity.shape[0]
        rtol = check_nonnegative(rtol, "rtol")
        ok = True
        for peak, lim, name in (
            (self.peak_velocity, velocity_limit, "velocity_limit"),
            (self.peak_acceleration, acceleration_limit, "acceleration_limit"),
            (self.peak_jerk, jerk_limit, "jerk_limit"),
        ):
            if lim is not None:
                ok &= bool((peak <= check_positive(lim, name, n) * (1.0 + rtol)).all())
        return ok

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict with units in the keys."""
        return {
            "duration_s": self.duration,
            "peak_velocity_rad_s": self.peak_velocity.tolist(),
            "peak_acceleration_rad_s2": self.peak_acceleration.tolist(),
            "peak_jerk_rad_s3": self.peak_jerk.tolist(),
            "start_acceleration_jump_rad_s2": self.start_acceleration_jump.tolist(),
            "end_acceleration_jump_rad_s2": self.end_acceleration_jump.tolist(),
            "max_acceleration_jump_rad_s2": self.max_acceleration_jump.tolist(),
            "acceleration_jumps": [
                {"t_s": j.t, "joint": j.joint + 1, "size_rad_s2": j.size} for j in self.acceleration_jumps
            ],
        }


def jumps_from_one_sided(traj: Any, tol: float = 1e-9) -> list[AccelerationJump]:
    """Acceleration steps of ``traj`` at its breakpoints from its one-sided limits.

    ``traj`` must offer ``breakpoints()`` and ``sample_one_sided(t, side)``. The motion is
    taken as preceded and followed by standing still (acceleration 0).
    """
    tb = traj.breakpoints()
    left = traj.sample_one_sided(tb, "left").qdd
    right = traj.sample_one_sided(tb, "right").qdd
    left[0] = 0.0
    right[-1] = 0.0
    jump = right - left
    out = [
        AccelerationJump(float(tb[i]), int(j), float(jump[i, j]))
        for i, j in zip(*np.nonzero(np.abs(jump) > tol), strict=True)
    ]
    return sorted(out)


def metric_times(traj: Any, samples_per_segment: int = 256) -> np.ndarray:
    """Dense sample times (s): ``samples_per_segment`` per interval between breakpoints.

    With many intervals fewer are taken (at least 8 each, about 250 000 in all).
    """
    tb = np.asarray(traj.breakpoints(), dtype=np.float64)
    tb = tb[(tb >= 0.0) & (tb <= traj.duration)]
    tb = np.unique(np.concatenate([tb, [0.0, traj.duration]]))
    # long trajectories (many segments, e.g. from recorded samples): at most ~250k points
    per = max(8, min(int(samples_per_segment), 250_000 // max(tb.size - 1, 1)))
    u = np.linspace(0.0, 1.0, per + 1)
    t = (tb[:-1, None] + np.diff(tb)[:, None] * u[None, :]).ravel()
    return t


def compute_metrics(traj: Any, samples_per_segment: int = 256) -> Metrics:
    """:class:`Metrics` of ``traj``.

    Peaks of a piecewise polynomial are exact (its ``extrema_of``: every segment at its ends
    and at the roots of its derivative). For other trajectories they come from dense samples
    (``samples_per_segment`` per interval between breakpoints, both one-sided limits at every
    breakpoint when the trajectory offers them). The jumps are exact for piecewise polynomials
    and sequences of them (their one-sided limits at the breakpoints); for other trajectories
    only the start and end steps are reported.
    """
    check_trajectory(traj)
    per = check_count(samples_per_segment, "samples_per_segment", minimum=1)
    n = traj.n_joints
    if hasattr(traj, "extrema_of"):
        peak_v, peak_a, peak_j = (e.peak() for e in traj.extrema_of((1, 2, 3)))
    else:
        s = traj.sample(metric_times(traj, per))
        qd, qdd, qddd = np.abs(s.qd), np.abs(s.qdd), np.abs(s.qddd)
        if hasattr(traj, "sample_one_sided"):
            tb = traj.breakpoints()
            left = traj.sample_one_sided(tb, "left")
            right = traj.sample_one_sided(tb, "right")
            qd = np.vstack([qd, np.abs(left.qd), np.abs(right.qd)])
            qdd = np.vstack([qdd, np.abs(left.qdd), np.abs(right.qdd)])
            qddd = np.vstack([qddd, np.abs(left.qddd), np.abs(right.qddd)])
        peak_v, peak_a, peak_j = qd.max(axis=0), qdd.max(axis=0), qddd.max(axis=0)
    if hasattr(traj, "acceleration_jumps"):
        tb = traj.breakpoints()
        jumps = traj.acceleration_jumps()
        start = traj.sample_one_sided(tb[:1], "right").qdd[0].copy()
        end = -traj.sample_one_sided(tb[-1:], "left").qdd[0]
        biggest = np.zeros(n)
        for j in jumps:
            biggest[j.joint] = max(biggest[j.joint], abs(j.size))
    else:
        start = traj.sample(0.0).qdd
        end = -traj.sample(traj.duration).qdd
        jumps = [AccelerationJump(0.0, j, float(start[j])) for j in range(n) if abs(start[j]) > 1e-9]
        jumps += [AccelerationJump(float(traj.duration), j, float(end[j])) for j in range(n) if abs(end[j]) > 1e-9]
        biggest = np.maximum(np.abs(start), np.abs(end))
    return Metrics(
        duration=float(traj.duration),
        peak_velocity=peak_v,
        peak_acceleration=peak_a,
        peak_jerk=peak_j,
        start_acceleration_jump=start,
        end_acceleration_jump=end,
        max_acceleration_jump=biggest,
        acceleration_jumps=list(jumps),
    )
