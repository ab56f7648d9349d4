"""Trajectory planning in joint space: profiles, synchronised moves, splines, time scalings.

Every trajectory follows one protocol (:class:`Trajectory`): ``duration`` (s), vectorised
``sample(t)`` -> :class:`Samples` ``(t, q, qd, qdd, qddd)`` (rad, rad/s, rad/s^2, rad/s^3),
``resample(rate_hz)`` -> ``(times, q)`` at a servo's update rate with the end point
included, ``to_csv``, ``to_json``, ``metrics()`` and ``plot()``.

Modules:

* :mod:`.polynomial` -- :class:`CubicProfile` (the paper's Eqs. 21-34), :class:`QuinticProfile`;
* :mod:`.seven_segment` -- :class:`TrapezoidProfile` (LSPB), :class:`SCurveProfile` (seven
  segments, jerk-limited), their time-optimal shapes;
* :mod:`.sync` -- :func:`plan_move`: synchronised moves within per-joint limits (from an
  :class:`~arm5_pin.kinematics.model.Arm` or explicit);
* :mod:`.spline` -- :class:`CubicSpline`, :class:`QuinticSpline`, :func:`plan_via` through
  via points; :func:`from_samples` for recorded or Cartesian motions;
* :mod:`.sequence` -- :func:`concatenate` moves (and :func:`hold` pauses) into one trajectory;
* :mod:`.timescaling` -- :class:`TimeScaling`: s(t) from 0 to 1 for moving along a path;
* :mod:`.io` -- resampling times, CSV/JSON export and import;
* :mod:`.metrics` -- :class:`Metrics` (peaks, acceleration jumps) of any trajectory;
* :mod:`.plot` -- :func:`plot_trajectory` (matplotlib, imported on first use).

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> from arm5_pin.trajectory import plan_move
    >>> arm = Arm.default()
    >>> q0 = np.radians([10.0, 30.0, 0.0, 20.0, 90.0])
    >>> qf = np.radians([120.0, 90.0, -45.0, 60.0, 90.0])
    >>> traj = plan_move(q0, qf, profile="scurve", arm=arm)
    >>> t, q = traj.resample(50.0)            # stream at the servos' 50 Hz
    >>> bool(np.allclose(q[-1], qf)), bool(t[-1] == traj.duration)
    (True, True)
"""

from .base import Resampleable, Samples, Trajectory
from .errors import TrajectoryError
from .io import read_csv, resample_times, to_json, write_csv
from .metrics import AccelerationJump, Metrics, compute_metrics
from .piecewise import PiecewisePolynomial, hold
from .plot import plot_trajectory
from .polynomial import CubicProfile, QuinticProfile
from .sequence import TrajectorySequence, concatenate
from .seven_segment import SCurveProfile, TrapezoidProfile, scurve_shape, trapezoid_shape
from .spline import CubicSpline, QuinticSpline, SampledTrajectory, from_samples, plan_via
from .sync import MotionLimits, MovePlanner, minimum_duration, motion_limits, plan_move
from .timescaling import JERK_PER_ACCELERATION, PROFILES, ScalarSamples, TimeScaling

__all__ = [
    "JERK_PER_ACCELERATION",
    "PROFILES",
    "AccelerationJump",
    "CubicProfile",
    "CubicSpline",
    "MotionLimits",
    "Metrics",
    "MovePlanner",
    "PiecewisePolynomial",
    "QuinticProfile",
    "QuinticSpline",
    "Resampleable",
    "SCurveProfile",
    "SampledTrajectory",
    "Samples",
    "ScalarSamples",
    "TimeScaling",
    "TrajectoryError",
    "Trajectory",
    "TrajectorySequence",
    "TrapezoidProfile",
    "compute_metrics",
    "concatenate",
    "from_samples",
    "hold",
    "motion_limits",
    "minimum_duration",
    "plan_move",
    "plan_via",
    "plot_trajectory",
    "read_csv",
    "resample_times",
    "scurve_shape",
    "to_json",
    "trapezoid_shape",
    "write_csv",
]
