"""Timed motions of the tool: Cartesian lines and arcs solved through the IK under a time profile."""

from .cartesian import CartesianMotion, LimitViolation, MotionInputError, MotionStatus, plan_cartesian

__all__ = ["CartesianMotion", "LimitViolation", "MotionInputError", "MotionStatus", "plan_cartesian"]
