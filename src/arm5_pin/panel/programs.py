"""The panel's programs: names, taught waypoints, and a program planned into the control
rate's setpoints (every sample checked) before anything moves.

Programs are :class:`~arm5_pin.planning.program.Program` objects (the format ``arm5 teach``
writes); the panel keeps them by name.

Example:
    >>> program_name("pick-1")
    'pick-1'
    >>> program_name("../etc")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    arm5_pin.panel.errors.PanelInputError: program: a program name is 1..40 letters, ... got '../etc'
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence

import numpy as np

from ..kinematics.model import Arm
from ..planning.program import Program, ProgramError, Waypoint, plan_program
from .errors import PanelError, PanelInputError

#: The one rule for program names (the page's Record waypoint, Save, Run and the program folder):
#: 1..40 letters, digits, '-' and '_', so that a name is also the program's file name.
PROGRAM_NAME = re.compile(r"[A-Za-z0-9_-]{1,40}")
#: What a taught waypoint is reached by (the moves of :mod:`arm5_pin.planning.program`).
TEACH_MOVES = ("joint", "line")


def program_name(name: object, field_name: str = "program") -> str:
    """``name`` checked by :data:`PROGRAM_NAME` (one rule for teach, save, run and load).

    Raises:
        PanelInputError: Not such a name (``field_name`` is named).
    """
    if not isinstance(name, str) or not PROGRAM_NAME.fullmatch(name):
        raise PanelInputError(
            field_name, f"a program name is 1..40 letters, digits, '-' and '_' (a file name), got {name!r}"
        )
    return name


def check_move(move: object) -> str:
    """``move`` checked: one of :data:`TEACH_MOVES`."""
    if move not in TEACH_MOVES:
        raise PanelInputError("move", f"expected one of {', '.join(TEACH_MOVES)}, got {move!r}")
    return str(move)


def teach(arm: Arm, prog: Program, q: np.ndarray, move: str) -> str:
    """Append ``q`` (rad) to ``prog`` as a new waypoint ``wp<k>`` reached by a ``joint`` or
    ``line`` move (its tool pose from ``arm``). Returns the waypoint's name."""
    k = len(prog.waypoints) + 1
    while f"wp{k}" in prog.waypoints:
        k += 1
    taught = Program.from_waypoints(arm, [Waypoint(f"wp{k}", q, move)])
    prog.waypoints.update(taught.waypoints)
    prog.steps += taught.steps
    return f"wp{k}"


def through_waypoints(
    arm: Arm, name: str, waypoints: Sequence[np.ndarray], moves: Sequence[str] | None, speed: float
) -> Program:
    """A program through joint-space waypoints (rad, checked by the caller) reached by joint
    moves (or ``moves[k]``: ``joint`` / ``line``).

    Raises:
        PanelInputError: No waypoint, or ``moves`` of another length or an unknown move.
    """
    if not waypoints:
        raise PanelInputError("waypoints", "a program needs at least one waypoint")
    moves = list(moves) if moves is not None else ["joint"] * len(waypoints)
    if len(moves) != len(waypoints) or any(m not in TEACH_MOVES for m in moves):
        raise PanelInputError("moves", f"expected {len(waypoints)} of {', '.join(TEACH_MOVES)}, got {moves!r}")
    taught = [Waypoint(f"wp{k + 1}", q, m) for k, (q, m) in enumerate(zip(waypoints, moves, strict=True))]
    return Program.from_waypoints(arm, taught, speed=speed, name=name)


def plan_setpoints(
    arm: Arm,
    prog: Program,
    q_start: np.ndarray,
    rate_hz: float,
    is_free: Callable[[np.ndarray], bool] | None = None,
) -> tuple[np.ndarray, list[int], list[str]]:
    """A program planned from ``q_start`` (rad; every sample checked with ``is_free``): its
    setpoints at ``rate_hz`` (Hz), the first sample of each segment and the segments' labels
    (a command segment's with its placeholder command).

    Raises:
        PanelError: The program cannot be planned (:class:`~arm5_pin.planning.program.ProgramError`
            names the step).
    """
    try:
        plan = plan_program(arm, prog, q_start, is_free=is_free, check_rate_hz=rate_hz)
    except ProgramError as exc:
        raise PanelError(f"program {prog.name}: {exc}") from exc
    _, Q, _ = plan.samples(rate_hz)
    starts, labels, n = [], [], 0
    for k, seg in enumerate(plan.segments):
        _, qs = seg.trajectory.resample(rate_hz)  # type: ignore[attr-defined]
        starts.append(n)
        labels.append(seg.label if not seg.command else f"{seg.label}: {seg.command} (placeholder)")
        n += len(qs) - (1 if k else 0)
    return Q, starts, labels
