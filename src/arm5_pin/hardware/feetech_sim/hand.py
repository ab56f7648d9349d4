"""A scripted hand that moves torque-off servos on the emulated bus, as a person does at calibration.

A :class:`Hand` holds, per servo, a queue of strokes: move the shaft to an encoder position at a
speed. The bus asks it each time step where each servo's shaft is being pushed; a servo moves
only while its torque is off (a servo holding its position wins against the hand, whose stroke
waits). So a calibration test scripts "move joint 2 by hand to its lower stop, then to its upper
stop, then back to the middle" and waits on the bus clock until :meth:`Hand.idle`.

Example:
    >>> hand = Hand()
    >>> hand.move(0, [1000.0, 3000.0, 2048.0], speed=2000.0)
    >>> hand.idle(0)
    False
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from ...exceptions import InputError


@dataclass(frozen=True)
class Stroke:
    """One movement of the hand.

    Attributes:
        target: Encoder position to move the shaft to (steps).
        speed: How fast (steps/s, > 0).
        hold: How long to hold the shaft there afterwards (s).
    """

    target: float
    speed: float
    hold: float = 0.0


class Hand:
    """The scripted hand (servos are named by their slot on the bus: 0, 1, ...)."""

    def __init__(self) -> None:
        self._strokes: dict[int, deque[Stroke]] = {}
        self._held: dict[int, float] = {}

    def move(self, slot: int, targets: list[float] | tuple[float, ...], speed: float, hold: float = 0.0) -> None:
        """Queue strokes for the servo in ``slot``: through ``targets`` (encoder steps) at ``speed`` (steps/s).

        Raises:
            InputError: ``speed`` is not > 0, or ``hold`` < 0.
        """
        if not speed > 0.0:
            raise InputError("speed", f"must be > 0 steps/s, got {speed!r}")
        if not hold >= 0.0:
            raise InputError("hold", f"must be >= 0 s, got {hold!r}")
        queue = self._strokes.setdefault(int(slot), deque())
        queue.extend(Stroke(float(t), float(speed), float(hold)) for t in targets)

    def idle(self, slot: int | None = None) -> bool:
        """Whether the hand has nothing left to do (for one servo, or for all)."""
        if slot is None:
            return not any(self._strokes.values())
        return not self._strokes.get(int(slot))

    def clear(self) -> None:
        """Let go of every servo."""
        self._strokes.clear()
        self._held.clear()

    def push(self, slot: int, position: float, torque_on: bool, dt: float) -> tuple[float | None, float]:
        """Where the hand pushes the servo in ``slot`` during the next ``dt`` (target steps, speed steps/s).

        A finished stroke is dropped once the shaft is there and its hold time has passed;
        nothing happens while the torque is on. Returns ``(None, 0)`` when the hand does not touch it.
        """
        queue = self._strokes.get(slot)
        if not queue:
            return None, 0.0
        stroke = queue[0]
        if torque_on:
            return None, 0.0
        if abs(stroke.target - position) < 1e-6:
            held = self._held.get(slot, 0.0) + dt
            if held >= stroke.hold:
                queue.popleft()
                self._held.pop(slot, None)
                if queue:
                    return queue[0].target, queue[0].speed
                return None, 0.0
            self._held[slot] = held
        return stroke.target, stroke.speed
