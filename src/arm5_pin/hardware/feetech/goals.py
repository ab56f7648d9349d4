"""The goal block of the STS3215: goal position, goal time and goal speed written to every
servo in one SYNC_WRITE, and the setpoint rate the line carries with it."""

from __future__ import annotations

import math

import numpy as np

from .protocol import FEEDBACK_SIZE, STS3215, TICKS_PER_TURN, encode_value

R = STS3215
#: The goal block of one SYNC_WRITE: goal position, goal time, goal speed (42..47).
GOAL_START, GOAL_SIZE = R["goal_position"].address, 6
#: Largest goal speed the STS3215 takes (tick/s).
MAX_SPEED_TICKS = 3400


def goal_block(goal: float, speed: float) -> bytes:
    """The goal block of one servo: goal position ``goal`` (unwrapped ticks, sent modulo one
    turn), goal time 0 and goal speed ``speed`` (tick/s, rounded up, 1..:data:`MAX_SPEED_TICKS`)."""
    tick = int(goal % TICKS_PER_TURN)
    spd = int(min(MAX_SPEED_TICKS, max(1, math.ceil(speed))))
    return b"".join(
        (
            encode_value(R["goal_position"], tick),
            encode_value(R["goal_time"], 0),
            encode_value(R["goal_speed"], spd),
        )
    )


def line_rate_hz(n_servos: int, baud: int, feedback: bool = True) -> float:
    """The highest setpoint rate (Hz) the line carries: one SYNC_WRITE of goals (and one SYNC_READ
    of the feedback block with its answers) per setpoint, 10 bits per byte, no gaps.

    Example:
        >>> round(line_rate_hz(6, 1_000_000))
        526
    """
    write = 8 + n_servos * (1 + GOAL_SIZE)
    read = (8 + n_servos) + n_servos * (6 + FEEDBACK_SIZE) if feedback else 0
    return baud / 10.0 / (write + read)


def setpoint_speed(
    goal: np.ndarray, prev: np.ndarray, dt: float, vmax: np.ndarray, here: np.ndarray | None = None
) -> np.ndarray:
    """Each joint's goal speed (tick/s) for a setpoint ``goal`` ``dt`` s after ``prev``
    (unwrapped ticks): the setpoints' own speed with a quarter to spare, and at least what takes
    a joint that lags behind (``here``, the last measured position) to the goal in ``dt``; at
    most the joint's speed limit ``vmax`` (tick/s). The servos then move from setpoint to
    setpoint as the setpoints do, and a joint that lags catches up (a repeated last setpoint is
    reached, not crawled to)."""
    need = np.abs(goal - prev) / dt * 1.25
    if here is not None:
        need = np.maximum(need, np.abs(goal - here) / dt)
    return np.minimum(np.maximum(need, 1.0), vmax)


def move_speed(goal: np.ndarray, here: np.ndarray, duration: float, vmax: np.ndarray) -> np.ndarray:
    """Each joint's goal speed (tick/s) that takes it from ``here`` to ``goal`` (ticks) in
    ``duration`` s (0: at once), at least 1, at most ``vmax`` (tick/s)."""
    need = np.abs(goal - here) / duration if duration > 0 else vmax
    return np.minimum(np.maximum(need, 1.0), vmax)


__all__ = ["GOAL_SIZE", "GOAL_START", "MAX_SPEED_TICKS", "goal_block", "line_rate_hz", "move_speed", "setpoint_speed"]
