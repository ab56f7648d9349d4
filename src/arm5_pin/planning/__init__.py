"""Collision-free planning: :func:`plan_path` (OMPL on the fast sphere checks, coal the final
word); programs of taught waypoints planned as a whole (:mod:`arm5_pin.planning.program`)."""

from .plan import PLANNERS, PlanningInputError, PlanResult, PlanStatus, plan_path
from .program import Plan, Program, ProgramError, Waypoint, plan_program

__all__ = [
    "PLANNERS",
    "Plan",
    "PlanResult",
    "PlanStatus",
    "PlanningInputError",
    "Program",
    "ProgramError",
    "Waypoint",
    "plan_path",
    "plan_program",
]
