"""Collision-free planning: :func:`plan_path` (OMPL on the fast sphere checks, coal the final word)."""

from .plan import PLANNERS, PlanningInputError, PlanResult, PlanStatus, plan_path

__all__ = ["PLANNERS", "PlanResult", "PlanStatus", "PlanningInputError", "plan_path"]
