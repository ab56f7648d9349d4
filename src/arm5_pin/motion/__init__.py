"""Timed motions of the tool: Cartesian lines and arcs solved through the IK under a time
profile; the jog logic (keys in, setpoints out)."""

from .cartesian import CartesianMotion, LimitViolation, MotionInputError, MotionStatus, plan_cartesian
from .jog import JogController, JogError, JogStep, KeyEvent

__all__ = [
    "CartesianMotion",
    "JogController",
    "JogError",
    "JogStep",
    "KeyEvent",
    "LimitViolation",
    "MotionInputError",
    "MotionStatus",
    "plan_cartesian",
]
