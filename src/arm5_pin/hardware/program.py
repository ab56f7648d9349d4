"""Deprecated module: programs moved to :mod:`arm5_pin.planning.program` and their replay on the hardware to
:mod:`arm5_pin.hands_on.run`; this module re-exports them for one release, with a ``DeprecationWarning``."""

from __future__ import annotations

from .._deprecation import moved_names

#: Name -> the module it lives in now.
MOVED = {
    "COMMANDS": "arm5_pin.planning.program",
    "COMMAND_KEYS": "arm5_pin.planning.program",
    "LINE_ACCELERATION": "arm5_pin.planning.program",
    "LINE_SLOWDOWNS": "arm5_pin.planning.program",
    "LINE_SPEED": "arm5_pin.planning.program",
    "LINE_TOLERANCE": "arm5_pin.planning.program",
    "MOVE_KEYS": "arm5_pin.planning.program",
    "POSE_TOLERANCE": "arm5_pin.planning.program",
    "PROGRAM_KEYS": "arm5_pin.planning.program",
    "Plan": "arm5_pin.planning.program",
    "Program": "arm5_pin.planning.program",
    "ProgramError": "arm5_pin.planning.program",
    "SINGULAR_SIGMA": "arm5_pin.planning.program",
    "Segment": "arm5_pin.planning.program",
    "Step": "arm5_pin.planning.program",
    "TOP_KEYS": "arm5_pin.planning.program",
    "WAYPOINT_KEYS": "arm5_pin.planning.program",
    "Waypoint": "arm5_pin.planning.program",
    "plan_program": "arm5_pin.planning.program",
    "RunReport": "arm5_pin.hands_on.run",
    "run_plan": "arm5_pin.hands_on.run",
}


__getattr__, __dir__ = moved_names(__name__, MOVED)
