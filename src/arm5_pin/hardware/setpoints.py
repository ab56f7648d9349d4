"""The checks every driver runs on a trajectory before it streams the first setpoint.

:meth:`~arm5_pin.hardware.driver.ServoDriver.stream` takes a trajectory (resampled at the
stream's rate) or ``(times s, q rad)`` samples. Before anything is sent, a driver checks the
rate (:func:`check_rate`), reads the samples (:func:`samples`), checks each sample against its
joint limits (its own conversion to servo units), then the joint speeds, the collisions and the
predicted supply current (:func:`check_motion`). Each driver raises its own typed errors; the
checks are the same for every kind of hardware.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from .._query import CollisionQuery, as_query
from .._validate import positive
from ..description.params import ArmParams
from ..exceptions import InputError
from ..trajectory import Resampleable
from .bridge_errors import SupplyLimitError

if TYPE_CHECKING:
    from ..kinematics.model import Arm

#: Relative margin on the joint speed limit when checking a streamed trajectory.
SPEED_MARGIN = 0.02
#: Setpoint rates a driver streams at (Hz); a board also needs 1/rate <= its watchdog.
RATE_RANGE_HZ = (1.0, 1000.0)


def check_rate(rate_hz: object, error: type[InputError]) -> float:
    """``rate_hz`` (Hz) as a float inside :data:`RATE_RANGE_HZ`.

    Raises:
        InputError: (``error``) Not a number, or outside the range (field ``rate_hz``).
    """
    rate = positive(rate_hz, "rate_hz", error=error, unit="Hz", maximum=RATE_RANGE_HZ[1])
    if rate < RATE_RANGE_HZ[0]:
        raise error("rate_hz", f"must be >= {RATE_RANGE_HZ[0]:g} Hz, got {rate:g}")
    return rate


def samples(
    trajectory: object, rate_hz: float, n_joints: int, error: type[InputError]
) -> tuple[np.ndarray, np.ndarray]:
    """``(times (N,) s, q (N, n) rad)`` of a trajectory resampled at ``rate_hz`` (Hz), or of a
    ``(times, q)`` pair, with finite, increasing times.

    Raises:
        InputError: (``error``) Neither a trajectory nor a pair, wrong shapes, or times that are
            not finite and increasing (field ``trajectory`` or ``times``).
    """
    if isinstance(trajectory, Resampleable):
        times, q = trajectory.resample(rate_hz)
    elif isinstance(trajectory, tuple | list) and len(trajectory) == 2:
        times, q = trajectory
    else:
        what = type(trajectory).__name__
        raise error("trajectory", f"expected a Trajectory or a (times, q) pair, got {what}")
    try:
        times = np.asarray(times, dtype=float)
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError) as exc:
        raise error("trajectory", f"times and q must be arrays of numbers: {exc}") from exc
    if q.ndim != 2 or times.shape != (q.shape[0],) or q.shape[0] == 0:
        raise error("trajectory", f"expected times (N,) and q (N, {n_joints}), got {times.shape} and {q.shape}")
    if not np.isfinite(times).all() or np.any(np.diff(times) <= 0):
        raise error("times", "must be finite and increasing")
    return times, q


def check_motion(
    trajectory: object,
    times: np.ndarray,
    q: np.ndarray,
    *,
    params: ArmParams,
    names: Sequence[str],
    velocity: np.ndarray,
    check_speed: bool,
    checker: CollisionQuery | None,
    force: object,
    arm: Callable[[], Arm],
    speed_error: type[InputError],
    input_error: type[InputError],
) -> None:
    """The checks of samples inside their joint limits: (``check_speed``) each joint's speed
    ``|q[k+1] - q[k]| / (t[k+1] - t[k])`` against ``velocity`` (rad/s, with
    :data:`SPEED_MARGIN`); with ``checker``, the motion in the checker's scene (a trajectory as
    itself, samples as the straight joint-space lines between them); unless ``force``, the
    predicted peak supply current against ``[power] current_a`` when the description has
    servo models and a supply rating (``arm`` gives the arm's model).

    Raises:
        InputError: (``speed_error``) A joint too fast (field: the joint's name);
            (``input_error``) ``force`` not a bool, or ``checker`` not a collision query.
        CollisionError: With ``checker``, the motion collides.
        SupplyLimitError: The predicted peak supply current exceeds the rating.
    """
    if check_speed and len(times) > 1:
        speed = np.abs(np.diff(q, axis=0)) / np.diff(times)[:, None]
        over = speed > velocity * (1 + SPEED_MARGIN)
        if over.any():
            k, j = map(int, np.argwhere(over)[0])
            raise speed_error(
                names[j],
                f"needs {speed[k, j]:.3g} rad/s at t = {times[k]:.3f} s, the limit is {velocity[j]:.3g} rad/s",
            )
    if not isinstance(force, bool):
        raise input_error("force", f"expected True or False, got {force!r}")
    if checker is not None:
        motion = trajectory if hasattr(trajectory, "sample") and hasattr(trajectory, "duration") else q
        as_query(checker, "checker", input_error).require_free(motion, "stream")
    if not force and params.power.current is not None and params.has_servo_models and len(times) > 1:
        check_supply_current(arm(), times, q)


def check_supply_current(arm: Arm, times: np.ndarray, q: np.ndarray) -> None:
    """Refuse samples whose predicted peak supply current exceeds ``[power] current_a``.

    Raises:
        SupplyLimitError: Names the time and the current (A).
    """
    from ..dynamics.check import check_samples

    report = check_samples(arm, times, q)
    if not report.supply_ok:
        k = int(np.argmax(report.supply_current))
        raise SupplyLimitError(
            f"the servos would draw {report.peak_supply_current:.3g} A at t = {times[k]:.3f} s, over the "
            f"supply's {report.supply_limit:g} A ([power] current_a): slow the motion down, or force it "
            "(force=True, arm5 stream --force)",
            report,
        )


__all__ = ["RATE_RANGE_HZ", "SPEED_MARGIN", "check_motion", "check_rate", "check_supply_current", "samples"]
