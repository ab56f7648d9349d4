"""The goal block of the STS3215: goal position, goal time and goal speed written to every
servo in one SYNC_WRITE, and the setpoint rate the line carries with it."""

from __future__ import annotations

import math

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


__all__ = ["GOAL_SIZE", "GOAL_START", "MAX_SPEED_TICKS", "goal_block", "line_rate_hz"]
