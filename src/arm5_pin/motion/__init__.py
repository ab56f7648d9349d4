"""Timed motions of the tool: Cartesian lines and arcs solved through the IK under a time profile."""

from .cartesian import CartesianMotion, plan_cartesian

__all__ = ["CartesianMotion", "plan_cartesian"]
