"""Timed Cartesian motions: a straight line or circular arc of the tool under a chosen time profile.

The geometry and the IK along it come from :func:`arm5_pin.ik.path.cartesian_path` (each sample
seeded by the previous answer, so the arm stays on one branch; jumps, failures and joint-speed
violations reported with their sample and time); the timing from
:class:`arm5_pin.trajectory.TimeScaling` (s(t) from 0 to 1 with a cubic, quintic, trapezoid or
S-curve profile). The joint trajectory interpolates the IK samples with their exact velocities
qd = (dq/ds) s'(t), so it starts and ends at rest whenever the profile does.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> T0 = arm.fk(np.radians([90.0, 80.0, 30.0, -40.0, 90.0]))
    >>> T1 = T0.copy(); T1[2, 3] -= 0.05                      # 5 cm straight down
    >>> motion = plan_cartesian(arm, T0, T1, max_speed=0.05)   # m/s along the line
    >>> motion.ok, round(motion.length, 3), round(motion.trajectory.duration, 3)   # 15/8 L / v_max
    (True, 0.05, 1.875)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..exceptions import InputError
from ..ik.path import PathResult, arc_poses, cartesian_path, line_poses
from ..kinematics.model import Arm
from ..trajectory import PROFILES, SampledTrajectory, TimeScaling, from_samples

#: Samples along the path used to measure its length and rotation.
_LENGTH_SAMPLES = 201


@dataclass
class CartesianMotion:
    """A timed tool path and its joint trajectory.

    Attributes:
        trajectory: Joint trajectory through the IK samples (the trajectory protocol).
        path: IK along the path: ``q``, per-sample results, ``jumps``, ``speed_violations``.
        scaling: The time scaling s(t).
        times: Sample times (s), ``(N,)``.
        length: Length of the tool's path (m).
        rotation: Total rotation of the tool along it (rad).
    """

    trajectory: SampledTrajectory
    path: PathResult
    scaling: TimeScaling
    times: np.ndarray
    length: float
    rotation: float

    @property
    def ok(self) -> bool:
        """Every sample solved within limits and tolerance, no jump, no joint too fast."""
        return self.path.ok

    def summary(self) -> str:
        """One line for a person: length, duration and what the IK along the path found."""
        return (
            f"{self.length:.4g} m, {np.degrees(self.rotation):.3g} deg in {self.trajectory.duration:.4g} s "
            f"({self.scaling.name}): {self.path.summary()}"
        )


def _path_size(poses: np.ndarray) -> tuple[float, float]:
    """Length (m) and accumulated rotation (rad) of a densely sampled pose sequence."""
    dp = np.diff(poses[:, :3, 3], axis=0)
    R = poses[:, :3, :3]
    rel = np.einsum("nji,njk->nik", R[:-1], R[1:])  # R_k^T R_{k+1}
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.linalg.norm(dp, axis=1).sum()), float(np.arccos(cos).sum())


def _positive(value: float, field: str) -> float:
    if not (np.isfinite(value) and value > 0):
        raise InputError(field, f"must be a positive number, got {value!r}")
    return float(value)


def plan_cartesian(
    arm: Arm,
    T_start: object,
    T_end: object,
    *,
    kind: Literal["line", "arc"] = "line",
    via: Sequence[float] | np.ndarray | None = None,
    profile: str = "quintic",
    duration: float | None = None,
    max_speed: float = 0.1,
    max_acceleration: float = 0.5,
    max_angular_speed: float = 1.0,
    max_angular_acceleration: float = 5.0,
    mode: str = "pose",
    orientation: str = "slerp",
    q0: Sequence[float] | np.ndarray | None = None,
    rate_hz: float = 100.0,
) -> CartesianMotion:
    """A straight line (or an arc through ``via``) of the tool from ``T_start`` to ``T_end``, timed.

    Args:
        arm: The arm.
        T_start, T_end: Tool poses (4x4 or ``pin.SE3``, m) at the start and the end.
        kind: ``"line"`` or ``"arc"`` (then ``via``, a point of the arc in m, is required).
        via: See ``kind``.
        profile: Time profile of s(t): ``"cubic"``, ``"quintic"`` (default), ``"trapezoid"`` or
            ``"scurve"``.
        duration: Duration (s); ``None``: the shortest that keeps the tool within the speed and
            acceleration limits below. A given duration must not be shorter than that.
        max_speed, max_acceleration: Limits along the path (m/s, m/s^2).
        max_angular_speed, max_angular_acceleration: Limits of the tool's rotation (rad/s, rad/s^2).
        mode, orientation, q0: As :func:`arm5_pin.ik.path.cartesian_path`.
        rate_hz: IK samples per second along the path (Hz).

    Returns:
        The motion; check ``ok`` (and ``path.summary()``) before sending it anywhere.

    Raises:
        InputError: A bad profile, limit or rate (the field is named); see also
            :func:`~arm5_pin.ik.path.cartesian_path` and :class:`~arm5_pin.trajectory.TimeScaling`.
    """
    if profile not in PROFILES:
        raise InputError("profile", f"expected one of {', '.join(PROFILES)}, got {profile!r}")
    rate_hz = _positive(rate_hz, "rate_hz")
    s_dense = np.linspace(0.0, 1.0, _LENGTH_SAMPLES)
    if kind == "line":
        poses = line_poses(T_start, T_end, s_dense, orientation)  # type: ignore[arg-type]
    elif kind == "arc":
        if via is None:
            raise InputError("via", "an arc needs a via point (m)")
        poses = arc_poses(T_start, T_end, via, s_dense, orientation)  # type: ignore[arg-type]
    else:
        raise InputError("kind", f"expected 'line' or 'arc', got {kind!r}")
    length, rotation = _path_size(poses)
    speeds = [_positive(max_speed, "max_speed"), _positive(max_angular_speed, "max_angular_speed")]
    accels = [
        _positive(max_acceleration, "max_acceleration"),
        _positive(max_angular_acceleration, "max_angular_acceleration"),
    ]
    scaling = TimeScaling.from_limits(
        [length, rotation],
        speeds,
        accels,
        profile=profile,  # type: ignore[arg-type]
        duration=duration,
    )
    T = scaling.duration
    times = np.linspace(0.0, T, max(3, int(np.ceil(T * rate_hz)) + 1))
    ss = scaling.sample(times)
    path = cartesian_path(
        arm,
        T_start,
        T_end,
        ss.s,
        kind=kind,
        via=via,
        mode=mode,  # type: ignore[arg-type]
        orientation=orientation,
        q0=q0,
        times=times,
    )  # type: ignore[arg-type]
    dq_ds = np.gradient(path.q, ss.s, axis=0, edge_order=2)
    trajectory = from_samples(times, path.q, dq_ds * ss.sd[:, None])
    return CartesianMotion(
        trajectory=trajectory, path=path, scaling=scaling, times=times, length=length, rotation=rotation
    )
